# sim_node defaults (ROS 1: loaded into ~ by the .launch files). Keep in step with
# ../ros2/sim_node.yaml (tests/ros_tools/launch_configs.rs compares them).
world: indoor
start: 0
seed: 1
rate: 40.0
camera_rate: 10.0
image_width: 640
image_height: 480
encoding: rgb8
sim_speed: 1.0
publish_clock: true
lockstep: false
lockstep_timeout: 0.5
