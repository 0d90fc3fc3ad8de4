<?xml version="1.0"?>
<!-- The whole stack on the simulated harness board: sim_node (MuJoCo world behind the robot's
     topics), robot_state_publisher, the learning server, the camera node and the contact-force
     node, all on simulation time (/clock from sim_node). -->
<launch>
  <arg name="task" default="spc1" doc="sub-path whose start state sim_node resets to (config/tasks/TASK.yaml)"/>
  <arg name="rviz" default="false" doc="open rviz with the robot, the board and /harness/paths"/>
  <arg name="seed" default="0" doc="seed of the simulated sensor noise"/>
  <arg name="noise" default="true" doc="false: noise-free force/torque sensor"/>
  <arg name="trial_seed" default="-1" doc="noise seed of the trial after each ~reset (-1: seed + number of resets)"/>
  <arg name="bias_drift" default="[0.0, 0.0, 0.0, 0.0, 0.0, 0.0]" doc="F/T sensor bias drift [N/min x3, N*m/min x3] from the node's start (zeros: off; e.g. [0, 0, 2.0, 0, 0, 0] for the tare test)"/>
  <arg name="max_start_distance" default="0.05" doc="[rad] the controller refuses a trajectory whose first point is farther from the joints"/>
  <arg name="max_real_time_factor" default="0.0" doc="cap of simulated s per wall s; 0 = as fast as the physics allows"/>
  <arg name="board" default="$(find harness_learning)/config/board.yaml" doc="board, cables and clips"/>
  <arg name="tasks_dir" default="$(find harness_learning)/config/tasks" doc="the task files (TASK.yaml and the tasks its start state is built from)"/>
  <arg name="task_order" default="[spc1, spc2, tpc1, tpc2, epc1, epc2]" doc="the tasks of tasks_dir in harness order (the chain of their initial_state)"/>
  <arg name="robot_yaml" default="$(find harness_learning)/config/robot.yaml" doc="robot, tool and server configuration"/>
  <arg name="sim_node_type" default="sim_node" doc="the simulation node's executable (a test wraps sim_node in a fault injector)"/>
  <arg name="respawn_server" default="false" doc="restart the learning server when it dies (safe in simulation: the world is reset before the next path)"/>

  <param name="/use_sim_time" value="true"/>
  <param name="robot_description" command="$(find harness_learning)/nodes/robot_description"/>

  <node pkg="harness_learning" type="$(arg sim_node_type)" name="sim_node" output="screen" required="true">
    <param name="task" value="$(arg task)"/>
    <param name="seed" value="$(arg seed)"/>
    <param name="noise" value="$(arg noise)"/>
    <param name="trial_seed" value="$(arg trial_seed)"/>
    <rosparam param="bias_drift" subst_value="true">$(arg bias_drift)</rosparam>
    <param name="max_start_distance" value="$(arg max_start_distance)"/>
    <param name="board" value="$(arg board)"/>
    <param name="robot" value="$(arg robot_yaml)"/>
    <param name="tasks_dir" value="$(arg tasks_dir)"/>
    <rosparam param="task_order" subst_value="true">$(arg task_order)</rosparam>
    <param name="max_real_time_factor" value="$(arg max_real_time_factor)"/>
    <!-- cable shapes for /harness/board at 10 Hz (rendered only while board_markers, i.e. an
         rviz, subscribes) -->
    <param name="marker_rate" value="10.0"/>
  </node>

  <!-- The board for rviz, /harness/board: board.yaml's statics and sim_node's cables. -->
  <node pkg="harness_learning" type="board_markers" name="board_markers">
    <param name="board" value="$(arg board)"/>
  </node>

  <node pkg="robot_state_publisher" type="robot_state_publisher" name="robot_state_publisher">
    <param name="publish_frequency" value="50.0"/>
  </node>

  <include file="$(find harness_learning)/launch/server.launch">
    <arg name="robot_yaml" value="$(arg robot_yaml)"/>
    <arg name="robot_description" value="false"/>
    <arg name="state_publisher" value="false"/>
    <arg name="respawn" value="$(arg respawn_server)"/>
  </include>
  <!-- In simulation /clock, /ft_sensor/wrench and /joint_states come from one loop: a stream
       cannot stop while the clock runs. A gap the server sees in simulated time is its own
       threads being scheduled late while the simulation runs faster than the wall clock, so
       the stream timeouts are widened here (robot.yaml's values are for the robot). -->
  <param name="/learning_server/server/sensor_timeout" value="1.0"/>
  <param name="/learning_server/server/joint_state_timeout" value="1.0"/>
  <include file="$(find harness_learning)/launch/camera.launch"/>
  <include file="$(find harness_learning)/launch/contact_force.launch">
    <arg name="robot_yaml" value="$(arg robot_yaml)"/>
  </include>

  <node if="$(arg rviz)" pkg="rviz" type="rviz" name="rviz"
        args="-d $(find harness_learning)/rviz/sim.rviz"/>
</launch>
