//! The Hokuyo driver against the emulator over a pty pair (and TCP): streaming at 40 Hz with
//! no scan lost and ranges equal to the emulator's truth, and every injected fault handled.

use radae_nav::checked::Validate;
use radae_nav::scip::driver::{ConnectionState, Driver, DriverConfig, Scan};
use radae_nav::scip::emulator::link::{PtyLink, Running, TcpLink};
use radae_nav::scip::emulator::{
    DeviceModel, EmulatorLog, Fault, FaultConfig, RoomScene, SentScan,
};
use radae_nav::scip::Emulator;
use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

struct Rig {
    driver: Driver,
    log: Arc<Mutex<EmulatorLog>>,
    model: DeviceModel,
    _emu: Running,
    _dir: tempfile::TempDir,
}

fn pty_rig(model: DeviceModel, faults: FaultConfig, cfg: DriverConfig) -> Rig {
    pty_rig_drift(model, faults, cfg, 0.0)
}

/// `drift_ppm`: the emulated device's clock runs this much fast.
fn pty_rig_drift(
    model: DeviceModel,
    faults: FaultConfig,
    cfg: DriverConfig,
    drift_ppm: f64,
) -> Rig {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("hokuyo");
    let link = PtyLink::new(&path).unwrap();
    let emu = Emulator::new(model.clone(), RoomScene::default()).with_faults(faults);
    let log = emu.log();
    let running = Running::spawn(emu, link, drift_ppm);
    let cfg = DriverConfig {
        serial_port: path.to_string_lossy().into_owned(),
        ..cfg
    }
    .validate()
    .unwrap();
    Rig {
        driver: Driver::new(cfg),
        log,
        model,
        _emu: running,
        _dir: dir,
    }
}

fn tcp_rig(model: DeviceModel, faults: FaultConfig, cfg: DriverConfig) -> Rig {
    let link = TcpLink::bind("127.0.0.1:0".parse().unwrap()).unwrap();
    let addr = link.local_addr();
    let emu = Emulator::new(model.clone(), RoomScene::default()).with_faults(faults);
    let log = emu.log();
    let running = Running::spawn(emu, link, 0.0);
    let cfg = DriverConfig {
        ip_address: addr.ip().to_string(),
        ip_port: addr.port(),
        ..cfg
    }
    .validate()
    .unwrap();
    Rig {
        driver: Driver::new(cfg),
        log,
        model,
        _emu: running,
        _dir: tempfile::tempdir().unwrap(),
    }
}

/// Scans for `secs` after the first one, with their receive instants.
fn collect(rig: &mut Rig, secs: f64) -> Vec<(Instant, Scan)> {
    let mut out: Vec<(Instant, Scan)> = Vec::new();
    let start = Instant::now();
    let limit = Duration::from_secs_f64(secs);
    // The first scan must come quickly: start-up is a handful of round trips.
    while out.first().is_none_or(|(t0, _)| t0.elapsed() < limit) {
        assert!(
            start.elapsed() < limit + Duration::from_secs(10),
            "driver stuck: {:?}",
            rig.driver.diagnostics()
        );
        if let Some(s) = rig.driver.next_scan(Duration::from_millis(200)) {
            out.push((Instant::now(), s));
        }
    }
    out
}

/// Every scan is one the emulator sent clean, with exactly its content, in metres too.
fn assert_truth(rig: &Rig, scans: &[(Instant, Scan)]) -> HashMap<u32, SentScan> {
    let log = rig.log.lock().unwrap();
    let by_ts: HashMap<u32, SentScan> = log.sent.iter().map(|s| (s.timestamp, s.clone())).collect();
    let p = &rig.model.params;
    for (_, s) in scans {
        let sent = by_ts
            .get(&s.device_timestamp)
            .unwrap_or_else(|| panic!("scan {} never sent", s.device_timestamp));
        assert!(
            sent.fault.is_none(),
            "a corrupted scan was accepted: {sent:?}"
        );
        assert_eq!(s.frame.distances, sent.distances);
        assert_eq!(s.frame.intensities, sent.intensities);
        assert_eq!(s.scan.ranges.len(), sent.distances.len());
        for (r, &d) in s.scan.ranges.iter().zip(&sent.distances) {
            assert_eq!(r.to_bits(), p.distance_to_range(d).to_bits());
        }
    }
    by_ts
}

/// Timestamps of consecutive scans differ by one period (ms).
fn assert_consecutive(scans: &[(Instant, Scan)], period_ms: u32) {
    for w in scans.windows(2) {
        let d = w[1]
            .1
            .device_timestamp
            .wrapping_sub(w[0].1.device_timestamp);
        assert_eq!(
            d,
            period_ms,
            "gap between scans {:?}",
            (w[0].1.device_timestamp, w[1].1.device_timestamp)
        );
    }
}

fn streaming_no_loss(secs: f64) {
    // The device clock runs 100 ppm fast: 100 us per second, 6 ms over the long run.
    let mut rig = pty_rig_drift(
        DeviceModel::utm_30lx(),
        FaultConfig::default(),
        DriverConfig::default(),
        100.0,
    );
    let scans = collect(&mut rig, secs);
    assert_truth(&rig, &scans);
    assert_consecutive(&scans, 25);
    let expected = (secs * 40.0) as usize;
    assert!(
        scans.len() + 2 >= expected,
        "{} scans in {secs} s",
        scans.len()
    );
    let d = rig.driver.diagnostics();
    assert_eq!(
        (d.corrupted, d.missed, d.timeouts, d.connections),
        (0, 0, 0, 1),
        "{d:?}"
    );
    assert_eq!(d.state, ConnectionState::Streaming);
    assert_eq!(
        d.identity.as_ref().unwrap().product,
        "SOKUIKI Sensor TOP-URG UTM-30LX"
    );
    // Measured on receive instants over the last second: loose, the machine is shared.
    assert!((d.scan_rate_hz - 40.0).abs() < 6.0, "{}", d.scan_rate_hz);
    // The LaserScan geometry comes from PP: 1081 beams, -135..135 deg, 0.25 deg.
    let s = &scans[0].1.scan;
    assert_eq!(s.ranges.len(), 1081);
    assert!((s.angle_min + 135f64.to_radians()).abs() < 1e-9);
    assert!((s.angle_max - 135f64.to_radians()).abs() < 1e-9);
    assert!((s.scan_time - 0.025).abs() < 1e-12);
    // Stamps advance by the device period once the envelope has settled (first second).
    for w in scans[40..].windows(2) {
        let dt = w[1].1.scan.stamp - w[0].1.scan.stamp;
        // 10 ms: the envelope may still find a less-delayed sample on a loaded machine.
        assert!((dt - 0.025).abs() < 0.010, "stamp step {dt}");
    }
    // A fast device clock: fewer host seconds per device second, drift about -100 ppm
    // (fitted once the window spans 10 s).
    if secs >= 30.0 {
        assert!(
            (d.clock_drift_ppm + 100.0).abs() < 30.0,
            "drift {}",
            d.clock_drift_ppm
        );
    }
    // Latency: host receive time minus the scan's stamp (stamp = start of the revolution).
    let lat: Vec<f64> = scans
        .iter()
        .map(|(_, s)| s.received - s.scan.stamp)
        .collect();
    let mean = lat.iter().sum::<f64>() / lat.len() as f64;
    let max = lat.iter().cloned().fold(f64::MIN, f64::max);
    eprintln!(
        "streamed {} scans in {secs} s ({:.2} scans/s), drift {:.1} ppm, \
         receive - stamp: mean {:.1} ms, max {:.1} ms",
        scans.len(),
        (scans.len() - 1) as f64 / (scans.last().unwrap().0 - scans[0].0).as_secs_f64(),
        d.clock_drift_ppm,
        mean * 1e3,
        max * 1e3
    );
}

#[test]
fn pty_40hz_5s_no_scan_lost_ranges_equal_truth() {
    streaming_no_loss(5.0);
}

#[test]
#[ignore = "60 s run; cargo test -- --ignored"]
fn pty_40hz_60s_no_scan_lost_ranges_equal_truth() {
    streaming_no_loss(60.0);
}

#[test]
fn urg_04lx_with_intensity_falls_back_skip_and_cluster() {
    let cfg = DriverConfig {
        publish_intensity: true,
        skip: 1,
        cluster: 3,
        angle_min: -1.0,
        angle_max: 1.0,
        ..DriverConfig::default()
    };
    let mut rig = pty_rig(DeviceModel::urg_04lx(), FaultConfig::default(), cfg);
    let scans = collect(&mut rig, 1.5);
    assert_truth(&rig, &scans);
    // 10 Hz, every other scan sent: 200 ms between timestamps.
    assert_consecutive(&scans, 200);
    let d = rig.driver.diagnostics();
    assert!(d.intensity_unavailable);
    let p = &rig.model.params;
    let s = &scans[0].1.scan;
    // Steps for +-1 rad: round(1 / (2 pi / 1024)) = 163 either side of 384.
    let n = (384 + 163 - (384 - 163)) / 3 + 1;
    assert_eq!(s.ranges.len(), n);
    assert!((s.angle_min - p.step_to_angle(384 - 163)).abs() < 1e-12);
    assert!((s.angle_increment - 3.0 * p.step_angle()).abs() < 1e-12);
    assert!((s.scan_time - 0.2).abs() < 1e-12);
    assert!(s.intensities.is_empty());
}

#[test]
fn utm_intensity_over_tcp() {
    let cfg = DriverConfig {
        publish_intensity: true,
        calibrate_time: true,
        ..DriverConfig::default()
    };
    let mut rig = tcp_rig(DeviceModel::utm_30lx(), FaultConfig::default(), cfg);
    let scans = collect(&mut rig, 1.0);
    assert_truth(&rig, &scans);
    assert_consecutive(&scans, 25);
    let s = &scans[0].1.scan;
    assert_eq!(s.intensities.len(), 1081);
    assert_eq!(s.intensities[540], scans[0].1.frame.intensities[540] as f32);
    // TM was used: TM0, TM1 x 10, TM2 in the command log.
    let log = rig.log.lock().unwrap();
    assert_eq!(log.commands.iter().filter(|c| *c == "TM1").count(), 10);
    // Calibrated latency is small on loopback: less than a scan period plus scheduling.
    let lat = rig.driver.diagnostics().latency_s;
    assert!((0.0..0.1).contains(&lat), "latency {lat}");
    eprintln!("calibrated latency over loopback TCP: {:.2} ms", lat * 1e3);
}

#[test]
fn corrupted_frames_are_dropped_and_counted() {
    let faults = FaultConfig {
        seed: 11,
        bad_checksum_rate: 0.05,
        drop_byte_rate: 0.05,
        ..FaultConfig::default()
    };
    // A high error_limit so that a rare burst does not reconnect (tested separately).
    let cfg = DriverConfig {
        error_limit: 50,
        ..DriverConfig::default()
    };
    let mut rig = pty_rig(DeviceModel::utm_30lx(), faults, cfg);
    let scans = collect(&mut rig, 4.0);
    let by_ts = assert_truth(&rig, &scans);
    let got: std::collections::HashSet<u32> =
        scans.iter().map(|(_, s)| s.device_timestamp).collect();
    let log = rig.log.lock().unwrap();
    let (first, last) = (
        scans[0].1.device_timestamp,
        scans.last().unwrap().1.device_timestamp,
    );
    let window: Vec<&SentScan> = log
        .sent
        .iter()
        .filter(|s| (first..=last).contains(&s.timestamp))
        .collect();
    let faulty = window.iter().filter(|s| s.fault.is_some()).count() as u64;
    // A clean frame after a clean frame is always received (a dropped final LF can merge a
    // corrupted frame with the next one, losing both).
    for w in window.windows(2) {
        if w[0].fault.is_none() && w[1].fault.is_none() {
            assert!(
                got.contains(&w[1].timestamp),
                "clean scan {} lost; first {first}; faults: {:?}",
                w[1].timestamp,
                window
                    .iter()
                    .filter(|s| s.fault.is_some())
                    .map(|s| (s.timestamp, s.fault))
                    .collect::<Vec<_>>()
            );
        }
    }
    let d = rig.driver.diagnostics();
    assert!(faulty >= 5, "{faulty}");
    assert!(
        d.corrupted >= 1 && d.corrupted <= faulty + 1,
        "{} vs {faulty}",
        d.corrupted
    );
    assert_eq!(d.missed as usize, window.len() - got.len(), "{d:?}");
    assert_eq!(d.connections, 1);
    assert!(by_ts.len() >= scans.len());
    eprintln!(
        "{} frames, {faulty} corrupted by the emulator, {} counted corrupted, {} missed",
        window.len(),
        d.corrupted,
        d.missed
    );
}

#[test]
fn error_limit_reconnects() {
    // Every frame from scan 60 to 79 has a bad checksum: 4 in a row reach the limit.
    let schedule = (60..80).map(|i| (i, Fault::BadChecksum)).collect();
    let faults = FaultConfig {
        schedule,
        ..FaultConfig::default()
    };
    let mut rig = pty_rig(DeviceModel::utm_30lx(), faults, DriverConfig::default());
    let scans = collect(&mut rig, 3.5);
    assert_truth(&rig, &scans);
    let d = rig.driver.diagnostics();
    assert!(d.connections >= 2, "{d:?}");
    assert!(d.corrupted >= 4);
    assert!(d.last_error.is_some());
}

#[test]
fn short_stall_is_ridden_out_long_stall_reconnects() {
    // 40 Hz from boot: scan index ~ 40 per second. A 300 ms stall early, a 1.5 s one later.
    let faults = FaultConfig {
        schedule: vec![
            (60, Fault::Stall(Duration::from_millis(300))),
            (140, Fault::Stall(Duration::from_millis(1500))),
        ],
        ..FaultConfig::default()
    };
    let mut rig = pty_rig(DeviceModel::utm_30lx(), faults, DriverConfig::default());
    let scans = collect(&mut rig, 7.0);
    assert_truth(&rig, &scans);
    let d = rig.driver.diagnostics().clone();
    let log = rig.log.lock().unwrap();
    assert_eq!(log.link_faults.len(), 2, "{:?}", log.link_faults);
    // The short stall: no reconnect, the skipped scans are counted missed.
    // The long one: a scan timeout and a reconnect, then streaming again.
    assert_eq!(d.timeouts, 1, "{d:?}");
    assert_eq!(d.connections, 2, "{d:?}");
    assert!(d.missed >= 10, "{d:?}");
    let after = scans
        .iter()
        .filter(|(_, s)| s.device_timestamp as u64 > 140 * 25 + 1500)
        .count();
    assert!(after > 40, "{after} scans after the long stall");
}

fn disconnect_recovers(mut rig: Rig) {
    let scans = collect(&mut rig, 5.0);
    assert_truth(&rig, &scans);
    let d = rig.driver.diagnostics().clone();
    let log = rig.log.lock().unwrap();
    assert_eq!(log.link_up_at.len(), 1, "{:?}", log.link_faults);
    let back = log.link_up_at[0];
    let first_after = scans
        .iter()
        .find(|(t, _)| *t > back)
        .expect("no scan after the device came back");
    let delay = first_after.0 - back;
    assert!(
        delay < Duration::from_secs(2),
        "reconnected {delay:?} after the device returned"
    );
    assert_eq!(d.connections, 2, "{d:?}");
    assert!(d.connect_failures >= 1, "{d:?}");
    eprintln!(
        "{}: scan again {:.0} ms after the device returned ({} failed attempts meanwhile)",
        d.link,
        delay.as_secs_f64() * 1e3,
        d.connect_failures
    );
}

#[test]
fn pty_unplug_reconnects_within_2s_of_return() {
    let faults = FaultConfig {
        schedule: vec![(80, Fault::Disconnect(Duration::from_millis(1200)))],
        ..FaultConfig::default()
    };
    disconnect_recovers(pty_rig(
        DeviceModel::utm_30lx(),
        faults,
        DriverConfig::default(),
    ));
}

#[test]
fn tcp_device_gone_reconnects_within_2s_of_return() {
    let faults = FaultConfig {
        schedule: vec![(80, Fault::Disconnect(Duration::from_millis(1200)))],
        ..FaultConfig::default()
    };
    disconnect_recovers(tcp_rig(
        DeviceModel::utm_30lx(),
        faults,
        DriverConfig::default(),
    ));
}

#[test]
fn stale_stream_from_a_dead_host_is_cleaned_up_pty() {
    let mut rig = pty_rig(
        DeviceModel::utm_30lx(),
        FaultConfig::default(),
        DriverConfig::default(),
    );
    // A previous host started streaming and died without QT: the device streams on, and the
    // port holds half a frame of old data.
    {
        let path = rig.driver.config().serial_port.clone();
        let mut old = serialport::new(&path, 115_200)
            .timeout(Duration::from_millis(100))
            .open_native()
            .unwrap();
        use std::io::{Read, Write};
        old.write_all(b"MD0000108001000\n").unwrap();
        let mut buf = [0u8; 5000];
        std::thread::sleep(Duration::from_millis(150));
        let _ = old.read(&mut buf);
    }
    std::thread::sleep(Duration::from_millis(100));
    let scans = collect(&mut rig, 2.0);
    assert_truth(&rig, &scans);
    assert_consecutive(&scans, 25);
    let d = rig.driver.diagnostics();
    assert_eq!((d.connections, d.corrupted), (1, 0), "{d:?}");
    assert!(scans.len() >= 75, "{}", scans.len());
}

#[test]
fn stale_tcp_client_does_not_lock_the_device() {
    let mut rig = tcp_rig(
        DeviceModel::utm_30lx(),
        FaultConfig::default(),
        DriverConfig::default(),
    );
    // A host that connected, started a stream, and hung without closing its socket.
    let addr = format!(
        "{}:{}",
        rig.driver.config().ip_address,
        rig.driver.config().ip_port
    );
    let mut old = std::net::TcpStream::connect(addr).unwrap();
    use std::io::Write;
    old.write_all(b"MD0000108001000\n").unwrap();
    std::thread::sleep(Duration::from_millis(200));
    let scans = collect(&mut rig, 1.5);
    assert_truth(&rig, &scans);
    assert_consecutive(&scans, 25);
    assert!(scans.len() >= 55, "{}", scans.len());
    drop(old);
}

/// Kills (by PID, via the handle) a process this test started, however the test ends.
struct Child(std::process::Child);
impl Drop for Child {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn emulator_binary_on_a_socat_pty_pair() {
    use std::process::{Command, Stdio};
    let dir = tempfile::tempdir().unwrap();
    let dev = dir.path().join("dev");
    let host = dir.path().join("host");
    let _socat = Child(
        Command::new("socat")
            .arg(format!("pty,raw,echo=0,link={}", dev.display()))
            .arg(format!("pty,raw,echo=0,link={}", host.display()))
            .stderr(Stdio::null())
            .spawn()
            .expect("socat is missing: run scripts/install-test-deps.sh"),
    );
    let t0 = Instant::now();
    while !(dev.exists() && host.exists()) {
        assert!(t0.elapsed() < Duration::from_secs(5), "socat made no ptys");
        std::thread::sleep(Duration::from_millis(20));
    }
    let mut emu = Child(
        Command::new(env!("CARGO_BIN_EXE_hokuyo_emulator"))
            .args(["--model", "urg-04lx", "--serial"])
            .arg(&dev)
            .stdout(Stdio::piped())
            .spawn()
            .expect("start hokuyo_emulator"),
    );
    let mut line = String::new();
    use std::io::BufRead;
    std::io::BufReader::new(emu.0.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    assert!(line.starts_with("serving "), "{line:?}");
    let cfg = DriverConfig {
        serial_port: host.to_string_lossy().into_owned(),
        ..DriverConfig::default()
    }
    .validate()
    .unwrap();
    let mut driver = Driver::new(cfg);
    let mut scans = Vec::new();
    let t0 = Instant::now();
    while scans.len() < 15 {
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "{:?}",
            driver.diagnostics()
        );
        if let Some(s) = driver.next_scan(Duration::from_millis(200)) {
            scans.push(s);
        }
    }
    // URG-04LX: 682 steps (44..=725), 10 Hz, ranges equal to the room at the scan's index.
    let model = DeviceModel::urg_04lx();
    let scene = RoomScene::default();
    for w in scans.windows(2) {
        assert_eq!(w[1].device_timestamp - w[0].device_timestamp, 100);
    }
    for s in &scans {
        assert_eq!(s.frame.distances.len(), 682);
        let index = s.device_timestamp as u64 / 100;
        for (k, &d) in s.frame.distances.iter().enumerate() {
            let r = scene.range(index, model.params.step_to_angle(44 + k as u32));
            assert_eq!(d, (r * 1000.0).round() as u32);
        }
    }
    let d = driver.diagnostics();
    assert_eq!(
        d.identity.as_ref().unwrap().product,
        "SOKUIKI Sensor URG-04LX"
    );
    assert_eq!(d.params.as_ref().unwrap().ares, 1024);
}
