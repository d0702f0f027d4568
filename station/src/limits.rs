//! What keeps the station standing on a hostile network: a cap on open
//! connections, in all and per address, that sheds an idle one (a socket
//! with no request in flight) to make room for a new one, always from the
//! address that holds the most (so one host's flood of sockets sheds its
//! own, never the operator's); a cap on live viewers in all and per
//! address; and a limiter that records refused requests one by one only
//! up to a rate and counts the rest into one summary a window.
//!
//! Pure bookkeeping: times come in as milliseconds from the caller, and
//! the only effect is a [`Shed`] handle's notification, which the
//! connection's task turns into closing its socket. It never reads a
//! clock and never decides whether a request is allowed on its merits.

use std::collections::{BTreeMap, HashMap};
use std::net::IpAddr;
use std::sync::{Arc, Mutex, MutexGuard};
use tokio::sync::Notify;

/// Tells one connection's task to close its socket.
pub type Shed = Arc<Notify>;

struct Conn {
    ip: IpAddr,
    busy: u32,
    shed: Shed,
}

#[derive(Default)]
struct ConnTable {
    next: u64,
    open: BTreeMap<u64, Conn>,
    shed_total: u64,
}

/// Open connections, at most `cap` in all and `per_ip` from one address.
/// A new one beyond either sheds the oldest idle connection of the
/// address that holds the most (its own address, past `per_ip`), or is
/// refused when every one of that address's connections is busy.
pub struct Connections {
    cap: usize,
    per_ip: usize,
    table: Mutex<ConnTable>,
}

/// One admitted connection; leaves the table when dropped.
pub struct ConnSlot {
    id: u64,
    owner: Arc<Connections>,
    /// Notified when this connection is shed.
    pub shed: Shed,
}

/// A request in flight on a connection; the connection cannot be shed
/// while one lives.
pub struct Busy {
    id: u64,
    owner: Arc<Connections>,
}

impl ConnTable {
    /// The oldest idle connection from `ip`.
    fn oldest_idle_from(&self, ip: IpAddr) -> Option<u64> {
        self.open
            .iter()
            .find(|(_, c)| c.ip == ip && c.busy == 0)
            .map(|(id, _)| *id)
    }

    /// Open connections by address, most first.
    fn busiest(&self) -> Vec<(IpAddr, usize)> {
        let mut n: HashMap<IpAddr, usize> = HashMap::new();
        for c in self.open.values() {
            *n.entry(c.ip).or_insert(0) += 1;
        }
        let mut v: Vec<(IpAddr, usize)> = n.into_iter().collect();
        v.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
        v
    }

    fn shed(&mut self, id: u64) {
        if let Some(c) = self.open.remove(&id) {
            c.shed.notify_one();
            self.shed_total += 1;
        }
    }
}

impl Connections {
    /// A table of at most `cap` connections, `per_ip` from one address
    /// (both at least 1).
    pub fn new(cap: usize, per_ip: usize) -> Arc<Connections> {
        Arc::new(Connections {
            cap: cap.max(1),
            per_ip: per_ip.clamp(1, cap.max(1)),
            table: Mutex::new(ConnTable::default()),
        })
    }

    fn lock(&self) -> MutexGuard<'_, ConnTable> {
        self.table.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Admits a connection from `ip`, shedding an idle one if a cap is
    /// reached; `None` when there is none to shed.
    pub fn admit(self: &Arc<Self>, ip: IpAddr) -> Option<ConnSlot> {
        let mut t = self.lock();
        let mine = t.open.values().filter(|c| c.ip == ip).count();
        if mine >= self.per_ip {
            let victim = t.oldest_idle_from(ip)?;
            t.shed(victim);
        } else if t.open.len() >= self.cap {
            let victim = t
                .busiest()
                .into_iter()
                .find_map(|(from, _)| t.oldest_idle_from(from))?;
            t.shed(victim);
        }
        let id = t.next;
        t.next += 1;
        let shed = Arc::new(Notify::new());
        t.open.insert(
            id,
            Conn {
                ip,
                busy: 0,
                shed: shed.clone(),
            },
        );
        Some(ConnSlot {
            id,
            owner: self.clone(),
            shed,
        })
    }

    /// Open connections now.
    pub fn open(&self) -> usize {
        self.lock().open.len()
    }

    /// Connections shed so far to make room.
    pub fn shed_total(&self) -> u64 {
        self.lock().shed_total
    }

    /// Open connections from `ip`.
    pub fn open_from(&self, ip: IpAddr) -> usize {
        self.lock().open.values().filter(|c| c.ip == ip).count()
    }
}

impl ConnSlot {
    /// Marks a request in flight until the guard drops.
    pub fn busy(&self) -> Busy {
        if let Some(c) = self.owner.lock().open.get_mut(&self.id) {
            c.busy += 1;
        }
        Busy {
            id: self.id,
            owner: self.owner.clone(),
        }
    }
}

impl Drop for ConnSlot {
    fn drop(&mut self) {
        self.owner.lock().open.remove(&self.id);
    }
}

impl Drop for Busy {
    fn drop(&mut self) {
        if let Some(c) = self.owner.lock().open.get_mut(&self.id) {
            c.busy = c.busy.saturating_sub(1);
        }
    }
}

/// Live viewers, at most `cap` in all and `per_ip` from one address.
pub struct Viewers {
    cap: usize,
    per_ip: usize,
    by_ip: Mutex<HashMap<IpAddr, usize>>,
}

/// One live viewer; frees its place when dropped.
pub struct ViewerSlot {
    ip: IpAddr,
    owner: Arc<Viewers>,
}

impl Viewers {
    /// At most `cap` viewers, `per_ip` from one address.
    pub fn new(cap: usize, per_ip: usize) -> Arc<Viewers> {
        Arc::new(Viewers {
            cap,
            per_ip: per_ip.max(1),
            by_ip: Mutex::new(HashMap::new()),
        })
    }

    fn lock(&self) -> MutexGuard<'_, HashMap<IpAddr, usize>> {
        self.by_ip.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// A place for a viewer from `ip`, or why there is none.
    pub fn admit(self: &Arc<Self>, ip: IpAddr) -> Result<ViewerSlot, String> {
        let mut m = self.lock();
        let all: usize = m.values().sum();
        if all >= self.cap {
            return Err(format!(
                "too many live clients ({all}, at most {}); try again later",
                self.cap
            ));
        }
        let mine = m.entry(ip).or_insert(0);
        if *mine >= self.per_ip {
            return Err(format!(
                "too many live clients from {ip} (at most {} an address); close one",
                self.per_ip
            ));
        }
        *mine += 1;
        Ok(ViewerSlot {
            ip,
            owner: self.clone(),
        })
    }

    /// Live viewers now.
    pub fn live(&self) -> usize {
        self.lock().values().sum()
    }
}

impl Drop for ViewerSlot {
    fn drop(&mut self) {
        let mut m = self.owner.lock();
        if let Some(n) = m.get_mut(&self.ip) {
            *n = n.saturating_sub(1);
            if *n == 0 {
                m.remove(&self.ip);
            }
        }
    }
}

/// How refused requests are recorded.
#[derive(Debug, Clone, Copy)]
pub struct RefusalPolicy {
    /// The window, milliseconds.
    pub window_ms: u64,
    /// Refusals recorded one by one in a window; the rest are counted.
    pub record_per_window: u32,
    /// Refusals from one address in a window after which its requests
    /// without a valid token are answered 429 at once.
    pub throttle_after: u32,
}

impl Default for RefusalPolicy {
    fn default() -> Self {
        RefusalPolicy {
            window_ms: 10_000,
            record_per_window: 10,
            throttle_after: 20,
        }
    }
}

/// What to do with one refusal.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refusal {
    /// Record it in the log and the timeline.
    Record,
    /// Count it into the window's summary only.
    Count,
}

/// The refusals counted but not recorded in a window that ended.
#[derive(Debug, Clone, PartialEq)]
pub struct RefusalSummary {
    /// When the window began, ms.
    pub from_ms: u64,
    /// How many were counted only.
    pub unrecorded: u64,
    /// Of those, how many by answer status.
    pub by_status: BTreeMap<u16, u64>,
    /// Of those, how many by address (the five busiest), most first.
    pub by_peer: Vec<(IpAddr, u64)>,
}

#[derive(Default)]
struct Window {
    start_ms: u64,
    recorded: u32,
    unrecorded: u64,
    by_status: BTreeMap<u16, u64>,
    by_peer: HashMap<IpAddr, u64>,
    from_ip: HashMap<IpAddr, u32>,
}

/// Counts refused requests in fixed windows.
pub struct Refusals {
    policy: RefusalPolicy,
    w: Mutex<Window>,
}

impl Refusals {
    /// A limiter with this policy, its first window starting at `now_ms`.
    pub fn new(policy: RefusalPolicy, now_ms: u64) -> Refusals {
        Refusals {
            policy,
            w: Mutex::new(Window {
                start_ms: now_ms,
                ..Window::default()
            }),
        }
    }

    fn lock(&self) -> MutexGuard<'_, Window> {
        self.w.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Whether `ip` has been refused so often in this window that its
    /// untokened requests are answered 429 unread.
    pub fn throttled(&self, ip: IpAddr) -> bool {
        self.lock()
            .from_ip
            .get(&ip)
            .is_some_and(|n| *n >= self.policy.throttle_after)
    }

    /// Notes one refusal (answered `status`) from `ip`.
    pub fn note(&self, ip: IpAddr, status: u16) -> Refusal {
        let mut w = self.lock();
        *w.from_ip.entry(ip).or_insert(0) += 1;
        if w.recorded < self.policy.record_per_window {
            w.recorded += 1;
            return Refusal::Record;
        }
        w.unrecorded += 1;
        *w.by_status.entry(status).or_insert(0) += 1;
        *w.by_peer.entry(ip).or_insert(0) += 1;
        Refusal::Count
    }

    /// Ends the window if it is over at `now_ms`: the summary of what it
    /// counted without recording, if anything.
    pub fn roll(&self, now_ms: u64) -> Option<RefusalSummary> {
        let mut w = self.lock();
        if now_ms < w.start_ms + self.policy.window_ms {
            return None;
        }
        let old = std::mem::replace(
            &mut *w,
            Window {
                start_ms: now_ms,
                ..Window::default()
            },
        );
        if old.unrecorded == 0 {
            return None;
        }
        let mut by_peer: Vec<(IpAddr, u64)> = old.by_peer.into_iter().collect();
        by_peer.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
        by_peer.truncate(5);
        Some(RefusalSummary {
            from_ms: old.start_ms,
            unrecorded: old.unrecorded,
            by_status: old.by_status,
            by_peer,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ip(last: u8) -> IpAddr {
        IpAddr::from([127, 0, 0, last])
    }

    #[test]
    fn a_full_table_sheds_an_idle_connection_of_the_busiest_address_and_never_a_busy_one() {
        let c = Connections::new(3, 3);
        let a = c.admit(ip(1)).expect("room");
        let b = c.admit(ip(2)).expect("room");
        let b2 = c.admit(ip(2)).expect("room");
        let busy_b = b.busy();
        // Full: 127.0.0.2 holds the most; its oldest idle one (b2) goes,
        // b is busy, and 127.0.0.1's is never touched.
        let n = c.admit(ip(3)).expect("room made");
        assert_eq!((c.open(), c.shed_total()), (3, 1));
        assert_eq!(c.open_from(ip(2)), 1);
        drop(b2);
        assert_eq!(c.open(), 3, "a shed slot dropping later changes nothing");
        let _busy_a = a.busy();
        let _busy_n = n.busy();
        assert!(c.admit(ip(4)).is_none(), "every connection is busy");
        drop(busy_b);
        assert!(c.admit(ip(4)).is_some(), "b idles: it is shed");
        assert_eq!(c.shed_total(), 2);
    }

    #[test]
    fn one_address_past_its_share_sheds_its_own_connections_only() {
        let c = Connections::new(10, 2);
        let op = c.admit(ip(1)).expect("room");
        let flood: Vec<ConnSlot> = (0..50).filter_map(|_| c.admit(ip(2))).collect();
        assert_eq!(
            flood.len(),
            50,
            "each new one sheds the address's own oldest"
        );
        assert_eq!(c.open_from(ip(2)), 2);
        assert_eq!(c.open_from(ip(1)), 1, "the operator's socket stays");
        drop(op);
    }

    #[test]
    fn viewers_are_capped_in_all_and_per_address() {
        let v = Viewers::new(3, 2);
        let a1 = v.admit(ip(2)).expect("room");
        let _a2 = v.admit(ip(2)).expect("room");
        let e = v.admit(ip(2)).err().expect("per address");
        assert!(e.contains("from 127.0.0.2"), "{e}");
        let _b = v.admit(ip(1)).expect("another address");
        assert!(v.admit(ip(3)).err().expect("full").contains("at most 3"));
        drop(a1);
        assert_eq!(v.live(), 2);
        assert!(v.admit(ip(3)).is_ok());
    }

    #[test]
    fn refusals_are_recorded_up_to_a_rate_and_summarised_after() {
        let p = RefusalPolicy {
            window_ms: 1000,
            record_per_window: 3,
            throttle_after: 5,
        };
        let r = Refusals::new(p, 0);
        let seen: Vec<Refusal> = (0..8).map(|_| r.note(ip(9), 401)).collect();
        assert_eq!(seen.iter().filter(|x| **x == Refusal::Record).count(), 3);
        r.note(ip(8), 413);
        assert!(r.throttled(ip(9)));
        assert!(!r.throttled(ip(8)));
        assert_eq!(r.roll(999), None, "the window is not over");
        let s = r.roll(1000).expect("a summary");
        assert_eq!(s.unrecorded, 6);
        assert_eq!(s.by_status.get(&401), Some(&5));
        assert_eq!(s.by_peer[0], (ip(9), 5));
        assert!(!r.throttled(ip(9)), "a new window forgives");
        assert_eq!(r.roll(5000), None, "nothing counted, nothing said");
        assert_eq!(r.note(ip(9), 401), Refusal::Record);
    }
}
