<?xml version="1.0"?>
<!-- The Panda with the F/T sensor, the fingers and the TCP frame, standing at fixed joints:
     robot_description from nodes/robot_description (urdf/panda.urdf.in + config/robot.yaml),
     a fixed /joint_states (rostopic pub; joint_state_publisher is not packaged for Debian),
     robot_state_publisher for TF, the board (board_markers) and rviz. -->
<launch>
  <arg name="rviz" default="true" doc="open rviz with rviz/view_robot.rviz"/>
  <arg name="robot_yaml" default="$(find harness_learning)/config/robot.yaml" doc="robot and tool offsets"/>
  <arg name="positions" default="[0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]"
       doc="joint positions panda_joint1..7 [rad] to show (default: the ready pose)"/>

  <param name="robot_description"
         command="$(find harness_learning)/nodes/robot_description --robot-yaml $(arg robot_yaml)"/>

  <node pkg="rostopic" type="rostopic" name="fixed_joint_states"
        args="pub -r 10 -s /joint_states sensor_msgs/JointState
              '{header: auto, name: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7], position: $(arg positions)}'"/>

  <node pkg="robot_state_publisher" type="robot_state_publisher" name="robot_state_publisher">
    <param name="publish_frequency" value="10.0"/>
  </node>

  <!-- The board of config/board.yaml in front of the robot (/harness/board). -->
  <node pkg="harness_learning" type="board_markers" name="board_markers">
    <param name="cables_topic" value=""/>
  </node>

  <node if="$(arg rviz)" pkg="rviz" type="rviz" name="rviz"
        args="-d $(find harness_learning)/rviz/view_robot.rviz"/>
</launch>
