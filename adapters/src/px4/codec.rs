//! MAVLink 2 framing, sans-IO: bytes in (cut anywhere), messages out;
//! messages in, bytes out, signed when a key is set.
//!
//! The splitter resynchronises on the 0xFD start byte, checks the CRC with
//! the message's CRC-extra before trusting a frame, drops frames with
//! incompatibility flags it does not know (as the MAVLink spec requires)
//! and never panics on garbage. MAVLink 1 frames are not accepted.

use mavlink::dialects::common::MavMessage;
use mavlink::{
    MAVLinkV2MessageRaw, MavHeader, MavlinkVersion, Message, SigningConfig, SigningData,
};

const MAGIC: u8 = 0xFD;
const HEADER: usize = 10; // magic + 9 header bytes
const CRC: usize = 2;
const SIGNATURE: usize = 13;
const IFLAG_SIGNED: u8 = 0x01;

/// Why a frame was dropped.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// Bytes that were not part of any frame.
    #[error("{0} byte(s) of noise skipped")]
    Noise(usize),
    /// A frame whose message this dialect does not know.
    #[error("message id {0} is not in the common dialect")]
    UnknownMessage(u32),
    /// The payload would not parse.
    #[error("message id {0}: payload does not parse")]
    BadPayload(u32),
    /// Signing is on and the frame is unsigned.
    #[error("unsigned frame refused (signing is on)")]
    Unsigned,
    /// The signature is wrong or replayed.
    #[error("bad or replayed signature")]
    BadSignature,
}

/// The MAVLink 2 codec of one link.
pub struct Codec {
    buf: Vec<u8>,
    signing: Option<SigningData>,
    require_signed: bool,
    sequence: u8,
    /// Our system and component ids.
    pub header: MavHeader,
}

impl Codec {
    /// A codec sending as `system_id`/`component_id`; with a 32-byte key,
    /// outgoing frames are signed and unsigned incoming frames refused.
    pub fn new(system_id: u8, component_id: u8, key: Option<[u8; 32]>) -> Self {
        let signing = key.map(|k| SigningData::from_config(SigningConfig::new(k, 0, true, false)));
        Codec {
            buf: Vec::with_capacity(4096),
            require_signed: signing.is_some(),
            signing,
            sequence: 0,
            header: MavHeader {
                system_id: u32::from(system_id),
                component_id,
                sequence: 0,
            },
        }
    }

    /// Bytes from the link.
    pub fn push(&mut self, bytes: &[u8]) {
        // Bound the buffer: a stream that never frames is noise.
        if self.buf.len() > 1 << 16 {
            self.buf.clear();
        }
        self.buf.extend_from_slice(bytes);
    }

    /// The next complete message or dropped frame, if any.
    pub fn next_frame(&mut self) -> Option<Result<(MavHeader, MavMessage), FrameError>> {
        {
            let start = self.buf.iter().position(|b| *b == MAGIC);
            match start {
                None => {
                    let n = self.buf.len();
                    self.buf.clear();
                    return (n > 0).then_some(Err(FrameError::Noise(n)));
                }
                Some(s) if s > 0 => {
                    self.buf.drain(..s);
                    return Some(Err(FrameError::Noise(s)));
                }
                Some(_) => {}
            }
            if self.buf.len() < HEADER {
                return None;
            }
            let len = usize::from(self.buf[1]);
            let iflags = self.buf[2];
            if iflags & !IFLAG_SIGNED != 0 {
                self.buf.drain(..1);
                return Some(Err(FrameError::Noise(1)));
            }
            let signed = iflags & IFLAG_SIGNED != 0;
            let total = HEADER + len + CRC + if signed { SIGNATURE } else { 0 };
            if self.buf.len() < total {
                return None;
            }
            let mut raw = MAVLinkV2MessageRaw::new();
            raw.as_mut_slice()[..total].copy_from_slice(&self.buf[..total]);
            let id = raw.message_id();
            if !raw.has_valid_crc::<MavMessage>() {
                // Not a frame after all (or a message we cannot check):
                // resynchronise one byte on.
                self.buf.drain(..1);
                if MavMessage::default_message_from_id(id).is_none() {
                    return Some(Err(FrameError::UnknownMessage(id)));
                }
                return Some(Err(FrameError::Noise(1)));
            }
            self.buf.drain(..total);
            if self.require_signed && !signed {
                return Some(Err(FrameError::Unsigned));
            }
            if signed
                && let Some(s) = &self.signing
                && !s.verify_signature(&raw)
            {
                return Some(Err(FrameError::BadSignature));
            }
            let header = MavHeader {
                system_id: raw.system_id(),
                component_id: raw.component_id(),
                sequence: raw.sequence(),
            };
            Some(
                match MavMessage::parse(MavlinkVersion::V2, id, raw.payload()) {
                    Ok(m) => Ok((header, m)),
                    Err(_) => Err(FrameError::BadPayload(id)),
                },
            )
        }
    }

    /// The bytes of one message (signed when the codec has a key).
    pub fn encode(&mut self, msg: &MavMessage) -> Vec<u8> {
        let header = MavHeader {
            sequence: self.sequence,
            ..self.header
        };
        self.sequence = self.sequence.wrapping_add(1);
        let mut out = Vec::with_capacity(64);
        // Writing to a Vec cannot fail.
        let _ = mavlink::write_v2_msg_signed(&mut out, header, msg, self.signing.as_ref());
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::{HEARTBEAT_DATA, MavAutopilot, MavModeFlag, MavState, MavType};

    fn heartbeat(custom: u32) -> MavMessage {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: custom,
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
            base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        })
    }

    fn decode_all(c: &mut Codec, bytes: &[u8], chunk: usize) -> (Vec<MavMessage>, usize) {
        let mut msgs = Vec::new();
        let mut errors = 0;
        for part in bytes.chunks(chunk) {
            c.push(part);
            while let Some(r) = c.next_frame() {
                match r {
                    Ok((_, m)) => msgs.push(m),
                    Err(_) => errors += 1,
                }
            }
        }
        (msgs, errors)
    }

    #[test]
    fn frames_cut_at_every_chunk_size_come_out_whole() {
        let mut tx = Codec::new(1, 1, None);
        let mut bytes = vec![0x00, 0xFD, 0x03, 0xAA];
        for k in 0..5 {
            bytes.extend(tx.encode(&heartbeat(k)));
            bytes.extend([0x55, 0xFD]);
        }
        for chunk in 1..=bytes.len() {
            let mut rx = Codec::new(255, 190, None);
            let (msgs, _) = decode_all(&mut rx, &bytes, chunk);
            assert_eq!(msgs.len(), 5, "chunk {chunk}");
            for (k, m) in msgs.iter().enumerate() {
                assert_eq!(m, &heartbeat(k as u32));
            }
        }
    }

    #[test]
    fn signing_refuses_unsigned_and_foreign_keys() {
        let key = [7u8; 32];
        let mut signed_tx = Codec::new(1, 1, Some(key));
        let mut plain_tx = Codec::new(1, 1, None);
        let mut other_tx = Codec::new(1, 1, Some([9u8; 32]));
        let mut rx = Codec::new(255, 190, Some(key));
        let (ok, _) = decode_all(&mut rx, &signed_tx.encode(&heartbeat(1)), 7);
        assert_eq!(ok.len(), 1);
        rx.push(&plain_tx.encode(&heartbeat(2)));
        assert_eq!(
            rx.next_frame().map(|r| r.err()),
            Some(Some(FrameError::Unsigned))
        );
        rx.push(&other_tx.encode(&heartbeat(3)));
        assert_eq!(
            rx.next_frame().map(|r| r.err()),
            Some(Some(FrameError::BadSignature))
        );
    }
}
