<!-- ROS 1: the navigation loop on the embedded simulator (sim_node, safety_node, radae_node)
     in simulated time. roslaunch radae_nav sim.launch world:=office sim_speed:=4 -->
<launch>
  <arg name="world" default="indoor"/>
  <arg name="start" default="0"/>
  <arg name="seed" default="1"/>
  <!-- paper (Algorithm 1 and eq. 5 as published) or dense (laser labels for every move,
       escape, greedy selection, tuned training; README "Methods"). -->
  <arg name="method" default="dense"/>
  <arg name="model" default="radae"/>
  <arg name="layers" default="3"/>
  <arg name="checkpoint" default=""/>
  <arg name="sim_speed" default="1.0"/>
  <arg name="lockstep" default="false"/>
  <arg name="image_width" default="640"/>
  <arg name="image_height" default="480"/>
  <arg name="encoding" default="rgb8"/>
  <arg name="cfg" default="$(find radae_nav)/launch_configs/ros1"/>

  <!-- sim_node publishes /clock; every node follows it. -->
  <param name="/use_sim_time" value="true"/>

  <node pkg="radae_nav" type="sim_node" name="sim_node" output="screen" required="true">
    <rosparam command="load" file="$(arg cfg)/sim_node.yaml"/>
    <param name="world" value="$(arg world)"/>
    <param name="start" value="$(arg start)"/>
    <param name="seed" value="$(arg seed)"/>
    <param name="sim_speed" value="$(arg sim_speed)"/>
    <param name="lockstep" value="$(arg lockstep)"/>
    <param name="image_width" value="$(arg image_width)"/>
    <param name="image_height" value="$(arg image_height)"/>
    <param name="encoding" value="$(arg encoding)"/>
  </node>

  <node pkg="radae_nav" type="safety_node" name="safety_node" output="screen" required="true">
    <rosparam command="load" file="$(arg cfg)/safety_node.yaml"/>
  </node>

  <node pkg="radae_nav" type="radae_node" name="radae_node" output="screen" required="true">
    <rosparam command="load" file="$(arg cfg)/radae_node.yaml"/>
    <param name="method" value="$(arg method)"/>
    <param name="model" value="$(arg model)"/>
    <param name="layers" value="$(arg layers)"/>
    <param name="seed" value="$(arg seed)"/>
    <param name="checkpoint" value="$(arg checkpoint)"/>
  </node>
</launch>
