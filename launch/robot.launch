<?xml version="1.0"?>
<!-- The lab machine: everything the supervisor needs next to franka_ros (started separately:
     franka_control with position_joint_trajectory_controller, franka_gripper), the F/T sensor
     driver and the top camera driver. The drivers' topics are remapped to the package's names
     (/ft_sensor/wrench, /top_camera/image_raw, /joint_states); grasp and release are served by
     the gripper adapter. Then run learn.launch with sim:=false. -->
<launch>
  <arg name="command_topic" default="/position_joint_trajectory_controller/command"
       doc="trajectory_msgs/JointTrajectory command topic of franka_ros' joint trajectory controller"/>
  <arg name="wrench_topic" default="/netft_data"
       doc="geometry_msgs/WrenchStamped topic of the F/T sensor driver (sensor frame, z along the fingers)"/>
  <arg name="image_topic" default="/camera/color/image_raw"
       doc="sensor_msgs/Image topic of the fixed top camera over the board"/>
  <arg name="joint_states_topic" default="/joint_states"
       doc="sensor_msgs/JointState topic with the seven panda_joint positions"/>
  <arg name="gripper_ns" default="/franka_gripper" doc="namespace of franka_gripper's grasp and move actions"/>
  <arg name="robot_yaml" default="$(find harness_learning)/config/robot.yaml"
       doc="robot, tool and safety parameters (workspace box, force limit, timeouts)"/>
  <arg name="camera_yaml" default="$(find harness_learning)/config/camera.yaml"
       doc="camera node parameters; measure the clip regions [px] in the real top image first"/>
  <arg name="state_publisher" default="true"
       doc="start robot_state_publisher on this package's URDF (with ft_sensor and tcp frames); false when franka_control's publisher must stay the only one"/>
  <arg name="robot_description" default="true"
       doc="set /robot_description from nodes/robot_description (false: keep franka_control's)"/>
  <arg name="grasp_width" default="0.004" doc="[m] expected bundle width between the fingers"/>
  <arg name="grasp_force" default="20.0" doc="[N] grip force on the bundle"/>

  <remap from="/ft_sensor/wrench" to="$(arg wrench_topic)"/>
  <remap from="/top_camera/image_raw" to="$(arg image_topic)"/>
  <remap from="/joint_states" to="$(arg joint_states_topic)"/>

  <include file="$(find harness_learning)/launch/server.launch">
    <arg name="command_topic" value="$(arg command_topic)"/>
    <arg name="robot_yaml" value="$(arg robot_yaml)"/>
    <arg name="state_publisher" value="$(arg state_publisher)"/>
    <arg name="robot_description" value="$(arg robot_description)"/>
  </include>
  <include file="$(find harness_learning)/launch/camera.launch">
    <arg name="camera_yaml" value="$(arg camera_yaml)"/>
    <arg name="image_topic" value="$(arg image_topic)"/>
  </include>
  <include file="$(find harness_learning)/launch/contact_force.launch">
    <arg name="robot_yaml" value="$(arg robot_yaml)"/>
    <arg name="wrench_topic" value="$(arg wrench_topic)"/>
  </include>

  <node pkg="harness_learning" type="gripper_adapter" name="gripper_adapter" output="screen"
        required="true">
    <param name="gripper_ns" value="$(arg gripper_ns)"/>
    <param name="grasp_width" value="$(arg grasp_width)"/>
    <param name="grasp_force" value="$(arg grasp_force)"/>
  </node>
</launch>
