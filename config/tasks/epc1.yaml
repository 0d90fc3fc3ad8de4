# EPC first sub-path (thesis 6.4.1): the eleven-pole bundle from its connector block into
# clip1, on top of SPC and TPC. Grasp 0.28 m from the connector, lift with slack, carry over
# clip1, press onto the two bundles below, deep enough that the lips close over the top one
# (stopping higher leaves them open and the bundle in view). Frame panda_link0; positions [m].
name: epc1
cable: epc
clip: clip1
frame: panda_link0
orientation: [1.0, 0.0, 0.0, 0.0]   # TCP x, y, z, w: fingers pointing straight down
speed: 0.05                # [m/s]
n_points: 8               # N_p, start and end included
start: [0.430, -0.030, 0.004]   # [m] grasp point on the bundle where it lies when the sub-path starts
end: [0.500, 0.020, 0.019]     # [m] bundle pressed onto TPC, deep enough for the lips to close over it
default_bound: 0.015       # [m] half-side of the mutation box of reconstructed points
reconstructed_mutable: true
waypoints:
  - {index: 2, position: [0.440, -0.020, 0.040], mutable: true, bound: 0.02}  # lift-off
  - {index: 5, position: [0.500, 0.020, 0.055], mutable: false}   # above the clip
  - {index: 6, position: [0.500, 0.020, 0.040], mutable: false}   # into the chamfer
picture_position: [0.25, 0.45, 0.35]   # [m] fingers out of the top camera's view
initial_state: tpc2_done
