<!-- ROS 2: the navigation loop on the embedded simulator (sim_node, safety_node, radae_node)
     in simulated time. ros2 launch radae_nav sim.launch.xml world:=office sim_speed:=4 -->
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
  <arg name="cfg" default="$(find-pkg-share radae_nav)/launch_configs/ros2"/>

  <!-- sim_node is the clock: it publishes /clock and does not follow it. -->
  <node pkg="radae_nav" exec="sim_node" name="sim_node" output="screen">
    <param from="$(var cfg)/sim_node.yaml"/>
    <param name="world" value="$(var world)"/>
    <param name="start" value="$(var start)"/>
    <param name="seed" value="$(var seed)"/>
    <param name="sim_speed" value="$(var sim_speed)"/>
    <param name="lockstep" value="$(var lockstep)"/>
    <param name="image_width" value="$(var image_width)"/>
    <param name="image_height" value="$(var image_height)"/>
    <param name="encoding" value="$(var encoding)"/>
  </node>

  <node pkg="radae_nav" exec="safety_node" name="safety_node" output="screen">
    <param from="$(var cfg)/safety_node.yaml"/>
    <param name="use_sim_time" value="true"/>
  </node>

  <node pkg="radae_nav" exec="radae_node" name="radae_node" output="screen">
    <param from="$(var cfg)/radae_node.yaml"/>
    <param name="use_sim_time" value="true"/>
    <param name="method" value="$(var method)"/>
    <param name="model" value="$(var model)"/>
    <param name="layers" value="$(var layers)"/>
    <param name="seed" value="$(var seed)"/>
    <param name="checkpoint" value="$(var checkpoint)"/>
  </node>
</launch>
