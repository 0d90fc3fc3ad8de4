<?xml version="1.0"?>
<!-- Binarisation camera (thesis 4.2.1): /top_camera/image_raw in; /camera_node/get_mask
     (harness_learning/GetMask) and /camera_node/mask (mono8, 0/255) out. -->
<launch>
  <arg name="camera_yaml" default="$(find harness_learning)/config/camera.yaml"
       doc="threshold [grey levels], blur [px], opening [px], min blob area [px], timeout [s], clip regions [px]"/>
  <arg name="image_topic" default="/top_camera/image_raw" doc="sensor_msgs/Image of the top camera"/>
  <arg name="timeout" default="" doc="[s] wait for a fresh frame; empty: timeout of camera_yaml"/>

  <node pkg="harness_learning" type="camera_node" name="camera_node" output="screen" required="true">
    <rosparam command="load" file="$(arg camera_yaml)" subst_value="true"/>
    <param name="config_file" value="$(arg camera_yaml)"/>
    <param if="$(eval timeout != '')" name="timeout" type="double" value="$(arg timeout)"/>
    <remap from="/top_camera/image_raw" to="$(arg image_topic)"/>
  </node>
</launch>
