# Board realignment with the ArUco marker (thesis 5.1.5, DESIGN §11): read by
# harness_learning.alignment.config.load_alignment_config for nodes/alignment_node.
# Units: metres [m], seconds [s], pixels [px]; quaternions (x, y, z, w); frame panda_link0.

marker:                       # must match the marker on the board (config/board.yaml)
  dictionary: DICT_4X4_50     # OpenCV predefined dictionary (the sim draws DICT_4X4_50)
  marker_id: 0                # board.marker_id
  side: 0.050                 # [m] black square side, board.marker_size
  max_reprojection_error: 0.5 # [px] RMS corner residual above which a detection is refused

hand_eye:                     # T_parent_camera: wrist camera optical frame in parent_link
  parent_link: tcp            # URDF link (panda_link8 = flange, ft_sensor, tcp)
  # The sim's wrist camera sits at (0.060, 0, 0.010) m in the sensor frame, axes along the
  # sensor's (board.yaml wrist_camera.position); the TCP is tool.tcp_depth = 0.090 m down the
  # sensor z (robot.yaml), so in the TCP frame the camera is at z = 0.010 - 0.090.
  translation: [0.060, 0.0, -0.080]   # [m]
  rotation: [0.0, 0.0, 0.0, 1.0]      # x, y, z, w
  # On the robot: replace by the hand-eye calibration of the RealSense (e.g. cv2.calibrateHandEye).

view:                         # marker-view pose: the camera 0.21 m straight above the marker
  position: [0.285, 0.300, 0.130]   # [m] TCP; the camera is 0.06 m further along +x, 0.08 m up
  orientation: [1.0, 0.0, 0.0, 0.0] # fingers (and the camera) pointing straight down
  lift: 0.05                  # [m] first rise above the current TCP (clear of the bundles)
  speed: 0.15                 # [m/s] TCP speed of the move
  settle: 0.2                 # [s] still time before the first image

capture:
  detections: 5               # images whose marker poses are averaged
  timeout: 5.0                # [s] ROS time allowed for them
  max_joint_skew: 0.01        # [s] image stamp to joint-state stamp gap accepted

realign:
  planar: true                # the board slides on the table: x, y and yaw only (see
                              # harness_learning.alignment.realignment.board_shift); false: full 6-D
  max_shift: 0.10             # [m] a larger marker displacement is refused as implausible
