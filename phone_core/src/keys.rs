//! Zenoh key expressions of the protocol (`shared_proto.keys`, docs/protocol.md "Key expressions").
//!
//! No ride id or vehicle id appears in a key: a ride's keys live under its ride tag (16 bytes of SHA-256
//! over the ride id, lowercase hex); the vehicle's token names a vehicle tag behind a `v`. Every id placed
//! in a key is 1-128 characters of `[A-Za-z0-9_-]`, so no peer can widen a key by choosing its id.

use sha2::{Digest, Sha256};

use crate::grant_id::GrantId;

/// Prefix of every key of a ride.
pub const PREFIX: &str = "rendezvous/v1/ride";
/// Hex characters of a ride or vehicle tag.
pub const TAG_HEX_CHARS: usize = 32;

/// An id that cannot be placed in a key expression.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct InvalidKeyId(pub String);

impl std::fmt::Display for InvalidKeyId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for InvalidKeyId {}

/// `value` if it is 1-128 characters of `[A-Za-z0-9_-]`; `what` names it in the error.
pub fn check_id<'a>(value: &'a str, what: &str) -> Result<&'a str, InvalidKeyId> {
    let safe = |c: u8| c.is_ascii_alphanumeric() || c == b'_' || c == b'-';
    if (1..=128).contains(&value.len()) && value.bytes().all(safe) {
        Ok(value)
    } else {
        Err(InvalidKeyId(format!("{what} {value:?} is not 1-128 characters of [A-Za-z0-9_-]")))
    }
}

fn tag(label: &[u8], parts: &[&str]) -> String {
    let mut digest = Sha256::new();
    digest.update(label);
    for part in parts {
        digest.update((part.len() as u32).to_le_bytes());
        digest.update(part.as_bytes());
    }
    crate::hex::encode(&digest.finalize()[..TAG_HEX_CHARS / 2])
}

/// 32 hex characters of SHA-256(`"rendezvous/v1/ride-tag"` || u32 LE len || ride id).
pub fn ride_tag(ride_id: &str) -> Result<String, InvalidKeyId> {
    Ok(tag(b"rendezvous/v1/ride-tag", &[check_id(ride_id, "ride id")?]))
}

/// The key chunk of a vehicle's liveliness token on one ride (unlinkable across rides).
pub fn vehicle_tag(ride_id: &str, vehicle_id: &str) -> Result<String, InvalidKeyId> {
    Ok(tag(b"rendezvous/v1/vehicle-tag", &[check_id(ride_id, "ride id")?, check_id(vehicle_id, "vehicle id")?]))
}

/// The kinds of key under a ride.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum KeyKind {
    /// The sealed grant and its revocation (put, and a queryable).
    Grant,
    /// Sealed IMU batches (put, and the 10 s history queryable).
    Imu,
    /// Sealed signed match results, vehicle -> phone.
    Match,
    /// Sealed signed show requests, vehicle -> phone.
    Show,
    /// The phone's queryable answering sealed clock probes.
    Clock,
    /// Liveliness tokens.
    Alive,
}

impl KeyKind {
    fn chunk(self) -> &'static str {
        match self {
            KeyKind::Grant => "grant",
            KeyKind::Imu => "imu",
            KeyKind::Match => "match",
            KeyKind::Show => "show",
            KeyKind::Clock => "clock",
            KeyKind::Alive => "alive",
        }
    }
}

/// `rendezvous/v1/ride/{ride_tag}/{kind}/{grant_id}`: where one grant's messages of `kind` travel
/// (`Alive` gives the phone's liveliness token).
pub fn grant_key(kind: KeyKind, ride_id: &str, grant_id: &GrantId) -> Result<String, InvalidKeyId> {
    Ok(format!("{PREFIX}/{}/{}/{}", ride_tag(ride_id)?, kind.chunk(), grant_id.hex()))
}

/// The vehicle's liveliness token on a ride: `.../alive/v{vehicle_tag}`.
pub fn vehicle_alive_key(ride_id: &str, vehicle_id: &str) -> Result<String, InvalidKeyId> {
    Ok(format!("{PREFIX}/{}/alive/v{}", ride_tag(ride_id)?, vehicle_tag(ride_id, vehicle_id)?))
}
