# EPC first sub-path (thesis 6.4.1): the eleven-pole bundle from its connector block into
# clip1. The fingers close on the bundle near its connector block (0.10 m from it, where it
# lies on the board); the bundle then slides through the pads while the fingers lift, carry
# it over clip1 and press it down through the sprung lips (the upper striker pushes it).
# Hand-made, deliberately not optimal: steep lift-off, high transport, deep press. The two
# points after the start are mutable (the free, collision-avoiding part); the approach above
# the clip is imposed exactly (thesis ch. 6). Frame panda_link0; positions [m].
name: epc1
cable: epc
clip: clip1
frame: panda_link0
orientation: [0.7071068, 0.7071068, 0.0, 0.0]  # TCP x, y, z, w: fingers down, pads across y (bundle along y)
speed: 0.05                # [m/s]
n_points: 8                # N_p, start and end included
start: [0.43, 0.15, 0.0045]   # [m] fingers closed on the bundle lying on the board
end: [0.5, 0.02, 0.018]     # [m] bundle pressed into clip1's channel
default_bound: 0.025       # [m] half-side of the mutation box of reconstructed points
reconstructed_mutable: true
waypoints:
  - {index: 1, position: [0.43, 0.13, 0.035], mutable: true, bound: 0.015}  # lift-off, steep
  - {index: 2, position: [0.45, 0.08, 0.055], mutable: true, bound: 0.02}  # transport, high
  - {index: 5, position: [0.5, 0.02, 0.055], mutable: false}  # above the clip
  - {index: 6, position: [0.5, 0.02, 0.04], mutable: false}  # into the chamfer
picture_position: [0.25, 0.45, 0.35]   # [m] fingers out of the top camera's view
initial_state: tpc2_done
