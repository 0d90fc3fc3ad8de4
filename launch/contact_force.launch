<?xml version="1.0"?>
<!-- Contact force from the F/T sensor: /ft_sensor/wrench in, /contact_force (|F^C| [N]) and
     /contact_force/vector (F^C [N], sensor frame) out, one message per wrench sample. -->
<launch>
  <arg name="robot_yaml" default="$(find harness_learning)/config/robot.yaml"
       doc="robot and tool configuration; the node reads tool.d_sc [m] from it"/>
  <arg name="d_sc" default=""
       doc="[m] sensor origin to the finger-cable contact along sensor z; empty: tool.d_sc of robot_yaml"/>
  <arg name="wrench_topic" default="/ft_sensor/wrench" doc="geometry_msgs/WrenchStamped input"/>

  <node pkg="harness_learning" type="contact_force_node" name="contact_force_node" output="screen"
        required="true">
    <rosparam command="load" file="$(arg robot_yaml)" subst_value="true"/>
    <param if="$(eval d_sc != '')" name="d_sc" type="double" value="$(arg d_sc)"/>
    <remap from="ft_sensor/wrench" to="$(arg wrench_topic)"/>
  </node>
</launch>
