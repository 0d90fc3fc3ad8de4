# EPC second sub-path (thesis 6.4.2): the eleven-pole bundle, already in clip1, into clip2
# on top of SPC and TPC. Re-grasp 0.52 m from the connector, on its axis where it lies after
# epc1 (a grasp beside the axis holds the bundle off-centre: it jams on clip2's lip), lift
# towards clip1, carry over clip2, press in until the lips close over it. Frame panda_link0;
# positions [m].
name: epc2
cable: epc
clip: clip2
frame: panda_link0
orientation: [1.0, 0.0, 0.0, 0.0]   # TCP x, y, z, w: fingers pointing straight down
speed: 0.05                # [m/s]
n_points: 6               # N_p, start and end included
start: [0.4510, -0.2133, 0.008]   # [m] grasp point on the bundle where it lies when the sub-path starts
end: [0.500, -0.180, 0.019]     # [m] bundle pressed onto TPC, deep enough for the lips to close over it
default_bound: 0.015       # [m] half-side of the mutation box of reconstructed points
reconstructed_mutable: true
waypoints:
  - {index: 1, position: [0.452, -0.198, 0.040], mutable: true, bound: 0.02}  # lift-off
  - {index: 3, position: [0.500, -0.180, 0.055], mutable: false}  # above the clip
  - {index: 4, position: [0.500, -0.180, 0.040], mutable: false}  # into the chamfer
picture_position: [0.25, 0.45, 0.35]   # [m] fingers out of the top camera's view
initial_state: epc1_done
