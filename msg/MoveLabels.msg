# The laser's verdict on every move from the robot's current pose (dense self-supervision):
# would L, S and R complete without the safety layer declaring a bump? The bump test applied
# ahead of time to each move's swept corridor. Published by safety_node with every scan it
# accepts (throttled to label_rate); radae_node labels a decision's images with the latest.
uint8 MOVE_LEFT=0
uint8 MOVE_STRAIGHT=1
uint8 MOVE_RIGHT=2
std_msgs/Header header
# Per move (MOVE_*): the move's corridor is free.
bool[3] free
# Per move: robust free travel along the move's heading after its rotation, metres
# (+inf: nothing in the corridor). Free needs more than move_delta + stop_distance.
float32[3] clearance
