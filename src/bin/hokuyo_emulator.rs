//! `hokuyo_emulator`: a Hokuyo UTM-30LX or URG-04LX speaking SCIP 2.0 on a serial device, a
//! pty, or TCP, serving a synthetic room, with optional seeded fault injection.
//!
//! ```text
//! hokuyo_emulator --model utm-30lx --tcp 127.0.0.1:10940
//! socat -d -d pty,raw,echo=0,link=/tmp/dev pty,raw,echo=0,link=/tmp/host &
//! hokuyo_emulator --model urg-04lx --serial /tmp/dev        # the host opens /tmp/host
//! hokuyo_emulator --model utm-30lx --pty /tmp/hokuyo        # own pty; the host opens the link
//! ```
//!
//! It prints one line when ready (`listening on ADDR`, or `serving PATH`), then runs until
//! killed.

use clap::{ArgGroup, Parser, ValueEnum};
use radae_nav::scip::emulator::link::{serve, PtyLink, SerialLink, TcpLink};
use radae_nav::scip::emulator::{DeviceModel, Emulator, FaultConfig, RoomScene};
use std::io::Write;
use std::net::SocketAddr;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Duration;

#[derive(Debug, Clone, Copy, ValueEnum)]
enum ModelArg {
    #[value(name = "utm-30lx")]
    Utm30lx,
    #[value(name = "urg-04lx")]
    Urg04lx,
}

/// A Hokuyo laser emulator speaking SCIP 2.0.
#[derive(Debug, Parser)]
#[command(version, group(ArgGroup::new("link").required(true).args(["serial", "tcp", "pty"])))]
struct Args {
    /// Device model to emulate.
    #[arg(long, value_enum)]
    model: ModelArg,
    /// An existing serial device or pty end to serve on.
    #[arg(long, value_name = "PATH")]
    serial: Option<String>,
    /// Listen for one TCP client at a time (port 0 picks a free port, printed).
    #[arg(long, value_name = "ADDR:PORT")]
    tcp: Option<SocketAddr>,
    /// Create a pty pair and point this symlink at the host's end.
    #[arg(long, value_name = "LINK")]
    pty: Option<String>,
    /// Bit rate for --serial (ignored by ptys).
    #[arg(long, default_value_t = 115_200)]
    baud: u32,
    /// Fault RNG seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Probability per streamed frame of a bad data-line checksum.
    #[arg(long, default_value_t = 0.0)]
    bad_checksum_rate: f64,
    /// Probability per streamed frame of one dropped byte.
    #[arg(long, default_value_t = 0.0)]
    drop_byte_rate: f64,
    /// Probability per streamed frame of a stall of --stall-ms.
    #[arg(long, default_value_t = 0.0)]
    stall_rate: f64,
    /// Stall length, ms.
    #[arg(long, default_value_t = 500)]
    stall_ms: u64,
    /// Probability per streamed frame of a disconnect of --disconnect-ms.
    #[arg(long, default_value_t = 0.0)]
    disconnect_rate: f64,
    /// Time away after a disconnect, ms.
    #[arg(long, default_value_t = 2000)]
    disconnect_ms: u64,
    /// Device clock error, ppm.
    #[arg(long, default_value_t = 0.0)]
    drift_ppm: f64,
}

fn main() {
    let a = Args::parse();
    let model = match a.model {
        ModelArg::Utm30lx => DeviceModel::utm_30lx(),
        ModelArg::Urg04lx => DeviceModel::urg_04lx(),
    };
    for (name, p) in [
        ("--bad-checksum-rate", a.bad_checksum_rate),
        ("--drop-byte-rate", a.drop_byte_rate),
        ("--stall-rate", a.stall_rate),
        ("--disconnect-rate", a.disconnect_rate),
    ] {
        if !(0.0..=1.0).contains(&p) {
            eprintln!("hokuyo_emulator: {name} must be in [0, 1]");
            std::process::exit(2);
        }
    }
    let faults = FaultConfig {
        seed: a.seed,
        bad_checksum_rate: a.bad_checksum_rate,
        drop_byte_rate: a.drop_byte_rate,
        stall_rate: a.stall_rate,
        stall_for: Duration::from_millis(a.stall_ms),
        disconnect_rate: a.disconnect_rate,
        disconnect_for: Duration::from_millis(a.disconnect_ms),
        schedule: Vec::new(),
    };
    let emu = Emulator::new(model, RoomScene::default()).with_faults(faults);
    let stop = Arc::new(AtomicBool::new(false));
    let fail = |what: &str, e: std::io::Error| -> ! {
        eprintln!("hokuyo_emulator: {what}: {e}");
        std::process::exit(1)
    };
    let ready = |msg: String| {
        println!("{msg}");
        let _ = std::io::stdout().flush();
    };
    if let Some(addr) = a.tcp {
        let link = TcpLink::bind(addr).unwrap_or_else(|e| fail("bind", e));
        ready(format!("listening on {}", link.local_addr()));
        serve(emu, link, stop, a.drift_ppm);
    } else if let Some(path) = a.serial {
        let link = SerialLink::open(&path, a.baud).unwrap_or_else(|e| fail(&path, e));
        ready(format!("serving {path}"));
        serve(emu, link, stop, a.drift_ppm);
    } else if let Some(path) = a.pty {
        let link = PtyLink::new(&path).unwrap_or_else(|e| fail(&path, e));
        ready(format!("serving {path}"));
        serve(emu, link, stop, a.drift_ppm);
    }
}
