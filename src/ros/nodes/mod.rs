//! The package's nodes, each a [`super::NodeTask`] that its binary in src/bin hands to
//! [`super::runner::run`]: the configuration from parameters, the handlers of its topics,
//! its tick and its diagnostics. The components they drive (learner, loop, safety layer,
//! simulator, drivers) stay free of ROS.

pub mod camera;
pub mod hokuyo;
pub mod radae;
pub mod safety;
pub mod sim;
