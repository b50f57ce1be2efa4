<!-- ROS 1: the navigation loop on the real robot: camera_node (monocular camera), hokuyo_node
     (the laser, used only as a bump sensor), safety_node (sole publisher of cmd_vel) and
     radae_node. The base driver (cmd_vel in, odom out) is the robot's own.
     roslaunch radae_nav robot.launch camera_device:=/dev/video0 hokuyo_port:=/dev/ttyACM0 -->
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
  <arg name="cfg" default="$(find radae_nav)/launch_configs/ros1"/>

  <param name="/use_sim_time" value="false"/>

  <node pkg="radae_nav" type="camera_node" name="camera_node" output="screen" respawn="true">
    <param name="device_path" value="$(arg camera_device)"/>
    <param name="file" value="$(arg camera_file)"/>
    <param name="frame_id" value="camera"/>
  </node>

  <node pkg="radae_nav" type="hokuyo_node" name="hokuyo_node" output="screen" respawn="true">
    <param name="serial_port" value="$(arg hokuyo_port)"/>
    <param name="laser_frame_id" value="laser"/>
  </node>

  <node pkg="radae_nav" type="safety_node" name="safety_node" output="screen" required="true">
    <rosparam command="load" file="$(arg cfg)/safety_node.yaml"/>
  </node>

  <node pkg="radae_nav" type="radae_node" name="radae_node" output="screen">
    <rosparam command="load" file="$(arg cfg)/radae_node.yaml"/>
    <param name="method" value="$(arg method)"/>
    <param name="model" value="$(arg model)"/>
    <param name="layers" value="$(arg layers)"/>
    <param name="seed" value="$(arg seed)"/>
    <param name="checkpoint" value="$(arg checkpoint)"/>
  </node>
</launch>
