//! Byte layouts that signatures and encryption bind, and the limits both sides enforce
//! (`shared_proto.contract`). A phone SDK in any language must build exactly these bytes; the golden
//! vectors (`shared_proto/vectors/contract.json`) pin them.

/// Domain-separation contexts: a signature made for one kind of message never verifies as another.
pub const GRANT_CONTEXT: &[u8] = b"rendezvous/v1/grant";
pub const REVOCATION_CONTEXT: &[u8] = b"rendezvous/v1/revocation";
pub const MATCH_CONTEXT: &[u8] = b"rendezvous/v1/match";
pub const TICKET_CONTEXT: &[u8] = b"rendezvous/v1/ticket";
pub const SHOW_CONTEXT: &[u8] = b"rendezvous/v1/show";

/// What a `rendezvous.v1.Sealed` under a grant's batch key holds; bound into its associated data,
/// so a sealed message of one kind never opens as another (a probe reflected back as a reply fails).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SealKind {
    Revocation,
    ClockProbe,
    ClockReply,
    Match,
    Show,
}

impl SealKind {
    /// The kind's bytes as the associated data carries them.
    pub fn label(self) -> &'static [u8] {
        match self {
            SealKind::Revocation => b"rendezvous/v1/sealed/revocation",
            SealKind::ClockProbe => b"rendezvous/v1/sealed/clock-probe",
            SealKind::ClockReply => b"rendezvous/v1/sealed/clock-reply",
            SealKind::Match => b"rendezvous/v1/sealed/match",
            SealKind::Show => b"rendezvous/v1/sealed/show",
        }
    }
}

pub const BATCH_KEY_BYTES: usize = 32;
pub const GRANT_ID_BYTES: usize = 16;
pub const NONCE_BYTES: usize = 12;
pub const ED25519_KEY_BYTES: usize = 32;
pub const X25519_KEY_BYTES: usize = 32;
pub const CHALLENGE_BYTES: usize = 16;
pub const TAG_BYTES: usize = 16;
pub const SHOW_NONCE_BYTES: usize = 16;

/// Serialised ImuBatch sizes, bytes: a batch is padded to the smallest that holds it, so an observer
/// sees a few sizes, not one that follows the rider's motion.
pub const PADDED_BATCH_BYTES: [usize; 6] = [264, 512, 1024, 4096, 16384, 65536 - 1024];

/// Bytes: a receiver drops any larger message unread.
pub const MAX_MESSAGE_BYTES: usize = 64 * 1024;
/// ns: how far the phone's and the vehicle's clocks may disagree when checking validity windows.
pub const CLOCK_TOLERANCE_NS: i64 = 5_000_000_000;
/// ns: the longest validity a grant may ask for (30 minutes).
pub const MAX_GRANT_VALIDITY_NS: i64 = 30 * 60 * 1_000_000_000;

/// Show requests (docs/protocol.md, "Show requests"): 1 to `MAX_SHOW_BEATS` beats within `MAX_SHOW_SPAN_MS` of
/// the start; the first beat at most `MAX_SHOW_LEAD_NS` ahead of the phone's clock (beyond the tolerance), the
/// deadline at most `MAX_SHOW_WINDOW_NS` after the start.
pub const MAX_SHOW_BEATS: usize = 8;
pub const MAX_SHOW_SPAN_MS: i64 = 8_000;
pub const MAX_SHOW_LEAD_NS: i64 = 10_000_000_000;
pub const MAX_SHOW_WINDOW_NS: i64 = 20_000_000_000;

fn length_prefixed(parts: &[&[u8]]) -> Vec<u8> {
    let mut out = Vec::with_capacity(parts.iter().map(|part| 4 + part.len()).sum());
    for part in parts {
        out.extend_from_slice(&(part.len() as u32).to_le_bytes());
        out.extend_from_slice(part);
    }
    out
}

/// What Ed25519 signs: `len(context) || context || len(message) || message` (u32 LE lengths).
pub fn signing_input(context: &[u8], message: &[u8]) -> Vec<u8> {
    length_prefixed(&[context, message])
}

/// AEAD associated data of a SealedBatch: `u32 len || "rendezvous/v1/imu" || u32 len || ride_id (UTF-8)
/// || u32 len || grant_id || u64 LE sequence`.
pub fn batch_associated_data(ride_id: &str, grant_id: &[u8], sequence: u64) -> Vec<u8> {
    let mut out = length_prefixed(&[b"rendezvous/v1/imu", ride_id.as_bytes(), grant_id]);
    out.extend_from_slice(&sequence.to_le_bytes());
    out
}

/// HPKE `info` when a SignedGrant is sealed to its vehicle (`ConsentMessage.sealed_grant`).
pub fn grant_seal_info(ride_id: &str, grant_id: &[u8]) -> Vec<u8> {
    length_prefixed(&[b"rendezvous/v1/grant-seal", ride_id.as_bytes(), grant_id])
}

/// AEAD associated data of a `Sealed` message: `u32 len || kind || u32 len || ride_id || u32 len || grant_id`.
pub fn sealed_associated_data(kind: SealKind, ride_id: &str, grant_id: &[u8]) -> Vec<u8> {
    length_prefixed(&[kind.label(), ride_id.as_bytes(), grant_id])
}

/// The serialised size (bytes) an ImuBatch of `size` bytes is padded to (its own size past the last).
pub fn padded_batch_bytes(size: usize) -> usize {
    PADDED_BATCH_BYTES.iter().copied().find(|&bucket| bucket >= size).unwrap_or(size)
}
