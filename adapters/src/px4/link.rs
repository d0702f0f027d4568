//! Transports for MAVLink: UDP (`udpin:HOST:PORT` listens, replying to
//! whoever spoke last, as PX4 SITL's onboard link expects;
//! `udpout:HOST:PORT` sends to a fixed peer), TCP (`tcp:HOST:PORT`) and
//! serial (`serial:/dev/ttyTHS1:921600`, set up with `stty`). A reader
//! thread per link hands byte chunks to the caller through a channel, so
//! the caller's loop waits on one thing with a timeout. The bytes are the
//! codec's business; nothing here parses them.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream, ToSocketAddrs, UdpSocket};
use std::sync::mpsc::{Receiver, RecvTimeoutError, channel};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// Why a link cannot be opened or used.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// The URL is not one of the forms this accepts.
    #[error(
        "link '{0}': expected udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT or serial:DEVICE:BAUD"
    )]
    Url(String),
    /// Opening failed.
    #[error("link '{url}': {err}")]
    Open {
        /// The URL.
        url: String,
        /// The error.
        err: std::io::Error,
    },
    /// `stty` could not set the serial port up.
    #[error("serial '{0}': stty failed to set raw mode and the baud rate")]
    Stty(String),
}

enum Writer {
    Udp {
        socket: UdpSocket,
        peer: Arc<Mutex<Option<SocketAddr>>>,
    },
    Stream(Box<dyn Write + Send>),
}

/// An open link.
pub struct Link {
    writer: Writer,
    rx: Receiver<Vec<u8>>,
    /// The URL it was opened with.
    pub url: String,
}

fn resolve(url: &str, hostport: &str) -> Result<SocketAddr, LinkError> {
    hostport
        .to_socket_addrs()
        .ok()
        .and_then(|mut a| a.next())
        .ok_or_else(|| LinkError::Url(url.to_string()))
}

impl Link {
    /// Open a link from its URL.
    pub fn open(url: &str) -> Result<Link, LinkError> {
        let open_err = |err| LinkError::Open {
            url: url.to_string(),
            err,
        };
        let (kind, rest) = url
            .split_once(':')
            .ok_or_else(|| LinkError::Url(url.to_string()))?;
        let (tx, rx) = channel();
        let writer = match kind {
            "udpin" | "udpout" => {
                let addr = resolve(url, rest)?;
                let (socket, peer) = if kind == "udpin" {
                    (UdpSocket::bind(addr).map_err(open_err)?, None)
                } else {
                    let bind: SocketAddr = if addr.is_ipv4() {
                        "0.0.0.0:0"
                    } else {
                        "[::]:0"
                    }
                    .parse()
                    .map_err(|_| LinkError::Url(url.to_string()))?;
                    (UdpSocket::bind(bind).map_err(open_err)?, Some(addr))
                };
                let peer = Arc::new(Mutex::new(peer));
                let reader = socket.try_clone().map_err(open_err)?;
                let learn = kind == "udpin";
                let peer_r = Arc::clone(&peer);
                std::thread::spawn(move || {
                    let mut buf = [0u8; 2048];
                    while let Ok((n, from)) = reader.recv_from(&mut buf) {
                        if learn && let Ok(mut p) = peer_r.lock() {
                            *p = Some(from);
                        }
                        if tx.send(buf[..n].to_vec()).is_err() {
                            break;
                        }
                    }
                });
                Writer::Udp { socket, peer }
            }
            "tcp" => {
                let addr = resolve(url, rest)?;
                let stream =
                    TcpStream::connect_timeout(&addr, Duration::from_secs(5)).map_err(open_err)?;
                let _ = stream.set_nodelay(true);
                let reader = stream.try_clone().map_err(open_err)?;
                spawn_reader(reader, tx);
                Writer::Stream(Box::new(stream))
            }
            "serial" => {
                let (dev, baud) = rest
                    .rsplit_once(':')
                    .ok_or_else(|| LinkError::Url(url.to_string()))?;
                if baud.parse::<u32>().is_err() {
                    return Err(LinkError::Url(url.to_string()));
                }
                let ok = std::process::Command::new("stty")
                    .args([
                        "-F", dev, baud, "raw", "-echo", "-echoe", "-echok", "-crtscts",
                    ])
                    .status()
                    .map(|s| s.success())
                    .unwrap_or(false);
                if !ok {
                    return Err(LinkError::Stty(dev.to_string()));
                }
                let file = std::fs::OpenOptions::new()
                    .read(true)
                    .write(true)
                    .open(dev)
                    .map_err(open_err)?;
                let reader = file.try_clone().map_err(open_err)?;
                spawn_reader(reader, tx);
                Writer::Stream(Box::new(file))
            }
            _ => return Err(LinkError::Url(url.to_string())),
        };
        Ok(Link {
            writer,
            rx,
            url: url.to_string(),
        })
    }

    /// Bytes received, waiting at most `timeout`; `None` when nothing came;
    /// `Some(empty)` when the link closed.
    pub fn recv(&self, timeout: Duration) -> Option<Vec<u8>> {
        match self.rx.recv_timeout(timeout) {
            Ok(b) => Some(b),
            Err(RecvTimeoutError::Timeout) => None,
            Err(RecvTimeoutError::Disconnected) => Some(Vec::new()),
        }
    }

    /// Send bytes (dropped on a UDP link that has no peer yet).
    pub fn send(&mut self, bytes: &[u8]) -> std::io::Result<()> {
        match &mut self.writer {
            Writer::Udp { socket, peer } => {
                let to = peer.lock().ok().and_then(|p| *p);
                if let Some(to) = to {
                    socket.send_to(bytes, to)?;
                }
                Ok(())
            }
            Writer::Stream(w) => w.write_all(bytes),
        }
    }
}

fn spawn_reader<R: Read + Send + 'static>(mut r: R, tx: std::sync::mpsc::Sender<Vec<u8>>) {
    std::thread::spawn(move || {
        let mut buf = [0u8; 2048];
        loop {
            match r.read(&mut buf) {
                Ok(0) | Err(_) => break,
                Ok(n) => {
                    if tx.send(buf[..n].to_vec()).is_err() {
                        break;
                    }
                }
            }
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_urls_are_named() {
        for u in [
            "udp:1.2.3.4:5",
            "udpin",
            "serial:/dev/ttyS0:fast",
            "tcp:nowhere",
        ] {
            let e = Link::open(u).err().expect("error");
            assert!(e.to_string().contains(u), "{e}");
        }
    }

    #[test]
    fn udp_in_replies_to_whoever_spoke() {
        let mut a = Link::open("udpin:127.0.0.1:0").expect("bind");
        // The OS picked the port: find it through a second socket's view.
        let Writer::Udp { socket, .. } = &a.writer else {
            panic!("udp")
        };
        let port = socket.local_addr().expect("addr").port();
        let mut b = Link::open(&format!("udpout:127.0.0.1:{port}")).expect("out");
        b.send(b"hello").expect("send");
        assert_eq!(
            a.recv(Duration::from_secs(2)).as_deref(),
            Some(&b"hello"[..])
        );
        a.send(b"back").expect("reply");
        assert_eq!(
            b.recv(Duration::from_secs(2)).as_deref(),
            Some(&b"back"[..])
        );
    }
}
