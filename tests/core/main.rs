//! The pure core, with no ROS and no peers: the simulator against analytic answers, the
//! safety layer in open and closed loop on it, the learners' sanity and the pools' memory.

#[path = "../support/mod.rs"]
mod support;

mod learn_sanity;
mod pools_memory;
mod safety_closed_loop;
mod safety_layer;
mod sim_basics;
mod sim_shapes;
