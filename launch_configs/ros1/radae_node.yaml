# radae_node defaults (ROS 1). Keep in step with ../ros2/radae_node.yaml.
method: dense
model: radae
layers: 3
seed: 1
checkpoint: ""
checkpoint_period: 25
frame_rate: 10.0
paused: false
batch_size: 5
trap_bumps: 3
selection:
  mu1: 0.45
  mu2: 0.95
