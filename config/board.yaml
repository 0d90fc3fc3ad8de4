# The simulated harness board (thesis ch. 3, fig. 6.1): chequered board, marker, three
# connector blocks with their cable bundles, two clips, the cables' routes through them, the
# fingers, the F/T sensor, cameras. Loaded and validated by harness_learning.board.load_board
# (board, cables, clips, routing) and harness_learning.sim.load_board_config (all of it); the
# harness and its tasks are generated from it by `rosrun harness_learning plan_board`.
# Frames: the board frame equals panda_link0 at the configured board pose; z = 0 is the table top.
# Units: metres [m], radians [rad], kilograms [kg], newtons [N], seconds [s].
# How to fit these numbers to a real bundle: docs/sim_parameters.md.

board:
  x_min: 0.30                 # [m] board extent in front of the robot
  x_max: 0.75                 # [m]
  y_min: -0.35                # [m]
  y_max: 0.35                 # [m]
  cell: 0.010                 # [m] side of one random-colour chequerboard cell (fig. 3.7)
  texture_px_per_m: 2000      # [px/m] board texture resolution (0.5 mm per texel)
  colour_seed: 7              # seed of the random cell colours (same board on every run)
  marker_id: 0                # ArUco id, OpenCV DICT_4X4_50
  marker_size: 0.050          # [m] side of the marker's black square
  marker_position: [0.345, 0.300]  # [m] marker centre, the board's corner near the robot, +y side

cables:
  spc:                        # six-pole connector bundle
    poles: 6
    length: 0.55              # [m] from the connector block to the free end
    diameter: 0.0060          # [m] bundle diameter (collision capsule and bending section)
    mass: 0.022               # [kg] whole bundle (40 g/m)
    bend_stiffness: 3.0e-4    # [N·m²] EI, bending stiffness of the bundle
    twist_stiffness: 2.0e-4   # [N·m²] GJ, torsional stiffness
    damping: 2.0e-4           # [N·m·s/rad] joint damping between neighbouring segments
    armature: 4.0e-5          # [kg·m²] added joint inertia: stable under 40 N pulls (docs/sim_parameters.md)
    segments: 12              # rigid capsules the bundle is split into (speed vs. shape, docs)
    rgb: [0.75, 0.10, 0.10]   # colour [0..1]
    connector_position: [0.465, 0.240]   # [m] where the bundle leaves its block
    connector_yaw: -1.5708    # [rad] direction it leaves in; the bundle lies straight along it
    connector_size: [0.030, 0.030, 0.020]  # [m] block extent along, across the bundle, height
    route: [clip1, clip2]     # the clips it goes through, from its connector on (one or more)
  tpc:                        # ten-pole connector bundle
    poles: 10
    length: 0.55
    diameter: 0.0070
    mass: 0.028
    bend_stiffness: 4.0e-4
    twist_stiffness: 2.5e-4
    damping: 2.0e-4
    armature: 4.0e-5
    segments: 12
    rgb: [0.10, 0.25, 0.80]
    connector_position: [0.535, 0.240]
    connector_yaw: -1.5708
    connector_size: [0.030, 0.034, 0.022]
    route: [clip1, clip2]
  epc:                        # eleven-pole connector bundle
    poles: 11
    length: 0.55
    diameter: 0.0075
    mass: 0.030
    bend_stiffness: 5.0e-4
    twist_stiffness: 3.0e-4
    damping: 2.0e-4
    armature: 4.0e-5
    segments: 12
    rgb: [0.95, 0.95, 0.95]
    connector_position: [0.430, 0.250]
    connector_yaw: -1.5708
    connector_size: [0.030, 0.034, 0.025]
    route: [clip1, clip2]

clips:
  clip1:
    position: [0.500, 0.020]  # [m] clip centre
    yaw: 1.5708               # [rad] direction of the channel (bundles run along it)
    length: 0.020             # [m] along the channel; this stretch of each bundle is hidden
    channel_width: 0.0120     # [m] between the inner walls (an open lip folds to the wall: 9.6 mm left)
    channel_height: 0.0265    # [m] floor top to lip hinges: the three bundles stacked (20.5 mm) and
                              # room under the hinge line for the lips to swing closed over the top one
    floor: 0.0015             # [m] floor thickness
    wall: 0.0040              # [m] wall thickness
    chamfer: 0.0060           # [m] height of the 45° guide above the lips
    lip_thickness: 0.0012     # [m] the two sprung lips closing the channel from above
    lip_stiffness: 0.006      # [N·m/rad] hinge spring of each lip
    lip_damping: 1.0e-4       # [N·m·s/rad] hinge damping of each lip (slow snap: no 1 mm bites)
    lip_preload: 0.20         # [rad] spring pre-load holding a closed lip on its stop
    lip_max_angle: 1.55       # [rad] largest opening (downwards into the channel, ~against the wall)
  clip2:
    position: [0.500, -0.180]
    yaw: 1.5708
    length: 0.020
    channel_width: 0.0120
    channel_height: 0.0265
    floor: 0.0015
    wall: 0.0040
    chamfer: 0.0060
    lip_thickness: 0.0012
    lip_stiffness: 0.006
    lip_damping: 1.0e-4
    lip_preload: 0.20
    lip_max_angle: 1.55

routing:                      # how the cables are laid through the clips (checked at load)
  order: [spc, tpc, epc]      # laid first to last; a shared clip stacks them so (the first lowest)
  clearance: 0.010            # [m] least gap between a clip and another clip or a connector block
  max_turn: 0.7854            # [rad] (45°) largest turn of a leg where it leaves its connector
                              # (against connector_yaw) or a clip (against the channel it ran
                              # through), and where it enters its clip (against the channel axis)
  tail: 0.030                 # [m] bundle needed beyond the last clip's far end (the fingers hold it)

contact:
  timestep: 0.001             # [s] physics step
  solref: [0.004, 1.0]        # [s, 1] contact time constant and damping ratio (stiff: >= 2 steps)
  solimp: [0.95, 0.99, 0.0005]  # impedance at zero / full penetration, width [m]
  margin: 0.0005              # [m] contacts are detected this far before touching
  friction: [0.6, 0.005, 0.0001]  # sliding, torsional [m], rolling [m] (cables, board, clips)
  iterations: 30              # constraint solver (CG) iterations per step at most
  tolerance: 1.0e-5           # [1] solver stops when the relative cost improvement is below this
  weld_solref: [0.004, 1.0]   # [s, 1] stiffness of the finger–cable grasp constraint

fingers:                      # thesis ch. 2.4: an elastic part on the cables, rigid strikers
  gap: 0.016                  # [m] opening between the finger plates (along the sensor y; as the URDF)
  plate: [0.008, 0.020]       # [m] plate thickness (sensor y), width (sensor x)
  mass: 0.35                  # [kg] everything below the sensor origin (plates, strikers)
  grasp: friction             # friction: the bundle slides through the pads; weld: glued (tests)
  grasp_radius: 0.020         # [m] weld grasp only: takes the bundle axis this close to the TCP
  hand_mass: 0.5              # [kg] flange + sensor, driven by the arm through a stiff weld
  hand_solref: [0.004, 1.0]   # [s, 1] stiffness of that drive
  pad_size: [0.020, 0.003, 0.0105]  # [m] pad along the bundle, thickness, height
  pad_mass: 0.010             # [kg] each pad
  pad_preload: 3.0            # [N] each pad's squeeze on the bundle
  pad_stiffness: 300.0        # [N/m] pad spring: soft, so the squeeze barely changes with travel
  pad_damping: 20.0           # [N·s/m] pad slide damping (closes at < 0.5 m/s: no tunnelling)
  pad_friction: 0.8           # [1] pad–bundle sliding friction (drag ≈ 2 · preload · friction)
  pad_solref: [0.004, 1.0]    # [s, 1] pad–bundle contact compliance (4 steps: < 1 mm penetration)
  pad_travel: 0.0015          # [m] a closed pad yields this far outwards, then the finger is rigid
  striker_clearance: 0.0015   # [m] play between the widest bundle and each striker
  striker_length: 0.0025      # [m] the lower strikers' reach inwards from the pad faces
  striker_friction: 0.3       # [1] striker–bundle sliding friction (rigid printed part)
  striker_solref: [0.0025, 1.0]  # [s, 1] striker–bundle contact: stiffer than the pads
  striker_width: 0.006        # [m] strikers along the bundle: short, so that it may tilt in them
  upper_striker_thickness: 0.008  # [m] thicker than a bundle's travel in one step under a 40 N pull

sensor:                       # the wrist F/T sensor (Nordbo-like)
  force_noise: 0.05           # [N] std of white noise on each force component
  torque_noise: 0.003         # [N·m] std on each torque component
  bias: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]   # [N, N·m] constant offset added to every reading

top_camera:                   # fixed 2D camera over the board (thesis 3.3.2)
  width: 640                  # [px]
  height: 480                 # [px]
  fovy: 40.0                  # [deg] vertical field of view (along panda_link0 x)
  position: [0.525, 0.0, 0.80]  # [m] in panda_link0, looking straight down (1.2 mm per pixel)

wrist_camera:                 # RealSense-like camera on the fingers (thesis 3.3.1)
  width: 640
  height: 480
  fovy: 42.0
  position: [0.060, 0.0, 0.010]  # [m] in the sensor frame; looks along the fingers (sensor z)
