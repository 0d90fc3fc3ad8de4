# SPC second sub-path (thesis 6.2.2): the six-pole bundle, already in clip1, into clip2.
# The grasp is a weld (the fingers cannot slide along the bundle), so the fingers take the
# bundle again 0.50 m from its connector, where it lies after spc1, lift it towards clip1
# (slack between the clips), carry it over clip2 and press it in. One mutable point right
# after the start, the final approach fixed. Frame panda_link0; positions [m].
name: spc2
cable: spc
clip: clip2
frame: panda_link0
orientation: [1.0, 0.0, 0.0, 0.0]   # TCP x, y, z, w: fingers pointing straight down
speed: 0.05                # [m/s]
n_points: 6               # N_p, start and end included
start: [0.4686, -0.2211, 0.004]   # [m] grasp point on the bundle where it lies when the sub-path starts
end: [0.500, -0.180, 0.010]     # [m] bundle pressed into the clip's channel
default_bound: 0.015       # [m] half-side of the mutation box of reconstructed points
reconstructed_mutable: true
waypoints:
  - {index: 1, position: [0.475, -0.205, 0.035], mutable: true, bound: 0.02}  # lift-off
  - {index: 3, position: [0.500, -0.180, 0.045], mutable: false}  # above the clip
  - {index: 4, position: [0.500, -0.180, 0.030], mutable: false}  # into the chamfer
picture_position: [0.25, 0.45, 0.35]   # [m] fingers out of the top camera's view
initial_state: spc1_done
