//! The camera driver's state machine against scripted sources (no OpenCV needed): missing
//! camera, lost camera, dropped and short frames, error limit, playback end, rate.

use radae_nav::camera::{
    validate_frame, CameraConfig, CameraDriver, CameraFrameError, DriverState, FrameSource, Opener,
    RawFrame, ReadOutcome,
};
use radae_nav::checked::Validate;
use std::collections::VecDeque;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// What the scripted device does: each open pops one entry (`None` = the open fails), and
/// the source then plays the outcomes; an exhausted script reads as `NoFrame`.
#[derive(Default)]
struct Script {
    opens: VecDeque<Option<Vec<ReadOutcome>>>,
    open_calls: usize,
}

struct ScriptOpener(Arc<Mutex<Script>>);
struct ScriptSource(VecDeque<ReadOutcome>);

impl Opener for ScriptOpener {
    fn open(&mut self) -> Result<Box<dyn FrameSource>, String> {
        let mut s = self.0.lock().unwrap();
        s.open_calls += 1;
        match s.opens.pop_front().flatten() {
            Some(reads) => Ok(Box::new(ScriptSource(reads.into()))),
            None => Err("cannot open scripted camera: no such device".into()),
        }
    }
    fn describe(&self) -> String {
        "scripted camera".into()
    }
}

impl FrameSource for ScriptSource {
    fn read(&mut self) -> ReadOutcome {
        self.0
            .pop_front()
            .unwrap_or_else(|| ReadOutcome::NoFrame("script exhausted".into()))
    }
    fn describe(&self) -> String {
        "scripted camera, open".into()
    }
}

fn frame(w: usize, h: usize, fill: u8) -> RawFrame {
    RawFrame {
        width: w,
        height: h,
        step: w * 3,
        data: vec![fill; w * h * 3],
    }
}

fn good(fill: u8) -> ReadOutcome {
    ReadOutcome::Frame(frame(4, 2, fill))
}

fn cfg() -> CameraConfig {
    CameraConfig {
        rate: 1000.0,
        error_limit: 3,
        reconnect_backoff_min: Duration::from_millis(20),
        reconnect_backoff_max: Duration::from_millis(80),
        ..Default::default()
    }
}

fn driver(c: CameraConfig, script: Script) -> (CameraDriver, Arc<Mutex<Script>>) {
    let s = Arc::new(Mutex::new(script));
    let d = CameraDriver::new(&c.validate().unwrap(), Box::new(ScriptOpener(s.clone())));
    (d, s)
}

/// Pumps until `n` frames came or `limit` passed; returns the fills seen.
fn pump(d: &mut CameraDriver, n: usize, limit: Duration) -> Vec<u8> {
    let end = Instant::now() + limit;
    let mut got = Vec::new();
    while got.len() < n && Instant::now() < end {
        if let Some(f) = d.next_frame(Duration::from_millis(50)) {
            assert_eq!(f.seq as usize, got.len());
            got.push(f.data[0]);
        }
    }
    got
}

#[test]
fn missing_camera_retries_with_backoff_and_a_clear_error() {
    let (mut d, s) = driver(cfg(), Script::default());
    let t = Instant::now();
    assert!(d.next_frame(Duration::from_millis(400)).is_none());
    let waited = t.elapsed();
    // Generous upper bounds: 2 cores shared with other jobs.
    assert!(waited >= Duration::from_millis(390) && waited < Duration::from_secs(1));
    let st = d.stats();
    // Attempts at 0, 20, 60, 140, 220, 300, 380 ms: doubling from 20, capped at 80.
    assert!((4..=8).contains(&st.open_failures), "{st:?}");
    assert_eq!(st.open_failures as usize, s.lock().unwrap().open_calls);
    assert_eq!(st.frames, 0);
    assert_eq!(d.state(), DriverState::Closed);
    assert!(st.last_error.as_deref().unwrap().contains("no such device"));
    // Still pumpable, still no panic; a zero wait returns at once.
    let t = Instant::now();
    assert!(d.next_frame(Duration::ZERO).is_none());
    assert!(t.elapsed() < Duration::from_millis(500));
}

#[test]
fn camera_appearing_later_is_picked_up() {
    let mut script = Script::default();
    script
        .opens
        .extend([None, None, Some(vec![good(1), good(2)])]);
    let (mut d, _) = driver(cfg(), script);
    assert_eq!(pump(&mut d, 2, Duration::from_secs(2)), vec![1, 2]);
    assert_eq!(d.stats().open_failures, 2);
    assert_eq!(d.stats().opens, 1);
    assert_eq!(d.state(), DriverState::Open);
}

#[test]
fn dropped_and_short_frames_are_counted_not_returned() {
    let short = RawFrame {
        data: vec![9; 4 * 2 * 3 - 1],
        ..frame(4, 2, 9)
    };
    let bad_step = RawFrame {
        step: 5,
        ..frame(4, 2, 9)
    };
    let resized = frame(8, 2, 9);
    let mut script = Script::default();
    script.opens.push_back(Some(vec![
        good(1),
        ReadOutcome::NoFrame("select timeout".into()),
        ReadOutcome::Frame(short),
        good(2),
        ReadOutcome::Frame(RawFrame::default()),
        ReadOutcome::Frame(bad_step),
        good(3),
        ReadOutcome::Frame(resized),
        good(4),
    ]));
    let (mut d, _) = driver(cfg(), script);
    assert_eq!(pump(&mut d, 4, Duration::from_secs(2)), vec![1, 2, 3, 4]);
    let st = d.stats();
    assert_eq!(st.frames, 4);
    assert_eq!(st.dropped, 1);
    assert_eq!(st.invalid, 4, "short, empty, bad step, size changed");
    assert_eq!(st.lost, 0, "never error_limit failures in a row");
    assert_eq!(st.opens, 1);
}

#[test]
fn lost_camera_is_reopened_and_streaming_resumes() {
    let mut script = Script::default();
    script.opens.extend([
        Some(vec![good(1), ReadOutcome::Lost("device unplugged".into())]),
        None, // still unplugged
        Some(vec![good(2), good(3)]),
    ]);
    let (mut d, s) = driver(cfg(), script);
    assert_eq!(pump(&mut d, 3, Duration::from_secs(2)), vec![1, 2, 3]);
    let st = d.stats();
    assert_eq!((st.opens, st.lost, st.open_failures), (2, 1, 1));
    assert_eq!(s.lock().unwrap().open_calls, 3);
}

#[test]
fn error_limit_failed_reads_reopen_the_device() {
    let mut script = Script::default();
    let stall = || ReadOutcome::NoFrame("no frame".into());
    script.opens.extend([
        Some(vec![good(1), stall(), stall(), stall(), good(99)]),
        Some(vec![good(2)]),
    ]);
    let (mut d, _) = driver(cfg(), script);
    // 99 is never read: the third stall in a row (error_limit 3) closes that source.
    assert_eq!(pump(&mut d, 2, Duration::from_secs(2)), vec![1, 2]);
    let st = d.stats();
    assert_eq!((st.dropped, st.lost, st.opens), (3, 1, 2));
    assert!(
        st.last_error
            .as_deref()
            .unwrap()
            .contains("3 failed reads in a row"),
        "{st:?}"
    );
}

#[test]
fn playback_end_stops_without_reopening() {
    let mut script = Script::default();
    script
        .opens
        .push_back(Some(vec![good(1), good(2), ReadOutcome::End]));
    let (mut d, s) = driver(cfg(), script);
    assert_eq!(pump(&mut d, 3, Duration::from_millis(300)), vec![1, 2]);
    assert_eq!(d.state(), DriverState::Ended);
    let t = Instant::now();
    assert!(d.next_frame(Duration::from_secs(1)).is_none());
    assert!(
        t.elapsed() < Duration::from_millis(500),
        "ended: no waiting"
    );
    assert_eq!(s.lock().unwrap().open_calls, 1);
}

#[test]
fn frames_come_at_most_at_rate() {
    let mut script = Script::default();
    script
        .opens
        .push_back(Some((0..6).map(good).collect::<Vec<_>>()));
    let (mut d, _) = driver(
        CameraConfig {
            rate: 50.0,
            ..cfg()
        },
        script,
    );
    let t = Instant::now();
    assert_eq!(pump(&mut d, 6, Duration::from_secs(2)).len(), 6);
    // Five periods of 20 ms between six frames.
    assert!(
        t.elapsed() >= Duration::from_millis(99),
        "{:?}",
        t.elapsed()
    );
}

#[test]
fn padded_rows_are_packed_and_checked() {
    let (w, h, step) = (2usize, 3usize, 8usize);
    let mut data = vec![0u8; step * (h - 1) + w * 3];
    for y in 0..h {
        for i in 0..w * 3 {
            data[y * step + i] = (10 * y + i) as u8;
        }
    }
    let packed = validate_frame(
        RawFrame {
            width: w,
            height: h,
            step,
            data: data.clone(),
        },
        Some((w, h)),
    )
    .unwrap();
    assert_eq!(
        packed,
        vec![0, 1, 2, 3, 4, 5, 10, 11, 12, 13, 14, 15, 20, 21, 22, 23, 24, 25]
    );
    data.pop();
    let e = validate_frame(
        RawFrame {
            width: w,
            height: h,
            step,
            data,
        },
        None,
    )
    .unwrap_err();
    assert!(
        matches!(
            e,
            CameraFrameError::Short {
                expected: 22,
                got: 21,
                ..
            }
        ),
        "{e}"
    );
}
