# SPC second sub-path (thesis 6.2.2): the six-pole bundle from clip1 into clip2. It starts
# exactly where spc1 ends (fingers still closed, no re-grasp): the fingers slide along the
# bundle out of clip1, which keeps holding it, carry it over clip2 and press it in.
# spc1 and spc2 concatenate into the cable's one path. Hand-made, deliberately not optimal:
# a slow, low exit from clip1 and a high transport (the bundle's free end hangs ahead of the
# fingers and must clear clip2's guides). Two mutable points, the approach above clip2 fixed.
# Frame panda_link0; positions [m].
name: spc2
cable: spc
clip: clip2
frame: panda_link0
orientation: [0.7071068, 0.7071068, 0.0, 0.0]  # TCP x, y, z, w: fingers down, pads across y (bundle along y)
speed: 0.05                # [m/s]
n_points: 6                # N_p, start and end included
start: [0.5, 0.02, 0.01]   # [m] = spc1's end
end: [0.5, -0.18, 0.01]     # [m] bundle pressed into clip2's channel
default_bound: 0.015       # [m] half-side of the mutation box of reconstructed points
reconstructed_mutable: true
waypoints:
  - {index: 1, position: [0.5, -0.035, 0.022], mutable: true, bound: 0.015}  # out of clip1, low
  - {index: 2, position: [0.5, -0.1, 0.065], mutable: true, bound: 0.02}  # transport, high
  - {index: 3, position: [0.5, -0.18, 0.065], mutable: false}  # above the clip
  - {index: 4, position: [0.5, -0.18, 0.03], mutable: false}  # into the chamfer
picture_position: [0.25, 0.45, 0.35]   # [m] fingers out of the top camera's view
initial_state: spc1_done
