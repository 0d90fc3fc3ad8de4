# The Franka Panda, its tool and the learning server's safety envelope.
# Units: metres [m], radians [rad], seconds [s], newtons [N]. Frames: panda_link0 is the robot base.
robot:
  base_frame: panda_link0            # frame of every path and of the workspace box
  tcp_frame: tcp                     # tool centre point between the fingertips
  joint_names: [panda_joint1, panda_joint2, panda_joint3, panda_joint4,
                panda_joint5, panda_joint6, panda_joint7]
  ready_pose: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]   # [rad] franka_ros "ready"

tool:
  ft_sensor_thickness: 0.035   # [m] flange face to the F/T sensor origin, along flange z
  finger_length: 0.100         # [m] sensor origin to the fingertips, along sensor z
  tcp_depth: 0.090             # [m] sensor origin to the TCP (grip point), along sensor z
  d_sc: 0.090                  # [m] sensor origin to the finger-cable contact, along sensor z (DESIGN §6)
  flange_to_sensor_yaw: -0.785398  # [rad] sensor/finger frame rotation about flange z (as franka_hand)

kinematics:
  cartesian_step: 0.005        # [m] spacing of interpolated TCP points along straight segments
  angular_step: 0.05           # [rad] largest TCP orientation change between interpolated points
  max_joint_step: 0.10         # [rad] largest joint change allowed between neighbouring points
  ik_restarts: 20              # random restarts before a pose is declared unreachable
  ik_position_tolerance: 1.0e-5    # [m]
  ik_orientation_tolerance: 1.0e-5 # [rad]
  ik_time_limit: 0.005         # [s] wall-clock budget of one IK solve (seed and restarts)
  rest_posture_weight: 0.1     # pull of the redundant joint toward the rest posture (0 = none)

server:
  n_r: 1000                    # forces are resampled to this many values (DESIGN §7)
  command_topic: /position_joint_trajectory_controller/command
  max_speed: 0.25              # [m/s] largest accepted path speed
  workspace:                   # box in panda_link0 every waypoint must lie in [m]
    min: [0.20, -0.60, 0.00]
    max: [0.85, 0.60, 0.70]
  force_limit: 60.0            # [N] contact force that stops the arm and fails the trial
  sensor_timeout: 0.10         # [s] longest gap between wrench samples while moving
  joint_state_timeout: 0.20    # [s] longest gap between joint states while moving
  joint_tolerance: 0.005       # [rad] final joint error counted as "reached"
  settle_time: 2.0             # [s] added to the trajectory duration before a timeout
  feedback_rate: 20.0          # [Hz]
  monitor_rate: 200.0          # [Hz] execution monitor loop (timeouts, success, feedback)
  hold_time: 0.05              # [s] time_from_start of the single-point hold command
  tf_timeout: 0.2              # [s] wait for a path frame's transform to the base
  max_duration: 600.0          # [s] longest accepted planned trajectory (bounds length / speed)
  max_waypoints: 1000          # most waypoints accepted in one path
  max_start_distance: 0.02     # [rad] largest joint distance of a trajectory's first point from the current joints
  max_planning_time: 30.0      # [s] largest planning time limit a MoveTo goal may ask for
  tare:                        # F/T sensor bias taken before each path, arm at rest at its start
    enabled: true              # false: no tare, the raw wrench is used (bias reported as 0)
    window: 0.2                # [s] wrench samples averaged into the bias

planner:                       # collision-free transit moves (MoveTo, harness_learning.robot.transit)
  margin: 0.005                # [m] clearance kept between the arm's capsules and every scene box, at all times
  tolerance: 0.002             # [m] extra clearance each checked state needs (sets the check step)
  time_limit: 1.0              # [s] planning time limit
  seed: 0                      # OMPL random seed, set before every plan (reproducible transits)
  velocity_scale: 0.5          # fraction of each joint's velocity limit a transit may use
  ramp_time: 0.4               # [s] time to reach full transit speed and to stop again
  max_tcp_speed: 0.25          # [m/s] TCP speed limit during transits
  joint_step: 0.02             # [rad] largest joint change between trajectory points
  ik_attempts: 20              # IK seeds tried for a collision-free solution of a TCP pose goal
  max_lift: 0.15               # [m] largest accepted straight lift before planning (MoveTo lift)

poses:                         # named MoveTo targets (goal.named); joints [rad] or a TCP pose in panda_link0
  ready:                       # franka_ros "ready"
    joints: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
  picture:                     # arm turned to +y, beside the board: out of the top camera's view
    joints: [1.5708, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
  marker_view:                 # TCP over the board marker, fingers down, wrist camera above it
    position: [0.285, 0.300, 0.200]   # [m]
    orientation: [1.0, 0.0, 0.0, 0.0] # x, y, z, w
