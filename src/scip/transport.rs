//! Byte transports to a Hokuyo: serial (USB CDC / RS-232 models) and TCP (Ethernet models,
//! port 10940). SCIP 2.0 is the same on both (spec, "Command and response format").
//!
//! The driver needs three things from a link, normalised here so it never sees
//! platform quirks: a read that returns `Ok(0)` on timeout, `Err` when the device is gone
//! (EOF, hangup, I/O error), and is retried on EINTR; a write of everything; and a way to
//! drop stale input left from a previous session.

use std::io::{self, Read, Write};
use std::net::{SocketAddr, TcpStream, ToSocketAddrs};
use std::time::Duration;

/// An open link to the device.
pub trait Transport: Send {
    /// Read what is available, waiting at most the transport's read timeout.
    /// `Ok(0)`: nothing within the timeout. `Err`: the device is gone.
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize>;
    /// Write all of `bytes`.
    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()>;
    /// Drop input already received but not read (stale data from a previous session).
    fn discard_input(&mut self) -> io::Result<()>;
}

/// Opens a [`Transport`]; the driver calls it again on every reconnect.
pub trait Connector: Send {
    /// Open a fresh connection.
    fn connect(&mut self) -> io::Result<Box<dyn Transport>>;
    /// For logs and diagnostics: "serial /dev/ttyACM0" or "tcp 192.168.0.10:10940".
    fn describe(&self) -> String;
}

/// Retry on EINTR: a signal (e.g. the ROS node's SIGINT handler, or a profiler's SIGPROF)
/// must not look like a device error (urg_node users' "Interrupted system call").
fn retry_eintr<T>(mut f: impl FnMut() -> io::Result<T>) -> io::Result<T> {
    loop {
        match f() {
            Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
            r => return r,
        }
    }
}

/// Whether an I/O error only means "nothing yet, try again": a read or write timeout, a
/// non-blocking call with no data, or a signal. The driver and the emulator's links treat
/// these as no data rather than as a dead connection.
pub fn is_transient(kind: io::ErrorKind) -> bool {
    matches!(
        kind,
        io::ErrorKind::TimedOut | io::ErrorKind::WouldBlock | io::ErrorKind::Interrupted
    )
}

/// A serial port (`serialport` crate).
pub struct SerialTransport {
    port: serialport::TTYPort,
}

impl Transport for SerialTransport {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        match retry_eintr(|| self.port.read(buf)) {
            Ok(0) => Err(io::Error::new(io::ErrorKind::UnexpectedEof, "serial EOF")),
            Err(e) if is_transient(e.kind()) => Ok(0),
            r => r,
        }
    }
    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
        let mut rest = bytes;
        while !rest.is_empty() {
            match retry_eintr(|| self.port.write(rest)) {
                Ok(0) => return Err(io::Error::new(io::ErrorKind::WriteZero, "serial write")),
                Ok(n) => rest = &rest[n..],
                Err(e) => return Err(e),
            }
        }
        Ok(())
    }
    fn discard_input(&mut self) -> io::Result<()> {
        use serialport::SerialPort;
        self.port
            .clear(serialport::ClearBuffer::Input)
            .map_err(io::Error::other)
    }
}

/// Opens a serial device by path (a by-id symlink survives re-enumeration after unplug).
#[derive(Debug, Clone)]
pub struct SerialConnector {
    /// Device path.
    pub path: String,
    /// Bit rate; ignored by USB CDC models and ptys, used by RS-232 ones.
    pub baud: u32,
    /// Read timeout of one read call.
    pub read_timeout: Duration,
}

impl Connector for SerialConnector {
    fn connect(&mut self) -> io::Result<Box<dyn Transport>> {
        use serialport::SerialPort;
        // Exclusive (the default): a second driver on the same port is refused, instead of
        // the two silently stealing each other's bytes.
        let mut port = serialport::new(&self.path, self.baud)
            .timeout(self.read_timeout)
            .open_native()
            .map_err(io::Error::other)?;
        // Raise DTR / RTS as terminals do; ptys and some adapters answer ENOTTY
        // ("Not a typewriter"): harmless, the lines do not exist there.
        let _ = port.write_data_terminal_ready(true);
        let _ = port.write_request_to_send(true);
        let mut t = SerialTransport { port };
        t.discard_input()?;
        Ok(Box::new(t))
    }
    fn describe(&self) -> String {
        format!("serial {}", self.path)
    }
}

/// A TCP connection.
pub struct TcpTransport {
    stream: TcpStream,
}

impl Transport for TcpTransport {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        match retry_eintr(|| self.stream.read(buf)) {
            Ok(0) => Err(io::Error::new(
                io::ErrorKind::UnexpectedEof,
                "connection closed by the device",
            )),
            Err(e) if is_transient(e.kind()) => Ok(0),
            r => r,
        }
    }
    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
        retry_eintr(|| self.stream.write_all(bytes))
    }
    fn discard_input(&mut self) -> io::Result<()> {
        // A new TCP connection has no stale input; the driver's QT handles a device still
        // streaming from before.
        Ok(())
    }
}

/// Connects to `address:port` (default port 10940, spec "Ethernet interface").
#[derive(Debug, Clone)]
pub struct TcpConnector {
    /// Host name or IP address.
    pub address: String,
    /// Port.
    pub port: u16,
    /// Connect timeout and read timeout.
    pub connect_timeout: Duration,
    /// Read timeout of one read call.
    pub read_timeout: Duration,
}

impl Connector for TcpConnector {
    fn connect(&mut self) -> io::Result<Box<dyn Transport>> {
        let addrs: Vec<SocketAddr> = (self.address.as_str(), self.port)
            .to_socket_addrs()?
            .collect();
        let mut last = io::Error::new(io::ErrorKind::NotFound, "no address");
        for a in addrs {
            match TcpStream::connect_timeout(&a, self.connect_timeout) {
                Ok(stream) => {
                    stream.set_read_timeout(Some(self.read_timeout))?;
                    stream.set_nodelay(true)?;
                    return Ok(Box::new(TcpTransport { stream }));
                }
                Err(e) => last = e,
            }
        }
        Err(last)
    }
    fn describe(&self) -> String {
        format!("tcp {}:{}", self.address, self.port)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eintr_is_retried_other_errors_are_not() {
        let mut calls = 0;
        let r = retry_eintr(|| {
            calls += 1;
            if calls < 3 {
                Err(io::Error::from(io::ErrorKind::Interrupted))
            } else {
                Ok(7)
            }
        });
        assert_eq!((r.unwrap(), calls), (7, 3));
        let r: io::Result<()> = retry_eintr(|| Err(io::Error::from(io::ErrorKind::BrokenPipe)));
        assert_eq!(r.unwrap_err().kind(), io::ErrorKind::BrokenPipe);
    }

    #[test]
    fn a_missing_serial_device_is_an_error_not_a_panic() {
        let mut c = SerialConnector {
            path: "/nonexistent/ttyACM9".into(),
            baud: 115_200,
            read_timeout: Duration::from_millis(10),
        };
        assert!(c.connect().is_err());
    }
}
