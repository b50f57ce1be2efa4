//! Shared by the integration tests (each tests/<area>/main.rs declares it): real peers
//! started and always cleaned up, one way to give a test a process and a network namespace
//! of its own, and the simulator and safety fixtures. Only declares and re-exports.

#![allow(dead_code)]

/// Frames and checks for the camera_node tests (OpenCV writes the test media).
#[cfg(feature = "camera")]
pub mod camera_frames;
/// Test worlds and simulator settings with known answers.
pub mod fixtures;
/// A process, and a network namespace, of a test's own.
pub mod isolate;
/// Child processes: start, wait, read, clean up; required peers.
pub mod process;
/// ROS 1 peers.
pub mod ros1;
/// ROS 2 peers.
pub mod ros2;

// Not every binary uses every part.
#[allow(unused_imports)]
pub use isolate::*;
#[allow(unused_imports)]
pub use process::*;
#[allow(unused_imports)]
pub use ros1::*;
#[allow(unused_imports)]
pub use ros2::*;
