//! The control loop's watchdog. Under systemd (`NOTIFY_SOCKET` set) it
//! tells systemd it is ready and, while the loop is fed, sends
//! `WATCHDOG=1` at a quarter of systemd's `WatchdogSec` (`WATCHDOG_USEC`),
//! so that a hung loop stops the pings and systemd restarts the service.
//! Where systemd's watchdog is not set it keeps its own: a thread that
//! ends the process (abort, so a supervisor restarts it) when the loop
//! has not been fed for the limit. It never restarts anything itself.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// systemd's notification socket, if the service runs under it.
struct Notifier {
    socket: std::os::unix::net::UnixDatagram,
    path: String,
}

impl Notifier {
    fn from_env() -> Option<Notifier> {
        let path = std::env::var("NOTIFY_SOCKET").ok()?;
        let socket = std::os::unix::net::UnixDatagram::unbound().ok()?;
        Some(Notifier { socket, path })
    }

    fn send(&self, state: &str) {
        // Best effort: systemd that is gone cannot be told.
        let _ = match self.path.strip_prefix('@') {
            #[cfg(target_os = "linux")]
            Some(name) => {
                use std::os::linux::net::SocketAddrExt;
                std::os::unix::net::SocketAddr::from_abstract_name(name.as_bytes())
                    .and_then(|a| self.socket.send_to_addr(state.as_bytes(), &a))
            }
            _ => self.socket.send_to(state.as_bytes(), &self.path),
        };
    }
}

/// Who watches the loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Keeper {
    /// systemd's watchdog, with its limit.
    Systemd(Duration),
    /// The loop's own thread, with its limit.
    Own(Duration),
}

/// The watchdog: feed it from the control loop.
pub struct Watchdog {
    notifier: Option<Notifier>,
    keeper: Keeper,
    start: Instant,
    /// Milliseconds from `start` of the last feed.
    fed_ms: AtomicU64,
    /// Milliseconds from `start` of the last ping to systemd.
    pinged_ms: AtomicU64,
    stopped: AtomicBool,
}

impl Watchdog {
    /// Starts watching: systemd's watchdog when `WATCHDOG_USEC` is set
    /// (and meant for this process), else the loop's own with `own_limit`.
    pub fn start(own_limit: Duration) -> Arc<Watchdog> {
        let notifier = Notifier::from_env();
        let mine = std::env::var("WATCHDOG_PID")
            .ok()
            .and_then(|p| p.parse::<u32>().ok())
            .is_none_or(|p| p == std::process::id());
        let systemd = std::env::var("WATCHDOG_USEC")
            .ok()
            .and_then(|u| u.parse::<u64>().ok())
            .filter(|&u| u > 0 && mine && notifier.is_some())
            .map(Duration::from_micros);
        let keeper = match systemd {
            Some(limit) => Keeper::Systemd(limit),
            None => Keeper::Own(own_limit),
        };
        let w = Arc::new(Watchdog {
            notifier,
            keeper,
            start: Instant::now(),
            fed_ms: AtomicU64::new(0),
            pinged_ms: AtomicU64::new(0),
            stopped: AtomicBool::new(false),
        });
        if let Keeper::Own(limit) = keeper {
            let watched = Arc::downgrade(&w);
            std::thread::spawn(move || {
                loop {
                    std::thread::sleep((limit / 4).max(Duration::from_millis(50)));
                    let Some(w) = watched.upgrade() else { return };
                    if w.stopped.load(Ordering::Relaxed) {
                        return;
                    }
                    let since = w.since_fed();
                    if since > limit {
                        eprintln!(
                            "watchdog: the control loop has not run for {:.1} s (limit {:.1} s): ending the process so that its supervisor restarts it",
                            since.as_secs_f64(),
                            limit.as_secs_f64()
                        );
                        std::process::abort();
                    }
                }
            });
        }
        w
    }

    /// Who watches.
    pub fn keeper(&self) -> Keeper {
        self.keeper
    }

    fn now_ms(&self) -> u64 {
        self.start.elapsed().as_millis() as u64
    }

    fn since_fed(&self) -> Duration {
        Duration::from_millis(
            self.now_ms()
                .saturating_sub(self.fed_ms.load(Ordering::Relaxed)),
        )
    }

    /// Tells systemd the service is up.
    pub fn ready(&self) {
        self.feed();
        if let Some(n) = &self.notifier {
            n.send("READY=1");
        }
    }

    /// A line for `systemctl status`.
    pub fn status(&self, text: &str) {
        if let Some(n) = &self.notifier {
            n.send(&format!("STATUS={}", text.replace('\n', " ")));
        }
    }

    /// The loop ran: called each turn of the control loop (and of the
    /// service's waits). Cheap; pings systemd at a quarter of its limit.
    pub fn feed(&self) {
        let now = self.now_ms();
        self.fed_ms.store(now, Ordering::Relaxed);
        if let (Keeper::Systemd(limit), Some(n)) = (self.keeper, &self.notifier) {
            let every = (limit.as_millis() as u64 / 4).max(1);
            let last = self.pinged_ms.load(Ordering::Relaxed);
            if now.saturating_sub(last) >= every || last == 0 {
                self.pinged_ms.store(now.max(1), Ordering::Relaxed);
                n.send("WATCHDOG=1");
            }
        }
    }

    /// The service is stopping on purpose: no more watching.
    pub fn stop(&self) {
        self.stopped.store(true, Ordering::Relaxed);
        if let Some(n) = &self.notifier {
            n.send("STOPPING=1");
        }
    }
}
