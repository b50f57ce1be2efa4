//! The emulator against our decoder: answers, streams, errors and faults.

use super::*;
use crate::scip::command::{Command, ScanEncoding, ScanRange};
use crate::scip::decoder::{Decoder, Reply};
use crate::scip::params::SensorParams;
use std::time::Duration;

fn run(emu: &mut Emulator, dec: &mut Decoder, cmd: &Command, now: Duration) -> Vec<Reply> {
    dec.expect(cmd);
    for o in emu.receive(&cmd.to_bytes(), now) {
        if let Output::Bytes(b) = o {
            dec.feed(&b);
        }
    }
    std::iter::from_fn(|| dec.next_frame())
        .map(|r| r.unwrap())
        .collect()
}

#[test]
fn answers_info_and_streams() {
    let mut emu = Emulator::new(DeviceModel::utm_30lx(), RoomScene::default());
    let mut dec = Decoder::new();
    let t = Duration::from_millis(1000);
    let pp = run(&mut emu, &mut dec, &Command::Parameters, t);
    let Reply::Info { fields, .. } = &pp[0] else {
        panic!()
    };
    assert_eq!(
        SensorParams::from_fields(fields).unwrap(),
        DeviceModel::utm_30lx().params
    );
    let md = Command::Stream {
        encoding: ScanEncoding::Distance3,
        range: ScanRange {
            start: 0,
            end: 1080,
            cluster: 1,
        },
        skip: 0,
        count: 0,
    };
    assert!(run(&mut emu, &mut dec, &md, t).len() == 1);
    // 1000 ms = revolution 40 in progress; the first sent is 41, done at 1050 ms.
    assert_eq!(emu.next_due(), Some(Duration::from_millis(1050)));
    for o in emu.poll(Duration::from_millis(1100)) {
        if let Output::Bytes(b) = o {
            dec.feed(&b);
        }
    }
    let frames: Vec<_> = std::iter::from_fn(|| dec.next_frame()).collect();
    assert_eq!(frames.len(), 3); // revolutions 41, 42, 43 (due 1050, 1075, 1100 ms)
    let log = emu.log();
    let log = log.lock().unwrap();
    for (f, sent) in frames.iter().zip(&log.sent) {
        let Ok(Reply::Scan(f)) = f else { panic!() };
        assert_eq!(f.timestamp, sent.timestamp);
        assert_eq!(f.distances, sent.distances);
        assert_eq!(f.distances.len(), 1081);
    }
    assert_eq!(log.sent[0].timestamp, 1025);
    // Forward (step 540): on revolution 41 the pillar (at 0.41 rad) is off the beam, which
    // meets the wall at x = 3 m.
    assert_eq!(log.sent[0].distances[540], 3000);
    let scene = RoomScene::default();
    let bearings = DeviceModel::utm_30lx().bearings();
    for (i, &d) in log.sent[0].distances.iter().enumerate() {
        assert_eq!(d, (scene.range(41, bearings[i]) * 1000.0).round() as u32);
    }
}

#[test]
fn urg_has_no_intensity_and_errors_are_statuses() {
    let mut emu = Emulator::new(DeviceModel::urg_04lx(), RoomScene::default());
    let mut dec = Decoder::new();
    let t = Duration::from_millis(10);
    let ge = Command::Single {
        encoding: ScanEncoding::DistanceIntensity3,
        range: ScanRange {
            start: 44,
            end: 725,
            cluster: 0,
        },
    };
    let r = run(&mut emu, &mut dec, &ge, t);
    assert!(matches!(&r[0], Reply::Status { status, .. } if status.as_str() == "0E"));
    let gd = Command::Single {
        encoding: ScanEncoding::Distance3,
        range: ScanRange {
            start: 44,
            end: 800,
            cluster: 0,
        },
    };
    let r = run(&mut emu, &mut dec, &gd, t);
    assert!(matches!(&r[0], Reply::Status { status, .. } if status.as_str() == "04"));
    run(&mut emu, &mut dec, &Command::LaserOn, t);
    let gd = Command::Single {
        encoding: ScanEncoding::Distance3,
        range: ScanRange {
            start: 44,
            end: 725,
            cluster: 2,
        },
    };
    let r = run(&mut emu, &mut dec, &gd, Duration::from_millis(500));
    let Reply::Scan(f) = &r[0] else { panic!() };
    assert_eq!(f.distances.len(), 341);
    let t1 = run(&mut emu, &mut dec, &Command::Time(1), t);
    assert!(matches!(&t1[0], Reply::Status { status, .. } if status.as_str() == "04"));
}

#[test]
fn closure_sources_and_error_codes() {
    // 1 m everywhere except: step 0 no return, step 1 too near, step 2 beyond DMAX; the
    // closure also returns one echo too few.
    let source = |_: u64, bearings: &[f64]| -> Vec<Echo> {
        (0..bearings.len() - 1)
            .map(|i| Echo {
                range_m: [f64::NAN, 0.01, 70.0].get(i).copied().unwrap_or(1.0),
                intensity: 100.0,
            })
            .collect()
    };
    let mut emu = Emulator::new(DeviceModel::utm_30lx(), source);
    let mut dec = Decoder::new();
    run(&mut emu, &mut dec, &Command::LaserOn, Duration::ZERO);
    let gd = Command::Single {
        encoding: ScanEncoding::Distance3,
        range: ScanRange {
            start: 0,
            end: 1080,
            cluster: 0,
        },
    };
    let r = run(&mut emu, &mut dec, &gd, Duration::from_millis(100));
    let Reply::Scan(f) = &r[0] else { panic!() };
    assert_eq!(&f.distances[..4], &[1, 1, 1, 1000]);
    assert_eq!(f.distances[1080], 1); // the missing echo
    let p = &emu.model().params;
    assert!(p.distance_to_range(f.distances[0]).is_nan());
    assert_eq!(p.distance_to_range(f.distances[3]), 1.0);
}

#[test]
fn faults_are_seeded_and_logged() {
    let faults = FaultConfig {
        seed: 7,
        bad_checksum_rate: 0.3,
        drop_byte_rate: 0.3,
        ..FaultConfig::default()
    };
    let mut emu = Emulator::new(DeviceModel::utm_30lx(), RoomScene::default()).with_faults(faults);
    let mut dec = Decoder::new();
    let md = Command::Stream {
        encoding: ScanEncoding::DistanceIntensity3,
        range: ScanRange {
            start: 0,
            end: 1080,
            cluster: 1,
        },
        skip: 0,
        count: 0,
    };
    run(&mut emu, &mut dec, &md, Duration::ZERO);
    for o in emu.poll(Duration::from_millis(2500)) {
        if let Output::Bytes(b) = o {
            dec.feed(&b);
        }
    }
    let out: Vec<_> = std::iter::from_fn(|| dec.next_frame()).collect();
    let log = emu.log();
    let log = log.lock().unwrap();
    assert_eq!(log.sent.len(), 99);
    let faulty = log.sent.iter().filter(|s| s.fault.is_some()).count();
    assert!(faulty > 30, "{faulty}");
    // Every accepted scan is a clean one, with the truth's content.
    for r in out.iter().flatten() {
        let Reply::Scan(f) = r else { continue };
        let s = log
            .sent
            .iter()
            .find(|s| s.timestamp == f.timestamp)
            .unwrap();
        assert!(s.fault.is_none());
        assert_eq!(f.distances, s.distances);
        assert_eq!(f.intensities, s.intensities);
    }
    let accepted = out
        .iter()
        .filter(|r| matches!(r, Ok(Reply::Scan(_))))
        .count();
    assert!(accepted >= 99 - 2 * faulty, "{accepted}");
}
