//! What an operator can ask, how a command's body is read, and the order
//! a command becomes once it passed every check.
//!
//! Pure: [`parse_body`] takes the bytes as they came and says exactly
//! what is wrong with them; it never panics on any input (a fuzz target
//! and a property test hold it to that). It decides nothing about the
//! mission: the core checks an order like any other input.

use serde::{Deserialize, Serialize};

/// The largest command body accepted, bytes.
pub const MAX_BODY_BYTES: usize = 1024;

/// The longest `operator` text a body may carry, characters.
pub const MAX_OPERATOR_CHARS: usize = 40;

/// What an operator can ask from the page.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Request {
    /// Stop patrolling, fly home, land on the dock and stay.
    ReturnHome,
    /// Stop where the current segment ends and hover.
    Pause,
    /// Go on: a paused patrol flies on, a stopped drone may fly again.
    Resume,
}

/// A command that passed every check, for the driver.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Order {
    /// Its number in this station's log.
    pub id: u64,
    /// Which drone, from 1.
    pub drone: usize,
    /// What.
    pub request: Request,
    /// Who sent it: the token's operator and the peer's address.
    pub from: String,
}

/// The body of `POST /api/command`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CommandBody {
    /// Which drone, from 1.
    pub drone: usize,
    /// What.
    pub request: Request,
    /// A fresh value for each press (8 to 64 letters, digits or `-`).
    pub nonce: String,
    /// A note of who pressed, as the sender typed it; the log's "who" is
    /// the token's operator, and this is kept beside it.
    #[serde(default)]
    pub operator: Option<String>,
}

/// Reads a command body: JSON of the documented shape, an `operator` of
/// at most [`MAX_OPERATOR_CHARS`] printable characters.
pub fn parse_body(bytes: &[u8]) -> Result<CommandBody, String> {
    if bytes.len() > MAX_BODY_BYTES {
        return Err(format!(
            "the body has {} bytes, at most {MAX_BODY_BYTES}",
            bytes.len()
        ));
    }
    let body: CommandBody = serde_json::from_slice(bytes).map_err(|e| {
        format!(
            "the body must be JSON {{\"drone\": N, \"request\": \"return_home\" | \"pause\" | \"resume\", \"nonce\": \"...\"}}: {e}"
        )
    })?;
    if let Some(op) = &body.operator
        && (op.chars().count() > MAX_OPERATOR_CHARS || op.chars().any(char::is_control))
    {
        return Err(format!(
            "operator: at most {MAX_OPERATOR_CHARS} printable characters"
        ));
    }
    Ok(body)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_body_is_read_or_refused_with_what_is_wrong() {
        let b = parse_body(br#"{"drone": 1, "request": "pause", "nonce": "abcdefgh-1"}"#)
            .expect("reads");
        assert_eq!(b.request, Request::Pause);
        assert_eq!(b.operator, None);
        for (body, says) in [
            (
                &br#"{"drone": 1, "request": "fly_away", "nonce": "abcdefgh-1"}"#[..],
                "unknown variant",
            ),
            (
                br#"{"drone": 1, "request": "pause", "nonce": "abcdefgh-1", "x": 1}"#,
                "unknown field",
            ),
            (
                br#"{"drone": -1, "request": "pause", "nonce": "abcdefgh-1"}"#,
                "invalid value",
            ),
            (
                br#"{"drone": 1, "request": "pause", "nonce": "abcdefgh-1", "operator": "a\nb"}"#,
                "operator",
            ),
            (b"\xff\xfe", "must be JSON"),
        ] {
            let e = parse_body(body).expect_err("refused");
            assert!(e.contains(says), "{e}");
        }
        let big = vec![b' '; MAX_BODY_BYTES + 1];
        assert!(
            parse_body(&big)
                .expect_err("refused")
                .contains("at most 1024")
        );
    }
}
