//! Capture over OpenCV's `cv::VideoCapture` (feature `camera`; Debian's OpenCV 4.6, whose
//! build has V4L2, DC1394 2.2.6, FFmpeg and GStreamer).
//!
//! Frames come out as packed BGR8 (OpenCV's order, camera/image_raw's encoding): grey
//! cameras (a mono Firefly MV) are expanded to three channels and 16-bit ones scaled to
//! 8 bits, so every consumer sees one format.

use super::config::{Backend, Source, ValidCameraConfig};
use super::driver::{CameraDriver, FrameSource, Opener, ReadOutcome};
use super::frame::RawFrame;
use opencv::core::{Mat, CV_16U, CV_8U};
use opencv::prelude::*;
use opencv::{imgproc, videoio};

// Here rather than in driver.rs, so the driver does not name its OpenCV back end (the
// back end depends on the driver's traits, not the other way round).
impl CameraDriver {
    /// A driver over OpenCV for the configured source.
    pub fn open_config(cfg: &ValidCameraConfig) -> Self {
        Self::new(cfg, Box::new(CaptureOpener::new(cfg.clone())))
    }
}

/// OpenCV's API preference constant for a backend.
pub fn api_preference(backend: Backend) -> i32 {
    match backend {
        Backend::Auto => videoio::CAP_ANY,
        Backend::V4l2 => videoio::CAP_V4L2,
        // CAP_FIREWIRE is the same number (300).
        Backend::Dc1394 => videoio::CAP_DC1394,
        Backend::Ffmpeg => videoio::CAP_FFMPEG,
        Backend::Gstreamer => videoio::CAP_GSTREAMER,
        Backend::Images => videoio::CAP_IMAGES,
    }
}

/// An open `cv::VideoCapture`.
pub struct Capture {
    cap: videoio::VideoCapture,
    playback: bool,
    describe: String,
    mat: Mat,
    converted: Mat,
}

impl Capture {
    /// Opens the configured source and asks a device for `image_width`, `image_height` and
    /// `rate` (backends may refuse or round: [`Capture::describe`] tells what was got).
    pub fn open(cfg: &ValidCameraConfig) -> Result<Capture, String> {
        let backend = cfg.resolved_backend();
        let api = api_preference(backend);
        let what = format!("{} ({backend})", cfg.source());
        let opened = match cfg.source() {
            Source::Index(i) => videoio::VideoCapture::new(*i, api),
            Source::Device(p) => videoio::VideoCapture::from_file(p, api),
            Source::File(f) => videoio::VideoCapture::from_file(f, api),
        };
        let mut cap = opened.map_err(|e| format!("cannot open {what}: {e}"))?;
        if !cap.is_opened().unwrap_or(false) {
            return Err(format!(
                "cannot open {what}: {}",
                why_not_opened(cfg, backend)
            ));
        }
        let playback = cfg.source().is_playback();
        let mut refused = Vec::new();
        if !playback {
            // Size before rate: drivers pick the frame intervals a size allows.
            let mut set = |prop: i32, value: f64, name: &str| {
                if !cap.set(prop, value).unwrap_or(false) {
                    refused.push(name.to_string());
                }
            };
            if let Some(w) = cfg.image_width {
                set(videoio::CAP_PROP_FRAME_WIDTH, w as f64, "image_width");
            }
            if let Some(h) = cfg.image_height {
                set(videoio::CAP_PROP_FRAME_HEIGHT, h as f64, "image_height");
            }
            set(videoio::CAP_PROP_FPS, cfg.rate, "rate");
        }
        let get = |p| cap.get(p).unwrap_or(0.0);
        let mut describe = format!(
            "{} {} {}x{} at {} Hz",
            cap.get_backend_name()
                .unwrap_or_else(|_| backend.to_string()),
            cfg.source(),
            get(videoio::CAP_PROP_FRAME_WIDTH),
            get(videoio::CAP_PROP_FRAME_HEIGHT),
            get(videoio::CAP_PROP_FPS),
        );
        if !refused.is_empty() {
            describe.push_str(&format!(" (backend refused {})", refused.join(", ")));
        }
        Ok(Capture {
            cap,
            playback,
            describe,
            mat: Mat::default(),
            converted: Mat::default(),
        })
    }

    /// Reads one frame into a packed BGR8 buffer.
    fn read_raw(&mut self) -> Result<ReadOutcome, opencv::Error> {
        if !self.cap.read(&mut self.mat)? {
            if self.playback {
                return Ok(ReadOutcome::End);
            }
            if !self.cap.is_opened()? {
                return Ok(ReadOutcome::Lost("capture closed by the backend".into()));
            }
            return Ok(ReadOutcome::NoFrame("read gave no frame".into()));
        }
        Ok(ReadOutcome::Frame(mat_to_bgr8(
            &self.mat,
            &mut self.converted,
        )?))
    }
}

/// The likely reason a source did not open (OpenCV only says it did not).
fn why_not_opened(cfg: &ValidCameraConfig, backend: Backend) -> String {
    let device = |p: &std::path::Path| {
        if p.exists() {
            format!(
                "{} exists but could not be opened (busy, no permission, or not a capture device)",
                p.display()
            )
        } else {
            format!("no such device {} (camera unplugged?)", p.display())
        }
    };
    match (cfg.source(), backend) {
        (_, Backend::Dc1394) => "no IIDC camera with that number found by libdc1394 \
            (FireWire or USB IIDC camera unplugged, or no permission on /dev/fw*)"
            .into(),
        (Source::Device(p), _) => device(p),
        (Source::Index(i), Backend::V4l2) => {
            device(std::path::Path::new(&format!("/dev/video{i}")))
        }
        (Source::Index(_), _) => "no backend found a camera with that index".into(),
        (Source::File(_), Backend::Images) => {
            "no readable image at the start of the sequence".into()
        }
        (Source::File(f), _) => {
            if std::path::Path::new(f).exists() {
                "the file exists but no backend could decode it".into()
            } else {
                "no such file".into()
            }
        }
    }
}

/// Copies a Mat into a packed BGR8 [`RawFrame`]: 8-bit 3-channel as is, grey and BGRA
/// converted, 16-bit scaled by 1/256. An empty Mat gives an empty frame (counted invalid).
pub fn mat_to_bgr8(mat: &Mat, scratch: &mut Mat) -> Result<RawFrame, opencv::Error> {
    if mat.empty() {
        return Ok(RawFrame::default());
    }
    let mut src = mat;
    let mut eight = Mat::default();
    if mat.depth() == CV_16U {
        mat.convert_to(&mut eight, CV_8U, 1.0 / 256.0, 0.0)?;
        src = &eight;
    } else if mat.depth() != CV_8U {
        return Err(opencv::Error::new(
            opencv::core::StsUnsupportedFormat,
            format!("frame depth {} is not 8 or 16 bits", mat.depth()),
        ));
    }
    let code = match src.channels() {
        3 => None,
        1 => Some(imgproc::COLOR_GRAY2BGR),
        4 => Some(imgproc::COLOR_BGRA2BGR),
        n => {
            return Err(opencv::Error::new(
                opencv::core::StsUnsupportedFormat,
                format!("frame has {n} channels"),
            ))
        }
    };
    let bgr: &Mat = match code {
        Some(code) => {
            imgproc::cvt_color_def(src, scratch, code)?;
            scratch
        }
        None => src,
    };
    let (width, height) = (bgr.cols() as usize, bgr.rows() as usize);
    let data = if bgr.is_continuous() {
        bgr.data_bytes()?.to_vec()
    } else {
        // Row padding (ROI views): clone() packs the rows.
        bgr.try_clone()?.data_bytes()?.to_vec()
    };
    Ok(RawFrame {
        width,
        height,
        step: width * 3,
        data,
    })
}

impl FrameSource for Capture {
    fn read(&mut self) -> ReadOutcome {
        match self.read_raw() {
            Ok(o) => o,
            // An OpenCV exception mid-stream: the device state is unknown, so reopen.
            Err(e) => ReadOutcome::Lost(format!("OpenCV: {e}")),
        }
    }

    fn describe(&self) -> String {
        self.describe.clone()
    }
}

/// Opens [`Capture`]s for a configuration, for [`super::CameraDriver`].
pub struct CaptureOpener {
    cfg: ValidCameraConfig,
}

impl CaptureOpener {
    /// An opener for `cfg`. Quiets OpenCV's own warnings unless `OPENCV_LOG_LEVEL` is set:
    /// the driver reports failures itself, and a missing camera would warn at every retry.
    pub fn new(cfg: ValidCameraConfig) -> Self {
        if std::env::var_os("OPENCV_LOG_LEVEL").is_none() {
            let _ = opencv::core::set_log_level(opencv::core::LogLevel::LOG_LEVEL_ERROR);
        }
        CaptureOpener { cfg }
    }
}

impl Opener for CaptureOpener {
    fn open(&mut self) -> Result<Box<dyn FrameSource>, String> {
        Capture::open(&self.cfg).map(|c| Box::new(c) as Box<dyn FrameSource>)
    }

    fn describe(&self) -> String {
        format!("{} ({})", self.cfg.source(), self.cfg.resolved_backend())
    }
}
