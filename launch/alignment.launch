<?xml version="1.0"?>
<!-- Board realignment with the wrist camera and the ArUco marker (thesis 5.1.5, DESIGN §11):
     /alignment_node/calibrate and /alignment_node/realign (std_srvs/Trigger, JSON replies) and
     the `board` tf frame. Needs the learning server (ExecutePath), /joint_states and the wrist
     camera running: launch/sim.launch or launch/robot.launch. -->
<launch>
  <arg name="config" default="$(find harness_learning)/config/alignment.yaml" doc="marker, hand-eye transform, marker-view pose, detections, planar realignment"/>
  <arg name="robot_yaml" default="$(find harness_learning)/config/robot.yaml" doc="robot and tool (the kinematics of the hand-eye chain)"/>
  <arg name="store_dir" default="$(find harness_learning)/runs/alignment" doc="where alignment.yaml (calibration, task points in the marker frame) and the realigned tasks/*.yaml go"/>

  <node pkg="harness_learning" type="alignment_node" name="alignment_node" output="screen" required="true">
    <param name="config" value="$(arg config)"/>
    <param name="robot" value="$(arg robot_yaml)"/>
    <param name="store_dir" value="$(arg store_dir)"/>
  </node>
</launch>
