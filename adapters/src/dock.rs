//! The dock controller's line protocol, sans-IO: bytes in, core inputs out;
//! core commands in, bytes out. The transport (serial or TCP) is the
//! caller's.
//!
//! ASCII lines ending in `\n` (a `\r` before it is ignored), at most 512
//! bytes. The dock sends, whenever something changes and at least once a
//! second while a drone is on the pad:
//!
//! ```text
//! STATUS contacts=1 mohm=21.5 charger=cc cells=4.01,4.02,4.01,4.00,4.02,4.01 temp_c=31.2 fuse=0 ah=1.234
//! ```
//!
//! `contacts` 0/1; `mohm` the contact resistance or `-` without contact;
//! `charger` one of `idle`, `cc`, `cv`, `paused_hot`, `complete`, `fault`;
//! `cells` the cell voltages; `temp_c` the pack temperature; `fuse` 1 when
//! the pack's thermal fuse is open; `ah` the charge put in this session.
//! Unknown keys are ignored (newer docks may say more); a missing or
//! malformed known key is an error naming it. The dock may also send
//! `ERR <text>`. GUARD sends `CHARGE START`, `CHARGE STOP` and `STATUS?`.

use guard_core::mission::{ChargerState, Command, DockStatus, Input};

/// Longest line accepted, bytes.
pub const MAX_LINE: usize = 512;

/// What is wrong with a line from the dock.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DockError {
    /// The line is longer than [`MAX_LINE`] (it is dropped).
    #[error("dock line longer than {MAX_LINE} bytes dropped")]
    TooLong,
    /// Not ASCII text.
    #[error("dock line is not text")]
    NotText,
    /// An unknown line kind.
    #[error("unknown dock line '{0}'")]
    Unknown(String),
    /// A key is missing or malformed.
    #[error("dock STATUS: {key}: {problem}")]
    Field {
        /// The key.
        key: &'static str,
        /// What is wrong.
        problem: String,
    },
    /// The dock reports an error of its own.
    #[error("dock says: {0}")]
    Dock(String),
}

/// A dock report.
#[derive(Debug, Clone, PartialEq)]
pub struct DockReport {
    /// What the mission needs.
    pub status: DockStatus,
    /// Cell voltages, volts.
    pub cells_v: Vec<f64>,
}

/// The codec: feed it bytes, take reports.
#[derive(Debug, Default)]
pub struct DockCodec {
    buf: Vec<u8>,
    overflow: bool,
}

fn charger_state(s: &str) -> Option<ChargerState> {
    Some(match s {
        "idle" => ChargerState::Idle,
        "cc" => ChargerState::ConstantCurrent,
        "cv" => ChargerState::ConstantVoltage,
        "paused_hot" => ChargerState::PausedOverTemperature,
        "complete" => ChargerState::Complete,
        "fault" => ChargerState::Fault,
        _ => return None,
    })
}

fn charger_word(s: ChargerState) -> &'static str {
    match s {
        ChargerState::Idle => "idle",
        ChargerState::ConstantCurrent => "cc",
        ChargerState::ConstantVoltage => "cv",
        ChargerState::PausedOverTemperature => "paused_hot",
        ChargerState::Complete => "complete",
        ChargerState::Fault => "fault",
    }
}

/// Parse one line (without its newline).
pub fn parse_line(line: &str) -> Result<DockReport, DockError> {
    let line = line.trim_end_matches('\r').trim();
    if let Some(rest) = line.strip_prefix("ERR") {
        return Err(DockError::Dock(rest.trim().to_string()));
    }
    let Some(rest) = line.strip_prefix("STATUS ") else {
        return Err(DockError::Unknown(line.chars().take(40).collect()));
    };
    let mut contacts = None;
    let mut mohm = None;
    let mut charger = None;
    let mut cells = None;
    let mut temp = None;
    let mut fuse = None;
    let mut ah = None;
    let field = |key: &'static str, problem: &str| DockError::Field {
        key,
        problem: problem.to_string(),
    };
    let num = |key: &'static str, v: &str| -> Result<f64, DockError> {
        v.parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .ok_or_else(|| field(key, &format!("'{v}' is not a number")))
    };
    for kv in rest.split_whitespace() {
        let Some((k, v)) = kv.split_once('=') else {
            return Err(DockError::Unknown(kv.to_string()));
        };
        match k {
            "contacts" => {
                contacts = Some(match v {
                    "0" => false,
                    "1" => true,
                    _ => return Err(field("contacts", "must be 0 or 1")),
                })
            }
            "mohm" => {
                mohm = Some(if v == "-" {
                    None
                } else {
                    Some(num("mohm", v)?)
                })
            }
            "charger" => {
                charger = Some(
                    charger_state(v)
                        .ok_or_else(|| field("charger", &format!("unknown state '{v}'")))?,
                )
            }
            "cells" => {
                let c: Result<Vec<f64>, _> = v.split(',').map(|x| num("cells", x)).collect();
                cells = Some(c?)
            }
            "temp_c" => temp = Some(num("temp_c", v)?),
            "fuse" => {
                fuse = Some(match v {
                    "0" => false,
                    "1" => true,
                    _ => return Err(field("fuse", "must be 0 or 1")),
                })
            }
            "ah" => ah = Some(num("ah", v)?),
            _ => {}
        }
    }
    let status = DockStatus {
        contacts_ok: contacts.ok_or_else(|| field("contacts", "missing"))?,
        contact_resistance_mohm: mohm.ok_or_else(|| field("mohm", "missing"))?,
        charger: charger.ok_or_else(|| field("charger", "missing"))?,
        pack_temperature_c: temp.ok_or_else(|| field("temp_c", "missing"))?,
        thermal_fuse_open: fuse.ok_or_else(|| field("fuse", "missing"))?,
        session_ah: ah.unwrap_or(0.0),
    };
    Ok(DockReport {
        status,
        cells_v: cells.unwrap_or_default(),
    })
}

/// The line a dock sends for a report (used by the simulated dock).
pub fn format_status(r: &DockReport) -> String {
    let s = &r.status;
    let cells: Vec<String> = r.cells_v.iter().map(|v| format!("{v:.3}")).collect();
    format!(
        "STATUS contacts={} mohm={} charger={} cells={} temp_c={:.1} fuse={} ah={:.3}\n",
        u8::from(s.contacts_ok),
        s.contact_resistance_mohm
            .map_or("-".to_string(), |m| format!("{m:.1}")),
        charger_word(s.charger),
        if cells.is_empty() {
            "-".to_string()
        } else {
            cells.join(",")
        },
        s.pack_temperature_c,
        u8::from(s.thermal_fuse_open),
        s.session_ah
    )
}

impl DockCodec {
    /// An empty codec.
    pub fn new() -> Self {
        DockCodec::default()
    }

    /// Bytes from the dock; complete lines come out as inputs or errors.
    pub fn push(&mut self, bytes: &[u8]) -> Vec<Result<Input, DockError>> {
        let mut out = Vec::new();
        for &b in bytes {
            if b == b'\n' {
                if self.overflow {
                    out.push(Err(DockError::TooLong));
                } else {
                    match std::str::from_utf8(&self.buf) {
                        Ok(l) if l.trim().is_empty() => {}
                        Ok(l) => out.push(parse_line(l).map(|r| Input::Dock(r.status))),
                        Err(_) => out.push(Err(DockError::NotText)),
                    }
                }
                self.buf.clear();
                self.overflow = false;
            } else if self.buf.len() >= MAX_LINE {
                self.overflow = true;
            } else {
                self.buf.push(b);
            }
        }
        out
    }

    /// The bytes for a core command, when it is the dock's.
    pub fn encode(cmd: &Command) -> Option<&'static [u8]> {
        match cmd {
            Command::StartCharge => Some(b"CHARGE START\n"),
            Command::StopCharge => Some(b"CHARGE STOP\n"),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report() -> DockReport {
        DockReport {
            status: DockStatus {
                contacts_ok: true,
                contact_resistance_mohm: Some(21.5),
                charger: ChargerState::ConstantVoltage,
                pack_temperature_c: 31.2,
                thermal_fuse_open: false,
                session_ah: 1.234,
            },
            cells_v: vec![4.01, 4.02, 4.01, 4.0, 4.02, 4.01],
        }
    }

    #[test]
    fn round_trip_at_every_chunk_size() {
        let line = format_status(&report());
        let mut bytes = b"garbage without newline is one bad line\n".to_vec();
        bytes.extend_from_slice(line.as_bytes());
        bytes.extend_from_slice(b"ERR charger overheated\r\n");
        for chunk in 1..bytes.len() {
            let mut c = DockCodec::new();
            let mut out = Vec::new();
            for part in bytes.chunks(chunk) {
                out.extend(c.push(part));
            }
            assert_eq!(out.len(), 3, "chunk {chunk}");
            assert!(matches!(out[0], Err(DockError::Unknown(_))));
            assert_eq!(out[1], Ok(Input::Dock(report().status)));
            assert_eq!(out[2], Err(DockError::Dock("charger overheated".into())));
        }
    }

    #[test]
    fn bad_fields_are_named_and_long_lines_dropped() {
        let e = parse_line("STATUS contacts=2 mohm=- charger=cc temp_c=20 fuse=0")
            .expect_err("contacts");
        assert_eq!(e.to_string(), "dock STATUS: contacts: must be 0 or 1");
        let e =
            parse_line("STATUS contacts=1 mohm=abc charger=cc temp_c=20 fuse=0").expect_err("mohm");
        assert!(e.to_string().contains("mohm"));
        let e = parse_line("STATUS contacts=1 mohm=20 charger=cc fuse=0").expect_err("temp");
        assert!(e.to_string().contains("temp_c: missing"));
        let mut c = DockCodec::new();
        let mut long = vec![b'S'; 2000];
        long.push(b'\n');
        assert_eq!(c.push(&long), vec![Err(DockError::TooLong)]);
        assert_eq!(
            DockCodec::encode(&Command::StartCharge),
            Some(&b"CHARGE START\n"[..])
        );
        assert_eq!(DockCodec::encode(&Command::Deterrent { on: true }), None);
    }
}
