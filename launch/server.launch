<?xml version="1.0"?>
<!-- The learning server (ExecutePath action at /learning_server/execute_path), the arm's tf
     (robot_state_publisher) and, on demand, the ideal kinematic robot to drive instead of the
     real Panda or the simulation. -->
<launch>
  <arg name="command_topic" default="/position_joint_trajectory_controller/command"
       doc="trajectory_msgs/JointTrajectory topic of the arm's joint trajectory controller"/>
  <arg name="robot_yaml" default="$(find harness_learning)/config/robot.yaml"
       doc="robot, tool and safety parameters (robot:, tool:, kinematics:, server: keys)"/>
  <arg name="ideal_robot" default="false"
       doc="also start ideal_robot_node, a kinematic arm with a spring force profile"/>
  <arg name="ideal_robot_yaml" default="$(find harness_learning)/config/ideal_robot.yaml"
       doc="the ideal robot's rates, force profile and initial faults"/>
  <arg name="robot_description" default="true"
       doc="set /robot_description from nodes/robot_description (false: someone else sets it)"/>
  <arg name="state_publisher" default="true"
       doc="start robot_state_publisher for the arm's tf (false: someone else publishes it)"/>
  <arg name="respawn" default="false"
       doc="restart the learning server when it dies (the supervisor re-runs the trial it was serving)"/>

  <param if="$(arg robot_description)" name="robot_description"
         command="$(find harness_learning)/nodes/robot_description"/>

  <node pkg="harness_learning" type="learning_server" name="learning_server" output="screen"
        respawn="$(arg respawn)">
    <rosparam file="$(arg robot_yaml)" command="load" subst_value="true"/>
    <param name="server/command_topic" value="$(arg command_topic)"/>
  </node>

  <node if="$(arg ideal_robot)" pkg="harness_learning" type="ideal_robot_node" name="ideal_robot"
        output="screen">
    <rosparam file="$(arg robot_yaml)" command="load" subst_value="true"/>
    <rosparam file="$(arg ideal_robot_yaml)" command="load" subst_value="true"/>
    <param name="command_topic" value="$(arg command_topic)"/>
  </node>

  <node if="$(arg state_publisher)" pkg="robot_state_publisher" type="robot_state_publisher"
        name="robot_state_publisher"/>
</launch>
