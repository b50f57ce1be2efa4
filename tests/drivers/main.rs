//! The device drivers: SCIP 2.0 against the Hokuyo emulator, PyPI hokuyolx and properties of
//! the protocol; the camera's settings, calibration and capture over OpenCV (feature `camera`).

#[path = "../support/mod.rs"]
mod support;

mod camera_config_info;
mod camera_driver;
mod camera_opencv;
mod scip_driver;
mod scip_hokuyolx;
mod scip_proptest;
