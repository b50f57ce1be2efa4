//! The `radae-nav` command: the experiment and its figures, recording, sharding and merging,
//! and the bags it writes and replays, read back by rosbags, mcap and Foxglove's readers.

#[path = "../support/mod.rs"]
mod support;

mod bag_foxglove;
mod bag_record;
mod bag_replay;
mod experiment_cli;
mod experiment_record;
