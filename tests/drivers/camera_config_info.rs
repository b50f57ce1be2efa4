//! Camera configuration validation and camera_info YAML (no OpenCV needed).

use radae_nav::camera::info::url_to_path;
use radae_nav::camera::{Backend, CameraConfig, CameraInfo, CameraInfoError, Source};
use radae_nav::checked::Validate;
use std::path::{Path, PathBuf};
use std::time::Duration;

fn err_param(cfg: CameraConfig) -> &'static str {
    cfg.validate().expect_err("config should be rejected").param
}

#[test]
fn defaults_are_cv_camera_s() {
    let v = CameraConfig::default().validate().unwrap();
    assert_eq!(v.rate, 30.0);
    assert_eq!(v.frame_id, "camera");
    assert_eq!(v.source(), &Source::Index(0));
    assert_eq!(v.period(), Duration::from_secs_f64(1.0 / 30.0));
    assert_eq!(v.resolved_backend(), Backend::Auto);
}

#[test]
fn source_precedence_file_then_path_then_index() {
    let dir = tempfile::tempdir().unwrap();
    let video = dir.path().join("v.avi");
    std::fs::write(&video, b"x").unwrap();
    let base = CameraConfig {
        device_id: 3,
        device_path: "/dev/video7".into(),
        file: video.to_string_lossy().into_owned(),
        ..Default::default()
    };
    let v = base.clone().validate().unwrap();
    assert_eq!(
        v.source(),
        &Source::File(video.to_string_lossy().into_owned())
    );
    assert!(v.source().is_playback());
    let v = CameraConfig {
        file: String::new(),
        ..base.clone()
    }
    .validate()
    .unwrap();
    assert_eq!(v.source(), &Source::Device(PathBuf::from("/dev/video7")));
    assert_eq!(v.resolved_backend(), Backend::V4l2);
    let v = CameraConfig {
        file: String::new(),
        device_path: String::new(),
        ..base
    }
    .validate()
    .unwrap();
    assert_eq!(v.source(), &Source::Index(3));
    // Image sequences need no existing file and default to CAP_IMAGES.
    let v = CameraConfig {
        file: "frames/%04d.png".into(),
        ..Default::default()
    }
    .validate()
    .unwrap();
    assert_eq!(v.resolved_backend(), Backend::Images);
}

#[test]
fn bad_parameters_are_named() {
    let d = CameraConfig::default;
    for rate in [0.0, -1.0, f64::NAN, f64::INFINITY, 5000.0] {
        assert_eq!(err_param(CameraConfig { rate, ..d() }), "rate");
    }
    assert_eq!(
        err_param(CameraConfig {
            device_id: -1,
            ..d()
        }),
        "device_id"
    );
    assert_eq!(
        err_param(CameraConfig {
            image_width: Some(0),
            ..d()
        }),
        "image_width"
    );
    assert_eq!(
        err_param(CameraConfig {
            image_height: Some(0),
            ..d()
        }),
        "image_height"
    );
    assert_eq!(
        err_param(CameraConfig {
            frame_id: String::new(),
            ..d()
        }),
        "frame_id"
    );
    assert_eq!(
        err_param(CameraConfig {
            device_path: "video0".into(),
            ..d()
        }),
        "device_path"
    );
    assert_eq!(
        err_param(CameraConfig {
            device_path: "/dev/video0".into(),
            backend: Backend::Dc1394,
            ..d()
        }),
        "device_path"
    );
    let e = CameraConfig {
        file: "/nonexistent/movie.avi".into(),
        ..d()
    }
    .validate()
    .unwrap_err();
    assert_eq!(e.param, "file");
    assert!(e.to_string().contains("/nonexistent/movie.avi"), "{e}");
    assert_eq!(
        err_param(CameraConfig {
            error_limit: 0,
            ..d()
        }),
        "error_limit"
    );
    assert_eq!(
        err_param(CameraConfig {
            reconnect_backoff_min: Duration::from_secs(5),
            ..d()
        }),
        "reconnect_backoff_min"
    );
}

#[test]
fn backend_names() {
    assert_eq!(Backend::parse("firewire"), Some(Backend::Dc1394));
    assert_eq!(Backend::parse("IIDC"), Some(Backend::Dc1394));
    assert_eq!(Backend::parse("V4L2"), Some(Backend::V4l2));
    assert_eq!(Backend::parse("bogus"), None);
    for b in [
        Backend::Auto,
        Backend::V4l2,
        Backend::Dc1394,
        Backend::Ffmpeg,
        Backend::Gstreamer,
        Backend::Images,
    ] {
        assert_eq!(Backend::parse(&b.to_string()), Some(b));
    }
}

/// A calibration as camera_calibration's cameracalibrator writes it.
const FIREFLY_YAML: &str = include_str!("../data/firefly_mv.yaml");

#[test]
fn parses_the_usual_format() {
    let c = CameraInfo::from_yaml_str(FIREFLY_YAML, Path::new("<test>")).unwrap();
    assert_eq!((c.width, c.height), (640, 480));
    assert_eq!(c.camera_name, "firefly_mv");
    assert_eq!(c.distortion_model, "plumb_bob");
    assert_eq!(c.k[0], 812.4617);
    assert_eq!(c.k[8], 1.0);
    assert_eq!(c.d, vec![-0.3717, 0.1872, -0.000711, 0.000383, 0.0]);
    assert_eq!(c.r, [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
    assert_eq!(c.p[2], 319.8);
    assert_eq!(c.p[10], 1.0);
    assert!(c.is_calibrated());
}

#[test]
fn flow_style_and_round_trip() {
    let flow = "{image_width: 4, image_height: 3, camera_name: c, \
        camera_matrix: {rows: 3, cols: 3, data: [1,0,2,0,1,1.5,0,0,1]}, \
        distortion_model: rational_polynomial, \
        distortion_coefficients: {rows: 1, cols: 8, data: [0.1,0.2,0.3,0.4,0.5,0.6,0.7,0.8]}, \
        rectification_matrix: {rows: 3, cols: 3, data: [1,0,0,0,1,0,0,0,1]}, \
        projection_matrix: {rows: 3, cols: 4, data: [1,0,2,0,0,1,1.5,0,0,0,1,0]}}";
    let a = CameraInfo::from_yaml_str(flow, Path::new("<flow>")).unwrap();
    assert_eq!(a.d.len(), 8);
    // Awkward values survive the text form bit for bit.
    let mut b = CameraInfo::from_yaml_str(FIREFLY_YAML, Path::new("<test>")).unwrap();
    b.k[0] = 0.1 + 0.2;
    b.k[1] = 1e-300;
    b.d[4] = -2.5e17;
    b.camera_name = "cam: 1 #x".into();
    let dir = tempfile::tempdir().unwrap();
    for (i, info) in [a, b, CameraInfo::uncalibrated("yes", 640, 480)]
        .into_iter()
        .enumerate()
    {
        let p = dir.path().join(format!("c{i}.yaml"));
        info.save(&p).unwrap();
        let back = CameraInfo::load(&p).unwrap();
        assert_eq!(back, info, "{}", info.to_yaml_string());
        let url = format!("file://{}", p.display());
        assert_eq!(CameraInfo::from_url(&url, "x", 1, 1).unwrap(), info);
    }
}

#[test]
fn empty_url_gives_an_empty_calibration_of_the_right_size() {
    let c = CameraInfo::from_url("", "firefly", 640, 480).unwrap();
    assert_eq!((c.width, c.height), (640, 480));
    assert_eq!(c.camera_name, "firefly");
    assert!(!c.is_calibrated());
    assert!(c.d.is_empty());
    assert_eq!(c.p, [0.0; 12]);
}

#[test]
fn urls() {
    assert_eq!(url_to_path("").unwrap(), None);
    assert_eq!(
        url_to_path("file:///a/b.yaml").unwrap(),
        Some(PathBuf::from("/a/b.yaml"))
    );
    assert_eq!(
        url_to_path("rel/b.yaml").unwrap(),
        Some(PathBuf::from("rel/b.yaml"))
    );
    for bad in [
        "package://pkg/c.yaml",
        "http://x/c.yaml",
        "file://host/c.yaml",
    ] {
        let e = url_to_path(bad).unwrap_err();
        assert!(matches!(e, CameraInfoError::UnsupportedUrl { .. }));
        assert!(e.to_string().contains(bad), "{e}");
    }
}

#[test]
fn bad_files_are_clear_errors() {
    let o = Path::new("calib.yaml");
    let yaml_err = |text: &str| CameraInfo::from_yaml_str(text, o).unwrap_err();
    // Not YAML at all.
    let e = yaml_err("image_width: [640\n");
    assert!(matches!(e, CameraInfoError::Yaml { .. }), "{e}");
    assert!(e.to_string().starts_with("camera_info calib.yaml:"), "{e}");
    // A missing key is named.
    let e = yaml_err(&FIREFLY_YAML.replace("image_height: 480\n", ""));
    assert!(e.to_string().contains("image_height"), "{e}");
    // Wrong type.
    let e = yaml_err(&FIREFLY_YAML.replace("image_width: 640", "image_width: wide"));
    assert!(e.to_string().contains("image_width"), "{e}");
    // Wrong shape.
    let e = yaml_err(&FIREFLY_YAML.replace("  rows: 3\n  cols: 4", "  rows: 3\n  cols: 3"));
    match e {
        CameraInfoError::Shape { field, .. } => assert_eq!(field, "projection_matrix"),
        e => panic!("{e}"),
    }
    // data length disagrees with rows x cols.
    let e = yaml_err(&FIREFLY_YAML.replace("0.000383, 0]", "0.000383]"));
    assert!(
        e.to_string().contains("distortion_coefficients") && e.to_string().contains("4 values"),
        "{e}"
    );
    // Missing file.
    let e = CameraInfo::from_url("file:///nonexistent/c.yaml", "c", 1, 1).unwrap_err();
    assert!(matches!(e, CameraInfoError::Io { .. }));
    assert!(e.to_string().contains("/nonexistent/c.yaml"), "{e}");
}

#[test]
fn camera_info_for_the_captured_size() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("firefly.yaml");
    std::fs::write(&p, FIREFLY_YAML).unwrap();
    let base = CameraConfig {
        camera_info_url: format!("file://{}", p.display()),
        ..Default::default()
    };
    // As loaded, whatever the image size (camera_info_manager's behaviour).
    let v = base.clone().validate().unwrap();
    let loaded = v.camera_info(320, 240).unwrap();
    assert_eq!((loaded.width, loaded.height), (640, 480));
    // rescale_camera_info: half-size images get half the focal lengths and centre.
    let v = CameraConfig {
        rescale_camera_info: true,
        ..base
    }
    .validate()
    .unwrap();
    let half = v.camera_info(320, 240).unwrap();
    assert_eq!((half.width, half.height), (320, 240));
    assert_eq!(half.k[0], loaded.k[0] / 2.0);
    assert_eq!(half.k[5], loaded.k[5] / 2.0);
    assert_eq!(half.k[8], 1.0);
    assert_eq!(half.p[6], loaded.p[6] / 2.0);
    assert_eq!(half.p[10], 1.0);
    assert_eq!((half.d.clone(), half.r), (loaded.d.clone(), loaded.r));
    assert_eq!(v.camera_info(640, 480).unwrap(), loaded);
    // No URL: an empty calibration of the captured size.
    let v = CameraConfig::default().validate().unwrap();
    let empty = v.camera_info(640, 480).unwrap();
    assert_eq!(
        (empty.width, empty.height, empty.is_calibrated()),
        (640, 480, false)
    );
    assert_eq!(empty.camera_name, "camera");
}
