//! # radae_nav
//!
//! Self-supervised visual navigation with Reinforced Adaptive Denoising Autoencoders
//! (RA-DAE), after Ganegedara, Ott and Ramos, *Learning to Navigate by Growing Deep Networks*.
//!
//! A robot with one monocular camera makes discrete 1 m moves (left, straight, right).
//! Each move is labelled by whether it ended in a bump, and that label trains the
//! head of the move taken (Algorithm 1). The hidden layers grow and shrink online
//! (Increment, Merge, Pool) under a Q-learning controller (section 4).
//!
//! The crate is split like the domain:
//!
//! - [`action`]: the three discrete moves.
//! - [`preprocess`]: camera frame to network input (section 5).
//! - [`learn`]: RA-DAE, SDAE and logistic regression (sections 3-4).
//! - [`nav`]: the self-supervised navigation loop (section 4, Algorithm 1, eq. 5) and metrics.
//! - [`sim`]: an embedded 2-D simulator with a ray-cast camera and a laser.
//! - [`safety`]: laser bump detection, stop, reverse to the last safe pose.
//! - [`scip`]: the Hokuyo SCIP 2.0 protocol and a device emulator.
//! - [`camera`]: camera capture (OpenCV under feature `camera`), camera_info, diagnostics.
//! - [`experiment`]: the paper's experiment (section 5), its table and figures.
//! - [`bench`]: the timings behind `radae-nav bench` (above [`method`], which it times).
//! - [`checked`]: the one pattern of checked configurations ([`checked::Validate`]).
//! - [`bag`]: recording ROS 2 topics to rosbag2 (MCAP) bags; reading those and ROS 1 bags.
//!
//! Everything here is pure: data in, data out. ROS, devices, the clock and the disk
//! live in thin adapters at the edges.

#![warn(missing_docs)]
// Every unsafe fn says what its caller must guarantee, every unsafe block why it does.
#![warn(clippy::missing_safety_doc, clippy::undocumented_unsafe_blocks)]

pub mod action;
pub mod bag;
pub mod bench;
pub mod camera;
pub mod checked;
pub mod experiment;
pub mod fsutil;
pub mod geometry;
pub mod learn;
pub mod method;
pub mod nav;
pub mod preprocess;
pub mod ros;
pub mod safety;
pub mod scip;
pub mod sensors;
pub mod sim;

pub use action::Action;
