# SPC first sub-path (thesis 6.2.1): the six-pole bundle from its connector block into clip1.
# The fingers grasp the bundle 0.26 m from its connector (where it lies on the board), lift it
# with a little slack towards the connector, carry it over clip1 and press it straight down
# through the sprung lips. Hand-made, deliberately not optimal: the lift is steep and the
# press is deep. Frame panda_link0; positions [m]; see config/board.yaml for the layout.
name: spc1
cable: spc
clip: clip1
frame: panda_link0
orientation: [1.0, 0.0, 0.0, 0.0]   # TCP x, y, z, w: fingers pointing straight down
speed: 0.05                # [m/s]
n_points: 8                # N_p, start and end included
start: [0.465, -0.020, 0.004]   # [m] grasp point on the bundle lying on the board
end: [0.500, 0.020, 0.010]      # [m] bundle pressed into clip1's channel
default_bound: 0.015       # [m] half-side of the mutation box of reconstructed points
reconstructed_mutable: true
waypoints:
  - {index: 2, position: [0.470, -0.010, 0.035], mutable: true, bound: 0.02}  # lift-off
  - {index: 5, position: [0.500, 0.020, 0.045], mutable: false}   # above the clip
  - {index: 6, position: [0.500, 0.020, 0.030], mutable: false}   # into the chamfer
picture_position: [0.25, 0.45, 0.35]   # [m] fingers out of the top camera's view
initial_state: null
