//! Where a driver publishes and clients read: the farm (once), the latest
//! snapshot, the night's timeline, the latest camera frame and the report,
//! plus a broadcast of every update as one JSON text message.
//!
//! Bounded by construction: the timeline keeps its newest
//! [`TIMELINE_LEN`] lines, the broadcast its newest [`BROADCAST_LEN`]
//! messages (a slow client skips to the latest snapshot), so memory stays
//! flat however long the night and however many clients.
//!
//! Publishing never blocks on a client and never fails: a driver calls it
//! from its own loop, and watching changes nothing it does.

use serde::Serialize;
use serde_json::{Value, json};
use std::collections::{BTreeMap, VecDeque};
use std::sync::{Arc, Mutex, MutexGuard};
use tokio::sync::broadcast;

/// Timeline lines kept for a client that joins late.
pub const TIMELINE_LEN: usize = 400;
/// Updates buffered for a slow client before it skips to the latest.
pub const BROADCAST_LEN: usize = 256;

/// A file served as it is: a plot of the report, or a camera frame.
#[derive(Clone)]
pub struct MediaFile {
    /// Its media type.
    pub content_type: &'static str,
    /// Its bytes.
    pub bytes: Arc<Vec<u8>>,
}

#[derive(Default)]
struct Shared {
    setup: Option<Arc<str>>,
    state: Option<Arc<str>>,
    timeline: VecDeque<Arc<str>>,
    frame: Option<(u64, MediaFile, Value)>,
    report: Option<Arc<str>>,
    report_files: BTreeMap<String, MediaFile>,
    drones: usize,
    published: u64,
}

/// The hub between one driver and every client.
pub struct Hub {
    shared: Mutex<Shared>,
    updates: broadcast::Sender<Arc<str>>,
}

/// Milliseconds since the Unix epoch, for a client to see how fresh an
/// update is.
pub fn wall_ms() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_millis() as u64)
        .unwrap_or(0)
}

fn text(v: &Value) -> Arc<str> {
    Arc::from(v.to_string())
}

impl Hub {
    /// An empty hub.
    pub fn new() -> Arc<Hub> {
        let (updates, _) = broadcast::channel(BROADCAST_LEN);
        Arc::new(Hub {
            shared: Mutex::new(Shared::default()),
            updates,
        })
    }

    fn lock(&self) -> MutexGuard<'_, Shared> {
        // A publisher that panicked mid-update leaves plain data behind:
        // still worth showing.
        self.shared.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn send(&self, msg: Arc<str>) {
        // No receiver is fine: nobody is watching.
        let _ = self.updates.send(msg);
    }

    /// What is being shown: `source` ("twin" or "fly"), the farm as
    /// GeoJSON-like local geometry, the tours, the drone count.
    pub fn set_setup(&self, source: &str, drones: usize, map: Value) {
        let msg = text(&json!({
            "type": "setup",
            "source": source,
            "drones": drones,
            "map": map,
        }));
        let mut s = self.lock();
        s.drones = drones;
        s.setup = Some(msg.clone());
        drop(s);
        self.send(msg);
    }

    /// How many drones commands may name.
    pub fn drones(&self) -> usize {
        self.lock().drones
    }

    /// The latest snapshot (anything serialisable: a twin's world view or
    /// a flight's).
    pub fn publish_state(&self, state: &impl Serialize) {
        let v = match serde_json::to_value(state) {
            Ok(v) => v,
            Err(e) => json!({ "error": e.to_string() }),
        };
        let mut s = self.lock();
        s.published += 1;
        let msg = text(&json!({
            "type": "state",
            "n": s.published,
            "sent_ms": wall_ms(),
            "state": v,
        }));
        s.state = Some(msg.clone());
        drop(s);
        self.send(msg);
    }

    /// One line of the event log (the twin's JSON format), or any JSON
    /// object for the timeline (an operator's command, an alert).
    pub fn publish_line(&self, kind: &str, line: Value) {
        let msg = text(&json!({ "type": kind, "line": line }));
        let mut s = self.lock();
        s.timeline.push_back(msg.clone());
        while s.timeline.len() > TIMELINE_LEN {
            s.timeline.pop_front();
        }
        drop(s);
        self.send(msg);
    }

    /// Event-log text (JSON lines); a bad line is skipped.
    pub fn publish_log(&self, bytes: &[u8]) {
        for line in bytes.split(|b| *b == b'\n').filter(|l| !l.is_empty()) {
            if let Ok(v) = serde_json::from_slice::<Value>(line) {
                self.publish_line("event", v);
            }
        }
    }

    /// The latest camera frame (`content_type` "image/png" or
    /// "image/jpeg") with what was seen in it.
    pub fn publish_frame(&self, bytes: Vec<u8>, content_type: &'static str, meta: Value) {
        let mut s = self.lock();
        let n = s.frame.as_ref().map_or(1, |(k, _, _)| k + 1);
        let msg = text(&json!({ "type": "frame", "n": n, "meta": meta }));
        let file = MediaFile {
            content_type,
            bytes: Arc::new(bytes),
        };
        s.frame = Some((n, file, meta));
        drop(s);
        self.send(msg);
    }

    /// The report (a night's or a season's summary) and its plots.
    pub fn publish_report(&self, summary: Value, files: BTreeMap<String, MediaFile>) {
        let msg = text(&json!({ "type": "report", "summary": summary,
            "files": files.keys().collect::<Vec<_>>() }));
        let mut s = self.lock();
        s.report = Some(msg.clone());
        s.report_files = files;
        drop(s);
        self.send(msg);
    }

    /// What a joining client is sent first: setup, report, timeline,
    /// the latest snapshot.
    pub fn catch_up(&self) -> Vec<Arc<str>> {
        let s = self.lock();
        let mut v: Vec<Arc<str>> = s.setup.iter().cloned().collect();
        v.extend(s.report.iter().cloned());
        v.extend(s.timeline.iter().cloned());
        v.extend(s.state.iter().cloned());
        if let Some((n, _, meta)) = &s.frame {
            v.push(text(&json!({ "type": "frame", "n": n, "meta": meta })));
        }
        v
    }

    /// The latest snapshot message (what a client that fell behind gets).
    pub fn latest_state(&self) -> Option<Arc<str>> {
        self.lock().state.clone()
    }

    /// The setup message.
    pub fn setup(&self) -> Option<Arc<str>> {
        self.lock().setup.clone()
    }

    /// The latest frame, with its media type.
    pub fn frame(&self) -> Option<MediaFile> {
        self.lock().frame.as_ref().map(|(_, f, _)| f.clone())
    }

    /// A report file by name.
    pub fn report_file(&self, name: &str) -> Option<MediaFile> {
        self.lock().report_files.get(name).cloned()
    }

    /// The timeline as JSON lines.
    pub fn timeline(&self) -> Vec<Arc<str>> {
        self.lock().timeline.iter().cloned().collect()
    }

    /// A receiver of every update from now on.
    pub fn subscribe(&self) -> broadcast::Receiver<Arc<str>> {
        self.updates.subscribe()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_timeline_stays_bounded_and_a_late_client_catches_up() {
        let hub = Hub::new();
        hub.set_setup("twin", 1, json!({}));
        for k in 0..(TIMELINE_LEN + 50) {
            hub.publish_line("event", json!({ "k": k }));
        }
        hub.publish_state(&json!({ "x": 1 }));
        let c = hub.catch_up();
        assert_eq!(c.len(), 1 + TIMELINE_LEN + 1);
        assert!(c[0].contains("\"setup\""));
        assert!(c[1].contains("\"k\":50"));
        assert!(c.last().is_some_and(|m| m.contains("\"state\"")));
        hub.publish_log(b"{\"t_us\":1}\nnot json\n\n{\"t_us\":2}\n");
        assert_eq!(hub.timeline().len(), TIMELINE_LEN);
        assert!(
            hub.timeline()
                .last()
                .is_some_and(|l| l.contains("\"t_us\":2"))
        );
    }
}
