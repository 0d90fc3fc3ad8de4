# TPC first sub-path (thesis 6.3.1): the ten-pole bundle from its connector block into clip1,
# on top of the SPC already there. Grasp 0.26 m from the connector, lift with slack towards
# it, carry over clip1, press down onto the SPC. Frame panda_link0; positions [m].
name: tpc1
cable: tpc
clip: clip1
frame: panda_link0
orientation: [1.0, 0.0, 0.0, 0.0]   # TCP x, y, z, w: fingers pointing straight down
speed: 0.05                # [m/s]
n_points: 8               # N_p, start and end included
start: [0.535, -0.020, 0.004]   # [m] grasp point on the bundle where it lies when the sub-path starts
end: [0.500, 0.020, 0.014]     # [m] bundle pressed into the clip's channel
default_bound: 0.015       # [m] half-side of the mutation box of reconstructed points
reconstructed_mutable: true
waypoints:
  - {index: 2, position: [0.530, -0.010, 0.035], mutable: true, bound: 0.02}  # lift-off
  - {index: 5, position: [0.500, 0.020, 0.050], mutable: false}   # above the clip
  - {index: 6, position: [0.500, 0.020, 0.035], mutable: false}   # into the chamfer
picture_position: [0.25, 0.45, 0.35]   # [m] fingers out of the top camera's view
initial_state: spc2_done
