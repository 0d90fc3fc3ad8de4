# ideal_robot_node: a kinematic Panda without physics for tests and dry runs.
# Units: metres [m], radians [rad], seconds [s], newtons [N]. Positions in panda_link0.
# The robot's joint names, tcp frame and d_sc come from config/robot.yaml.
initial_joints: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]   # [rad] ready pose
joint_state_rate: 200.0    # [Hz] /joint_states
# The real sensor streams at 1 kHz; rospy does not sustain 1 kHz on a loaded 2-core machine
# (FK and a publish per sample), so the ideal sensor publishes at this lower nominal rate.
wrench_rate: 500.0         # [Hz] /ft_sensor/wrench
sensor_frame: ft_sensor    # wrench frame_id and the URDF link giving the sensor pose
profile:                   # F = stiffness * (p_tcp - anchor) at d_sc along sensor z (DESIGN §6)
  anchor: [0.45, 0.0, 0.30]    # [m] spring anchor in panda_link0
  stiffness: 40.0              # [N/m]
  noise_std: 0.05              # [N] Gaussian noise on each sensor-frame force component
seed: 0                    # noise generator seed
spike_force: 100.0         # [N] added along sensor z while the force_spike fault is on
max_start_distance: 0.05   # [rad] a command whose first point is farther from the arm is refused
nan_joint: 3               # joint index (0..6) made NaN by the nan_joint_state fault
nan_wrench_component: 0    # Fx, Fy, Fz, Tx, Ty, Tz index (0..5) made NaN by the nan_wrench fault
creep_rate: 0.2            # [rad/s] uncommanded drift of joint 1 while the creep fault is on
bias_drift:                # sensor bias while the bias_drift fault is on: direction * (offset + rate * t)
  direction: [0.0, 0.0, 1.0]   # sensor-frame force direction (normalised)
  offset: 0.0                  # [N] bias at switch-on
  rate: 2.0                    # [N/min] growth since switch-on
faults:                    # initial switches; each is also a std_srvs/SetBool service ~<name>
  drop_wrench: false           # publish no /ft_sensor/wrench
  freeze_joint_states: false   # publish no /joint_states
  ignore_commands: false       # drop every trajectory command (the arm stays put)
  force_spike: false           # add spike_force to the measured force
  nan_joint_state: false       # publish NaN as joint nan_joint's position
  nan_wrench: false            # publish NaN as wrench component nan_wrench_component
  creep: false                 # joint 1 drifts at creep_rate (the running trajectory is dropped)
  bias_drift: false            # add the growing bias_drift to the measured force (off by default)
