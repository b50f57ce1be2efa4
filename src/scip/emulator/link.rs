//! Running an [`Emulator`] over a real link: a pty pair (with a stable symlink, like
//! /dev/serial/by-id), an existing serial device or pty end, or a TCP listener (the
//! Ethernet models' port 10940). This is the only I/O of the emulator.

use super::{Emulator, Output};
use crate::scip::transport::is_transient;
use serialport::{SerialPort, TTYPort};
use std::io::{self, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How long one read waits: bounds the lateness of streamed frames.
const POLL: Duration = Duration::from_millis(2);

/// A byte link the emulator can serve, and bring down and up again for the disconnect fault.
pub trait Link: Send {
    /// Read what is there, waiting at most a few ms; `Ok(0)` if nothing came.
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize>;
    /// Send everything (a real device drops what the host does not take; so do we on error).
    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()>;
    /// Whether a host connection is new since the last call (TCP accept): the session resets.
    fn new_session(&mut self) -> bool {
        false
    }
    /// Close the link now.
    fn down(&mut self);
    /// Open it again (after a disconnect fault).
    fn up(&mut self) -> io::Result<()>;
}

/// Write everything, waiting up to a second for the host to take it: a USB device holds
/// data until the host reads (bulk transfers are flow-controlled), so nothing is lost to a
/// host that is briefly slow; a host gone for longer loses the rest.
fn write_patiently(port: &mut TTYPort, bytes: &[u8]) -> io::Result<()> {
    let deadline = Instant::now() + Duration::from_secs(1);
    let mut rest = bytes;
    while !rest.is_empty() {
        match port.write(rest) {
            Ok(n) => rest = &rest[n..],
            Err(e) if is_transient(e.kind()) && Instant::now() < deadline => {}
            Err(e) => return Err(e),
        }
    }
    Ok(())
}

fn timeout_to_zero(r: io::Result<usize>) -> io::Result<usize> {
    match r {
        Err(e) if is_transient(e.kind()) => Ok(0),
        r => r,
    }
}

/// An in-process pty pair; the host side is reached through `link` (a symlink to the slave
/// end), re-pointed when the device "comes back" after a disconnect, as udev's by-id links are.
pub struct PtyLink {
    link: PathBuf,
    ports: Option<(TTYPort, TTYPort)>,
}

impl PtyLink {
    /// Make a pty pair and point `link` at its slave end.
    pub fn new(link: impl AsRef<Path>) -> io::Result<Self> {
        let mut l = PtyLink {
            link: link.as_ref().to_path_buf(),
            ports: None,
        };
        l.up()?;
        Ok(l)
    }

    /// The path the host opens.
    pub fn path(&self) -> &Path {
        &self.link
    }
}

impl Link for PtyLink {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        match self.ports.as_mut() {
            Some((m, _)) => timeout_to_zero(m.read(buf)),
            None => {
                std::thread::sleep(POLL);
                Ok(0)
            }
        }
    }
    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
        match self.ports.as_mut() {
            Some((m, _)) => write_patiently(m, bytes),
            None => Ok(()),
        }
    }
    fn down(&mut self) {
        // Dropping the master hangs the slave up: the host's reads fail, as on unplug.
        let _ = std::fs::remove_file(&self.link);
        self.ports = None;
    }
    fn up(&mut self) -> io::Result<()> {
        let (mut master, slave) = TTYPort::pair().map_err(io::Error::other)?;
        master.set_timeout(POLL).map_err(io::Error::other)?;
        let name = slave
            .name()
            .ok_or_else(|| io::Error::other("pty without a name"))?;
        let _ = std::fs::remove_file(&self.link);
        // Keep our slave handle open: with no slave open, the master reads EIO.
        std::os::unix::fs::symlink(&name, &self.link)?;
        self.ports = Some((master, slave));
        Ok(())
    }
}

impl Drop for PtyLink {
    fn drop(&mut self) {
        self.down();
    }
}

/// An existing serial device or pty end (e.g. one end of `socat pty,raw,echo=0,link=A
/// pty,raw,echo=0,link=B`), opened like the host would open it.
pub struct SerialLink {
    path: String,
    baud: u32,
    port: Option<TTYPort>,
}

impl SerialLink {
    /// Open `path`.
    pub fn open(path: &str, baud: u32) -> io::Result<Self> {
        let mut l = SerialLink {
            path: path.into(),
            baud,
            port: None,
        };
        l.up()?;
        Ok(l)
    }
}

impl Link for SerialLink {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        match self.port.as_mut() {
            Some(p) => timeout_to_zero(p.read(buf)),
            None => {
                std::thread::sleep(POLL);
                Ok(0)
            }
        }
    }
    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
        match self.port.as_mut() {
            Some(p) => write_patiently(p, bytes),
            None => Ok(()),
        }
    }
    fn down(&mut self) {
        self.port = None;
    }
    fn up(&mut self) -> io::Result<()> {
        let port = serialport::new(&self.path, self.baud)
            .timeout(POLL)
            .open_native()
            .map_err(io::Error::other)?;
        self.port = Some(port);
        Ok(())
    }
}

/// A TCP listener: one host at a time; a new connection replaces the old one (a real sensor
/// accepts one client; taking the newest means a host that died without closing does not
/// lock the device).
pub struct TcpLink {
    addr: SocketAddr,
    listener: Option<TcpListener>,
    client: Option<TcpStream>,
    fresh: bool,
}

impl TcpLink {
    /// Listen on `addr` (port 0 picks a free port; see [`TcpLink::local_addr`]).
    pub fn bind(addr: SocketAddr) -> io::Result<Self> {
        let listener = TcpListener::bind(addr)?;
        listener.set_nonblocking(true)?;
        let addr = listener.local_addr()?;
        Ok(TcpLink {
            addr,
            listener: Some(listener),
            client: None,
            fresh: false,
        })
    }

    /// The bound address.
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    fn accept(&mut self) {
        if let Some(l) = &self.listener {
            while let Ok((s, _)) = l.accept() {
                let _ = s.set_nonblocking(false);
                let _ = s.set_read_timeout(Some(POLL));
                let _ = s.set_write_timeout(Some(Duration::from_secs(1)));
                let _ = s.set_nodelay(true);
                self.client = Some(s);
                self.fresh = true;
            }
        }
    }
}

impl Link for TcpLink {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        self.accept();
        match self.client.as_mut() {
            Some(c) => match c.read(buf) {
                Ok(n) if n > 0 => Ok(n),
                Err(e) if is_transient(e.kind()) => Ok(0),
                // Ok(0) is the host closing; errors are a dead connection.
                _ => {
                    self.client = None;
                    Ok(0)
                }
            },
            None => {
                std::thread::sleep(POLL);
                Ok(0)
            }
        }
    }
    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
        match self.client.as_mut() {
            Some(c) => {
                let r = c.write_all(bytes);
                if r.is_err() {
                    self.client = None;
                }
                r
            }
            None => Ok(()),
        }
    }
    fn new_session(&mut self) -> bool {
        std::mem::take(&mut self.fresh)
    }
    fn down(&mut self) {
        self.client = None;
        self.listener = None;
    }
    fn up(&mut self) -> io::Result<()> {
        // std sets SO_REUSEADDR on Unix, so the same port binds again at once.
        let l = TcpListener::bind(self.addr)?;
        l.set_nonblocking(true)?;
        self.listener = Some(l);
        Ok(())
    }
}

/// Serve `emu` over `link` until `stop` is set. The device clock is the time since this call,
/// scaled by `1 + drift_ppm * 1e-6` (a real crystal is off by tens of ppm).
pub fn serve(mut emu: Emulator, mut link: impl Link, stop: Arc<AtomicBool>, drift_ppm: f64) {
    let t0 = Instant::now();
    let clock = move || t0.elapsed().mul_f64(1.0 + drift_ppm * 1e-6);
    let mut buf = [0u8; 1024];
    while !stop.load(Ordering::Relaxed) {
        let n = link.read(&mut buf).unwrap_or_else(|_| {
            // The host side went away (pty hangup): keep serving, it may come back.
            std::thread::sleep(POLL);
            0
        });
        if link.new_session() {
            emu.reset_session();
        }
        let mut outputs = Vec::new();
        if n > 0 {
            outputs.extend(emu.receive(&buf[..n], clock()));
        }
        outputs.extend(emu.poll(clock()));
        for o in outputs {
            match o {
                Output::Bytes(b) => {
                    let _ = link.write_all(&b);
                }
                Output::Stall(d) => sleep_unless_stopped(d, &stop),
                Output::Disconnect(d) => {
                    link.down();
                    sleep_unless_stopped(d, &stop);
                    // Retry until the link is back (the port may be briefly busy).
                    while link.up().is_err() && !stop.load(Ordering::Relaxed) {
                        std::thread::sleep(Duration::from_millis(10));
                    }
                    emu.reset_session();
                    emu.log().lock().unwrap().link_up_at.push(Instant::now());
                }
            }
        }
    }
}

fn sleep_unless_stopped(d: Duration, stop: &AtomicBool) {
    let end = Instant::now() + d;
    while Instant::now() < end && !stop.load(Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(5).min(end - Instant::now()));
    }
}

/// An emulator running on its own thread; stopped and joined on drop.
pub struct Running {
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Running {
    /// Start `serve` on a thread.
    pub fn spawn(emu: Emulator, link: impl Link + 'static, drift_ppm: f64) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let s = stop.clone();
        let thread = std::thread::Builder::new()
            .name("hokuyo-emulator".into())
            .spawn(move || serve(emu, link, s, drift_ppm))
            .expect("spawn emulator thread");
        Running {
            stop,
            thread: Some(thread),
        }
    }

    /// Stop and join.
    pub fn stop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for Running {
    fn drop(&mut self) {
        self.stop();
    }
}
