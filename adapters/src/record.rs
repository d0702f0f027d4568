//! Flight records in MCAP (feature `mcap`), for Foxglove and for replay:
//! a twin night or a real flight as channels of JSON messages, each with
//! its schema, so that Foxglove shows the map, the drone's fix, the log and
//! the camera without set-up, and `guard replay` can feed the core's
//! recorded calls back into a fresh mission.
//!
//! Channels (all JSON; Foxglove's well-known schemas where one fits):
//!
//! | topic | schema | what |
//! | --- | --- | --- |
//! | `/guard/setup` | `guard.Setup` | once: the farm map (GeoJSON text), each drone's assignment and mission config |
//! | `/map` | `foxglove.GeoJSON` | once: the farm map |
//! | `/drone{N}/calls` | `guard.Record` | every call into the core: inputs (telemetry, detections, battery, dock, operator) and timeouts |
//! | `/drone{N}/commands`, `/drone{N}/events` | `guard.Record` | what the core gave out |
//! | `/drone{N}/fix` | `foxglove.LocationFix` | the drone's position, WGS84 |
//! | `/drone{N}/state` | `guard.DroneSnapshot` | the mission's view, battery and dock state, tracks, the latest detections |
//! | `/log` | `foxglove.Log` | the event log, one line a message |
//! | `/drone{N}/camera` | `foxglove.CompressedImage` | camera frames (JPEG) |
//!
//! The file survives a kill: it is written in chunks (each with its CRC)
//! and a chunk is closed and flushed at least once a second of wall time,
//! so a truncated file still reads up to its last whole chunk. Writing
//! never changes the run; a write error is kept and given by
//! [`RecordWriter::finish`].

use guard_core::geo::LocalFrame;
use guard_core::mission::record::Record;
use guard_core::mission::{Assignment, DroneSnapshot, MissionConfig};
use guard_core::time::Timestamp;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Why a record could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The file could not be made or written.
    #[error("flight record {path}: {reason}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// The file is not a flight record GUARD can read.
    #[error("flight record {path}: {reason}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
}

/// How often an armed drone's whole state is recorded, seconds of the
/// driver's time (its fix goes in every snapshot).
pub const STATE_EVERY_S: f64 = 10.0;

/// How often a drone on the ground is recorded (fix and state), seconds.
pub const GROUND_EVERY_S: f64 = 60.0;

/// What a record starts with: enough to build each drone's mission again.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Setup {
    /// Where it came from: "twin" or "fly".
    pub source: String,
    /// The farm map as read (GeoJSON text).
    pub farm_geojson: String,
    /// Each drone's assignment and mission config, drone 1 first.
    pub drones: Vec<DroneSetup>,
}

/// One drone's part of a [`Setup`].
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DroneSetup {
    /// Its tour and surroundings.
    pub assignment: Assignment,
    /// Its mission's config.
    pub mission: MissionConfig,
    /// The learned supervisor policy it flew (`guard-policy-mlp/1`); none
    /// for the rules (and in records older than policies).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub policy: Option<guard_core::mission::policy::mlp::MlpFile>,
}

/// A record message on a drone's calls, commands or events channel.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Stamped {
    /// Which drone, from 1.
    pub drone: usize,
    /// When (the driver's clock), microseconds.
    pub t_us: i64,
    /// What.
    pub record: Record,
}

const RECORD_SCHEMA: &str = r#"{"title":"guard.Record","type":"object","properties":{"drone":{"type":"integer"},"t_us":{"type":"integer"},"record":{"type":"object"}},"required":["drone","t_us","record"]}"#;
const SETUP_SCHEMA: &str = r#"{"title":"guard.Setup","type":"object","properties":{"source":{"type":"string"},"farm_geojson":{"type":"string"},"drones":{"type":"array"}},"required":["source","farm_geojson","drones"]}"#;
const SNAPSHOT_SCHEMA: &str = r#"{"title":"guard.DroneSnapshot","type":"object","properties":{"mission":{"type":"object"},"position_m":{"type":"array","items":{"type":"number"}},"armed":{"type":"boolean"},"deterrent":{"type":"boolean"},"charging":{"type":"boolean"},"last_frame":{}}}"#;
const TIME: &str = r#"{"type":"object","properties":{"sec":{"type":"integer","minimum":0},"nsec":{"type":"integer","minimum":0}}}"#;

fn geojson_schema() -> String {
    r#"{"title":"foxglove.GeoJSON","type":"object","properties":{"geojson":{"type":"string","description":"GeoJSON data encoded as a UTF-8 string"}}}"#.to_string()
}

fn location_fix_schema() -> String {
    format!(
        r#"{{"title":"foxglove.LocationFix","type":"object","properties":{{"timestamp":{TIME},"frame_id":{{"type":"string"}},"latitude":{{"type":"number"}},"longitude":{{"type":"number"}},"altitude":{{"type":"number"}},"position_covariance":{{"type":"array","items":{{"type":"number"}},"minItems":9,"maxItems":9}},"position_covariance_type":{{"type":"integer"}}}}}}"#
    )
}

fn log_schema() -> String {
    format!(
        r#"{{"title":"foxglove.Log","type":"object","properties":{{"timestamp":{TIME},"level":{{"type":"integer"}},"message":{{"type":"string"}},"name":{{"type":"string"}},"file":{{"type":"string"}},"line":{{"type":"integer","minimum":0}}}}}}"#
    )
}

fn image_schema() -> String {
    format!(
        r#"{{"title":"foxglove.CompressedImage","type":"object","properties":{{"timestamp":{TIME},"frame_id":{{"type":"string"}},"data":{{"type":"string","contentEncoding":"base64"}},"format":{{"type":"string"}}}}}}"#
    )
}

fn stamp(t: Timestamp) -> serde_json::Value {
    let us = t.0.max(0);
    serde_json::json!({ "sec": us / 1_000_000, "nsec": (us % 1_000_000) * 1000 })
}

fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let n = (u32::from(c[0]) << 16)
            | (u32::from(*c.get(1).unwrap_or(&0)) << 8)
            | u32::from(*c.get(2).unwrap_or(&0));
        for k in 0..4 {
            if k <= c.len() {
                out.push(A[((n >> (18 - 6 * k)) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// Writes one flight record.
pub struct RecordWriter {
    w: Option<mcap::Writer<BufWriter<std::fs::File>>>,
    path: PathBuf,
    frame: LocalFrame,
    schemas: BTreeMap<&'static str, u16>,
    channels: BTreeMap<String, u16>,
    sequence: u32,
    last_flush: Instant,
    error: Option<String>,
    messages: u64,
    /// When each drone's state was last written.
    last_state: BTreeMap<usize, Timestamp>,
    /// When each drone's fix was last written.
    last_fix: BTreeMap<usize, Timestamp>,
}

impl RecordWriter {
    /// Creates `path` and writes the set-up (and the map).
    pub fn create(path: &Path, frame: LocalFrame, setup: &Setup) -> Result<Self, RecordError> {
        let io = |e: &dyn std::fmt::Display| RecordError::Io {
            path: path.to_path_buf(),
            reason: e.to_string(),
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| io(&e))?;
        }
        let file = std::fs::File::create(path).map_err(|e| io(&e))?;
        let w = mcap::WriteOptions::new()
            .profile("")
            .library("guard")
            .compression(None)
            .chunk_size(Some(1 << 20))
            .create(BufWriter::new(file))
            .map_err(|e| io(&e))?;
        let mut r = RecordWriter {
            w: Some(w),
            path: path.to_path_buf(),
            frame,
            schemas: BTreeMap::new(),
            channels: BTreeMap::new(),
            sequence: 0,
            last_flush: Instant::now(),
            error: None,
            messages: 0,
            last_state: BTreeMap::new(),
            last_fix: BTreeMap::new(),
        };
        let t = Timestamp(0);
        r.json("/guard/setup", "guard.Setup", SETUP_SCHEMA, t, setup);
        r.json(
            "/map",
            "foxglove.GeoJSON",
            &geojson_schema(),
            t,
            &serde_json::json!({ "geojson": setup.farm_geojson }),
        );
        if let Some(e) = r.error.take() {
            return Err(io(&e));
        }
        Ok(r)
    }

    fn channel(&mut self, topic: &str, schema: &'static str, schema_json: &str) -> Option<u16> {
        if let Some(c) = self.channels.get(topic) {
            return Some(*c);
        }
        let w = self.w.as_mut()?;
        let sid = match self.schemas.get(schema) {
            Some(s) => *s,
            None => {
                let s = w
                    .add_schema(schema, "jsonschema", schema_json.as_bytes())
                    .map_err(|e| self.error.get_or_insert(e.to_string()).clone())
                    .ok()?;
                self.schemas.insert(schema, s);
                s
            }
        };
        let c = w
            .add_channel(sid, topic, "json", &BTreeMap::new())
            .map_err(|e| self.error.get_or_insert(e.to_string()).clone())
            .ok()?;
        self.channels.insert(topic.to_string(), c);
        Some(c)
    }

    fn json(
        &mut self,
        topic: &str,
        schema: &'static str,
        schema_json: &str,
        t: Timestamp,
        v: &impl Serialize,
    ) {
        if self.error.is_some() {
            return;
        }
        let Some(channel_id) = self.channel(topic, schema, schema_json) else {
            return;
        };
        let data = match serde_json::to_vec(v) {
            Ok(d) => d,
            Err(e) => {
                self.error = Some(e.to_string());
                return;
            }
        };
        self.sequence = self.sequence.wrapping_add(1);
        let time = t.0.max(0) as u64 * 1000;
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: self.sequence,
            log_time: time,
            publish_time: time,
        };
        if let Some(w) = self.w.as_mut()
            && let Err(e) = w.write_to_known_channel(&header, &data)
        {
            self.error = Some(e.to_string());
        }
        self.messages += 1;
        if self.last_flush.elapsed().as_secs_f64() >= 1.0 {
            self.flush();
        }
    }

    /// Closes the chunk under way and flushes it to the file (done by
    /// itself at least once a second).
    pub fn flush(&mut self) {
        self.last_flush = Instant::now();
        if let Some(w) = self.w.as_mut()
            && let Err(e) = w.flush()
        {
            self.error.get_or_insert(e.to_string());
        }
    }

    /// One of the core's calls or outputs, of drone `drone` (from 1).
    pub fn mission_record(&mut self, drone: usize, t: Timestamp, record: &Record) {
        let kind = match record {
            Record::Call(_) => "calls",
            Record::Command(_) => "commands",
            Record::Event(_) => "events",
        };
        let topic = format!("/drone{drone}/{kind}");
        let msg = Stamped {
            drone,
            t_us: t.0,
            record: record.clone(),
        };
        self.json(&topic, "guard.Record", RECORD_SCHEMA, t, &msg);
    }

    /// A drone's snapshot: its fix (WGS84) each time while it is armed,
    /// its state at most every [`STATE_EVERY_S`] of the driver's time;
    /// both every [`GROUND_EVERY_S`] on the ground.
    pub fn snapshot(&mut self, t: Timestamp, d: &DroneSnapshot) {
        let drone = d.mission.drone;
        let every = |last: Option<&Timestamp>, s: f64| {
            last.is_none_or(|l| t.since(*l) >= guard_core::time::Duration::from_secs_f64(s))
        };
        let state_every = if d.armed {
            STATE_EVERY_S
        } else {
            GROUND_EVERY_S
        };
        if !d.armed && !every(self.last_fix.get(&drone), GROUND_EVERY_S) {
            return;
        }
        self.last_fix.insert(drone, t);
        let p = d.position_m;
        let ll = self.frame.to_wgs84(glam::DVec2::new(p[0], p[1]));
        let covariance = vec![0.0_f64; 9];
        let fix = serde_json::json!({
            "timestamp": stamp(t), "frame_id": format!("drone{drone}"),
            "latitude": ll.lat_deg, "longitude": ll.lon_deg, "altitude": p[2],
            "position_covariance": covariance, "position_covariance_type": 0,
        });
        self.json(
            &format!("/drone{drone}/fix"),
            "foxglove.LocationFix",
            &location_fix_schema(),
            t,
            &fix,
        );
        if every(self.last_state.get(&drone), state_every) {
            self.last_state.insert(drone, t);
            self.json(
                &format!("/drone{drone}/state"),
                "guard.DroneSnapshot",
                SNAPSHOT_SCHEMA,
                t,
                d,
            );
        }
    }

    /// A line of the event log (JSON text), as a Foxglove log message.
    pub fn log_line(&mut self, t: Timestamp, line: &str) {
        let level = if line.contains("\"fault\"") || line.contains("\"violation\"") {
            4
        } else {
            2
        };
        let msg = serde_json::json!({
            "timestamp": stamp(t), "level": level, "message": line.trim_end(),
            "name": "guard", "file": "", "line": 0,
        });
        self.json("/log", "foxglove.Log", &log_schema(), t, &msg);
    }

    /// A camera frame of drone `drone`, compressed as `format` says
    /// ("jpeg" or "png").
    pub fn camera_image(&mut self, t: Timestamp, drone: usize, bytes: &[u8], format: &str) {
        let msg = serde_json::json!({
            "timestamp": stamp(t), "frame_id": format!("drone{drone}_camera"),
            "data": base64(bytes), "format": format,
        });
        self.json(
            &format!("/drone{drone}/camera"),
            "foxglove.CompressedImage",
            &image_schema(),
            t,
            &msg,
        );
    }

    /// Messages written so far.
    pub fn messages(&self) -> u64 {
        self.messages
    }

    /// Writes the summary and closes the file; the first error met, if any.
    pub fn finish(mut self) -> Result<u64, RecordError> {
        if let Some(mut w) = self.w.take()
            && let Err(e) = w.finish()
        {
            self.error.get_or_insert(e.to_string());
        }
        match self.error.take() {
            Some(reason) => Err(RecordError::Io {
                path: self.path.clone(),
                reason,
            }),
            None => Ok(self.messages),
        }
    }
}

/// What a record holds for a replay.
pub struct ReadRecord {
    /// Its set-up.
    pub setup: Setup,
    /// Each drone's records (calls and outputs), in the order written.
    pub drones: BTreeMap<usize, Vec<Record>>,
    /// Whether the file ended before its summary (a killed recorder).
    pub truncated: bool,
}

/// Reads a record's set-up and the core's calls and outputs. A file cut
/// short (a killed recorder) is read up to its last whole chunk.
pub fn read_record(path: &Path) -> Result<ReadRecord, RecordError> {
    let bad = |reason: String| RecordError::Invalid {
        path: path.to_path_buf(),
        reason,
    };
    let bytes = std::fs::read(path).map_err(|e| RecordError::Io {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })?;
    if !bytes.starts_with(b"\x89MCAP0\r\n") {
        return Err(bad(
            "not MCAP (it does not start with MCAP's magic bytes)".into()
        ));
    }
    let mut setup = None;
    let mut drones: BTreeMap<usize, Vec<Record>> = BTreeMap::new();
    let mut truncated = false;
    let stream = mcap::MessageStream::new(&bytes).map_err(|e| bad(format!("not MCAP: {e}")))?;
    for m in stream {
        let m = match m {
            Ok(m) => m,
            Err(_) => {
                truncated = true;
                break;
            }
        };
        let topic = m.channel.topic.as_str();
        if topic == "/guard/setup" {
            setup = Some(
                serde_json::from_slice::<Setup>(&m.data)
                    .map_err(|e| bad(format!("/guard/setup: {e}")))?,
            );
        } else if topic.starts_with("/drone")
            && (topic.ends_with("/calls")
                || topic.ends_with("/commands")
                || topic.ends_with("/events"))
        {
            let s: Stamped = serde_json::from_slice(&m.data)
                .map_err(|e| bad(format!("{topic}, message {}: {e}", m.sequence)))?;
            drones.entry(s.drone).or_default().push(s.record);
        }
    }
    let setup = setup.ok_or_else(|| bad("no /guard/setup message".into()))?;
    Ok(ReadRecord {
        setup,
        drones,
        truncated,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_is_the_standard_alphabet_with_padding() {
        assert_eq!(base64(b""), "");
        assert_eq!(base64(b"f"), "Zg==");
        assert_eq!(base64(b"fo"), "Zm8=");
        assert_eq!(base64(b"foo"), "Zm9v");
        assert_eq!(base64(b"foobar"), "Zm9vYmFy");
        assert_eq!(base64(&[0xff, 0xfe]), "//4=");
    }
}
