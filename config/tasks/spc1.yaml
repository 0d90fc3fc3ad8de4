# SPC first sub-path (thesis 6.2.1): the six-pole bundle from its connector block into
# clip1. The fingers close on the bundle near its connector block (0.10 m from it, where it
# lies on the board); the bundle then slides through the pads while the fingers lift, carry
# it over clip1 and press it down through the sprung lips (the upper striker pushes it).
# Hand-made, deliberately not optimal: steep lift-off swung out 25 mm across the bundle towards
# the clip's line while it still lies near its block (it is pulled sideways against the block:
# a ~12 N peak that the box of point 1, x 0.47-0.51, lets the learner remove), high transport,
# deep press. The two points after the start are mutable (the free, collision-avoiding part);
# the approach above the clip is imposed exactly (thesis ch. 6). Frame panda_link0; positions [m].
name: spc1
cable: spc
clip: clip1
frame: panda_link0
orientation: [0.7071068, 0.7071068, 0.0, 0.0]  # TCP x, y, z, w: fingers down, pads across y (bundle along y)
speed: 0.05                # [m/s]
n_points: 8                # N_p, start and end included
start: [0.465, 0.14, 0.004]   # [m] fingers closed on the bundle lying on the board
end: [0.5, 0.02, 0.01]     # [m] bundle pressed into clip1's channel
default_bound: 0.015       # [m] half-side of the mutation box of reconstructed points
reconstructed_mutable: true
waypoints:
  - {index: 1, position: [0.49, 0.125, 0.025], mutable: true, bound: 0.02}  # lift-off, steep, swung out 25 mm
  - {index: 2, position: [0.48, 0.08, 0.045], mutable: true, bound: 0.02}  # transport, high
  - {index: 5, position: [0.5, 0.02, 0.045], mutable: false}  # above the clip
  - {index: 6, position: [0.5, 0.02, 0.03], mutable: false}  # into the chamfer
picture_position: [0.25, 0.45, 0.35]   # [m] fingers out of the top camera's view
initial_state: null
