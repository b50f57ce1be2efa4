//! Shared by the camera_node tests (feature `camera`): frames with their index drawn in,
//! written as an image sequence or a video with OpenCV, and the checks on what a peer
//! received (tests/support/camera_peer_ros1.py, driver_peer_ros2.py).

use super::process::{interrupt, JsonLines, Peer};
use opencv::core::{Mat, Size, Vector};
use opencv::prelude::*;
use opencv::{imgcodecs, videoio};
use serde_json::Value;
use std::path::Path;
use std::time::{Duration, Instant};

pub const W: usize = 640;
pub const H: usize = 480;
/// The top-left block holding the frame index (STEP k in every channel).
pub const BLOCK: usize = 64;
/// Grey levels per frame index in the block: indices up to 42 fit in a byte.
pub const STEP: usize = 6;

/// Frame `k`: the index drawn as a flat block at the top left, and around it a pattern
/// different in every frame, channel and neighbourhood, with noise that shows a lossy codec.
pub fn pattern(k: usize) -> Vec<u8> {
    assert!(STEP * k < 256, "frame index {k} does not fit the block");
    let mut s = 0x9e37_79b9_7f4a_7c15u64 ^ k as u64;
    let mut v = Vec::with_capacity(W * H * 3);
    for y in 0..H {
        for x in 0..W {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            if x < BLOCK && y < BLOCK {
                v.extend([(STEP * k) as u8; 3]);
            } else {
                v.push((x + 7 * k) as u8);
                v.push((y + 13 * k) as u8);
                v.push(((x ^ y) as u8).wrapping_add((s >> 61) as u8));
            }
        }
    }
    v
}

/// The index drawn in a received frame: the block's mean / STEP, away from its edges (where
/// a lossy codec smears the neighbouring pattern in).
pub fn drawn_index(data: &[u8]) -> usize {
    let mut sum = 0u64;
    let mut n = 0u64;
    for y in 8..BLOCK - 8 {
        for x in 8..BLOCK - 8 {
            for c in 0..3 {
                sum += u64::from(data[(y * W + x) * 3 + c]);
                n += 1;
            }
        }
    }
    ((sum as f64 / n as f64) / STEP as f64).round() as usize
}

pub fn to_mat(bgr: &[u8]) -> Mat {
    Mat::from_slice(bgr)
        .unwrap()
        .reshape(3, H as i32)
        .unwrap()
        .try_clone()
        .unwrap()
}

/// Writes frames 0..n as `dir/f%04d.png`, all at once: into a sibling directory first,
/// then renamed, so the node never sees a partial sequence.
pub fn write_sequence(dir: &Path, n: usize) {
    let tmp = dir.with_extension("partial");
    std::fs::create_dir_all(&tmp).unwrap();
    for k in 0..n {
        let p = tmp.join(format!("f{k:04}.png"));
        assert!(
            imgcodecs::imwrite(p.to_str().unwrap(), &to_mat(&pattern(k)), &Vector::new()).unwrap()
        );
    }
    std::fs::rename(&tmp, dir).unwrap();
}

/// Writes frames 0..n as a video at `path` (written beside it, then renamed); returns the
/// codec and the largest pixel difference it may cause (0: lossless).
pub fn write_video(path: &Path, n: usize) -> (String, u8) {
    // The lossless codecs Debian's OpenCV 4.6 + FFmpeg can write, best first; MJPG (lossy)
    // as the last resort with a tolerance.
    const CODECS: [([char; 4], u8); 3] = [
        (['F', 'F', 'V', '1'], 0),
        (['H', 'F', 'Y', 'U'], 0),
        (['M', 'J', 'P', 'G'], 40),
    ];
    let tmp = path.with_extension("partial.avi");
    for (cc, tol) in CODECS {
        let fourcc = videoio::VideoWriter::fourcc(cc[0], cc[1], cc[2], cc[3]).unwrap();
        let mut w = videoio::VideoWriter::new_with_backend(
            tmp.to_str().unwrap(),
            videoio::CAP_FFMPEG,
            fourcc,
            30.0,
            Size::new(W as i32, H as i32),
            true,
        )
        .unwrap();
        if !w.is_opened().unwrap() {
            continue;
        }
        for k in 0..n {
            w.write(&to_mat(&pattern(k))).unwrap();
        }
        w.release().unwrap();
        std::fs::rename(&tmp, path).unwrap();
        return (cc.iter().collect(), tol);
    }
    panic!("no codec among FFV1, HFYU, MJPG could be written");
}

/// A small (160x120) MJPG video of `n` frames, each a different colour: a long-running
/// camera source for the launch tests, quick to write.
pub fn write_small_video(path: &Path, n: usize) {
    use opencv::core::{Scalar, CV_8UC3};
    let fourcc = videoio::VideoWriter::fourcc('M', 'J', 'P', 'G').unwrap();
    let mut w = videoio::VideoWriter::new_with_backend(
        path.to_str().unwrap(),
        videoio::CAP_FFMPEG,
        fourcc,
        30.0,
        Size::new(160, 120),
        true,
    )
    .unwrap();
    assert!(w.is_opened().unwrap(), "no MJPG writer");
    for k in 0..n {
        let v = (k % 200) as f64;
        let m = Mat::new_rows_cols_with_default(
            120,
            160,
            CV_8UC3,
            Scalar::new(v, 255.0 - v, 128.0, 0.0),
        )
        .unwrap();
        w.write(&m).unwrap();
    }
    w.release().unwrap();
}

/// The calibration the sequence test gives the node (camera_calibration's format).
pub const CALIBRATION: &str = include_str!("../data/firefly_mv.yaml");

pub fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_default()
}

/// A header's stamp in seconds: ROS 1 (`secs`, `nsecs`) or ROS 2 (`sec`, `nanosec`).
pub fn secs(header: &Value) -> f64 {
    let (s, n) = if header["secs"].is_null() {
        (&header["sec"], &header["nanosec"])
    } else {
        (&header["secs"], &header["nsecs"])
    };
    s.as_f64().unwrap() + n.as_f64().unwrap() * 1e-9
}

/// The last diagnostics status of node `node` seen, once `ok` holds for it.
pub fn wait_diag(
    peer: &mut JsonLines,
    node: &str,
    what: &str,
    ok: impl Fn(&Value) -> bool,
) -> Value {
    let name = format!("{node}: camera");
    peer.wait_until(Duration::from_secs(20), what, |seen| {
        seen.iter()
            .rev()
            .find(|v| v["event"] == "diag" && v["name"] == name.as_str())
            .filter(|v| ok(v))
            .cloned()
    })
}

/// Checks the received images: 640x480 bgr8 in `frame_id`, frames `first..n` in order with
/// none skipped, each within `tol` of what was written (0: byte for byte), each with a
/// camera_info of the same stamp (once camera_info is connected); returns the stamps.
///
/// `max_lost` frames of `first..n` may be missing (0 over ROS 1's TCP; a few over ROS 2's
/// best-effort sensor QoS, where a loaded machine drops a 921 kB frame's fragment now and
/// then); those received must be in order and exact. Returns (frame index, stamp) pairs.
pub fn check_images(
    peer: &JsonLines,
    first: usize,
    n: usize,
    tol: u8,
    frame_id: &str,
    max_lost: usize,
) -> Vec<(usize, f64)> {
    let images = peer.events("image");
    assert!(
        images.len() <= n - first && images.len() + max_lost >= n - first,
        "images received: {} of frames {first}..{n} (at most {max_lost} may be lost)",
        images.len()
    );
    let infos = peer.events("info");
    let mut stamps = Vec::new();
    let mut last: Option<usize> = None;
    for (i, img) in images.iter().enumerate() {
        let data = std::fs::read(img["file"].as_str().unwrap()).unwrap();
        let k = drawn_index(&data);
        assert!(
            k >= first && k < n && last.is_none_or(|l| k > l),
            "frame {i} received is frame {k}: out of order or outside {first}..{n}"
        );
        if i == 0 {
            assert!(k <= first + max_lost, "the first frame received is {k}");
        }
        last = Some(k);
        assert_eq!(img["width"], W, "{img}");
        assert_eq!(img["height"], H, "{img}");
        assert_eq!(img["encoding"], "bgr8", "{img}");
        assert_eq!(img["step"], W * 3, "{img}");
        assert_eq!(img["is_bigendian"], 0, "{img}");
        assert_eq!(img["len"], W * H * 3, "{img}");
        assert_eq!(img["header"]["frame_id"], frame_id, "{img}");
        let want = pattern(k);
        let diff = data
            .iter()
            .zip(&want)
            .map(|(&a, &b)| a.abs_diff(b))
            .max()
            .unwrap();
        assert!(
            diff <= tol,
            "frame {k}: max pixel difference {diff} > {tol}"
        );
        let t = secs(&img["header"]);
        let Some(info) = infos.iter().find(|c| secs(&c["header"]) == t) else {
            // The two topics connect one after the other: only before camera_info's
            // connection may an image come alone.
            assert!(
                infos.iter().all(|c| secs(&c["header"]) > t),
                "no camera_info stamped {t} (frame {k})"
            );
            continue;
        };
        assert_eq!(info["header"]["frame_id"], frame_id);
        assert_eq!(
            (info["width"].as_u64(), info["height"].as_u64()),
            (Some(640), Some(480))
        );
        stamps.push((k, t));
    }
    assert!(
        stamps.windows(2).all(|w| w[1].1 > w[0].1),
        "stamps not increasing: {stamps:?}"
    );
    stamps
}

/// Frames per second from (frame index, stamp) pairs: frames lost in transport count, so
/// a lost frame does not read as a slow camera.
pub fn rate(stamps: &[(usize, f64)]) -> f64 {
    let (a, b) = (stamps[0], stamps[stamps.len() - 1]);
    (b.0 - a.0) as f64 / (b.1 - a.1)
}

/// The node ends on SIGINT with exit 0 and says so; it never panicked.
pub fn stop_cleanly(node: Peer, log: &Path) {
    let t = Instant::now();
    let status = interrupt(node, Duration::from_secs(15)).expect("camera_node ignored SIGINT");
    let text = read(log);
    assert!(status.success(), "camera_node exit {status:?}:\n{text}");
    assert!(text.contains("camera_node: stopped"), "{text}");
    assert!(!text.contains("panicked"), "{text}");
    eprintln!("camera_node stopped in {:?}", t.elapsed());
}
