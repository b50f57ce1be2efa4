<!-- ROS 2: the navigation loop on the real robot: camera_node, hokuyo_node (the laser as a
     bump sensor), safety_node (sole publisher of cmd_vel) and radae_node. The base driver
     (cmd_vel in, odom out) is the robot's own.
     ros2 launch radae_nav robot.launch.xml camera_device:=/dev/video0 hokuyo_port:=/dev/ttyACM0 -->
<launch>
  <arg name="camera_device" default="/dev/video0"/>
  <!-- A video file or image sequence (frames/%04d.png) to play instead of the device. -->
  <arg name="camera_file" default=""/>
  <arg name="hokuyo_port" default="/dev/ttyACM0"/>
  <!-- paper (Algorithm 1 and eq. 5 as published) or dense (laser labels for every move,
       escape, greedy selection, tuned training; README "Methods"). -->
  <arg name="method" default="dense"/>
  <arg name="model" default="radae"/>
  <arg name="layers" default="3"/>
  <arg name="seed" default="1"/>
  <arg name="checkpoint" default="$(env HOME)/.ros/radae_nav.ckpt"/>
  <arg name="cfg" default="$(find-pkg-share radae_nav)/launch_configs/ros2"/>

  <node pkg="radae_nav" exec="camera_node" name="camera_node" output="screen" respawn="true">
    <param name="device_path" value="$(var camera_device)"/>
    <param name="file" value="$(var camera_file)"/>
    <param name="frame_id" value="camera"/>
  </node>

  <node pkg="radae_nav" exec="hokuyo_node" name="hokuyo_node" output="screen" respawn="true">
    <param name="serial_port" value="$(var hokuyo_port)"/>
    <param name="laser_frame_id" value="laser"/>
  </node>

  <node pkg="radae_nav" exec="safety_node" name="safety_node" output="screen">
    <param from="$(var cfg)/safety_node.yaml"/>
  </node>

  <node pkg="radae_nav" exec="radae_node" name="radae_node" output="screen">
    <param from="$(var cfg)/radae_node.yaml"/>
    <param name="method" value="$(var method)"/>
    <param name="model" value="$(var model)"/>
    <param name="layers" value="$(var layers)"/>
    <param name="seed" value="$(var seed)"/>
    <param name="checkpoint" value="$(var checkpoint)"/>
  </node>
</launch>
