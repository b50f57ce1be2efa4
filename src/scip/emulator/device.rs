//! The emulated device models (UTM-30LX, URG-04LX): their PP and VV answers.

use crate::scip::params::{DeviceIdentity, SensorParams};

/// A device model: its PP parameters, VV identity and what it supports.
#[derive(Debug, Clone, PartialEq)]
pub struct DeviceModel {
    /// PP answer.
    pub params: SensorParams,
    /// VV answer.
    pub identity: DeviceIdentity,
    /// Whether GE / ME exist (the URG-04LX has no intensity: they answer 0E).
    pub intensity: bool,
    /// The error code sent for a beam with no return (any value below DMIN is an error code).
    pub no_echo_code: u32,
}

impl DeviceModel {
    /// UTM-30LX: 1081 steps (AMIN 0 .. AMAX 1080), front 540, ARES 1440 (0.25 deg), 2400 rpm
    /// (40 Hz), 23 mm .. 60 m.
    pub fn utm_30lx() -> DeviceModel {
        DeviceModel {
            params: SensorParams {
                model: "UTM-30LX".into(),
                dmin: 23,
                dmax: 60000,
                ares: 1440,
                amin: 0,
                amax: 1080,
                afrt: 540,
                scan_rpm: 2400,
            },
            identity: DeviceIdentity {
                vendor: "Hokuyo Automatic Co.,Ltd.".into(),
                product: "SOKUIKI Sensor TOP-URG UTM-30LX".into(),
                firmware: "1.19.00(radae_nav emulator)".into(),
                protocol: "SCIP 2.0".into(),
                serial: "EMU30LX0001".into(),
            },
            intensity: true,
            no_echo_code: 1,
        }
    }

    /// URG-04LX: AMIN 44 .. AMAX 725, front 384, ARES 1024, 600 rpm (10 Hz), 20 mm .. 5.6 m.
    pub fn urg_04lx() -> DeviceModel {
        DeviceModel {
            params: SensorParams {
                model: "URG-04LX".into(),
                dmin: 20,
                dmax: 5600,
                ares: 1024,
                amin: 44,
                amax: 725,
                afrt: 384,
                scan_rpm: 600,
            },
            identity: DeviceIdentity {
                vendor: "Hokuyo Automatic Co.,Ltd.".into(),
                product: "SOKUIKI Sensor URG-04LX".into(),
                firmware: "3.3.00(radae_nav emulator)".into(),
                protocol: "SCIP 2.0".into(),
                serial: "EMU04LX0001".into(),
            },
            intensity: false,
            no_echo_code: 0,
        }
    }

    /// Scan period in microseconds: 60 s / SCAN.
    pub fn period_us(&self) -> u64 {
        60_000_000 / self.params.scan_rpm as u64
    }

    /// Bearings of every step AMIN..=AMAX.
    pub fn bearings(&self) -> Vec<f64> {
        (self.params.amin..=self.params.amax)
            .map(|s| self.params.step_to_angle(s))
            .collect()
    }
}
