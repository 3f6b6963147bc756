//! Text forms handed to the rider's app: `rdzv-vehicle-v1:` (a vehicle's public identity,
//! `shared_proto.identity`) and `rdzv-ticket-v1:` (the booking's ride ticket, `shared_proto.booking`),
//! each unpadded base64url of the serialised message.

use base64::engine::general_purpose::URL_SAFE_NO_PAD;
use base64::Engine;
use prost::Message;

use crate::contract::{ED25519_KEY_BYTES, X25519_KEY_BYTES};
use crate::keys::check_id;
use crate::proto::{SignedRideTicket, VehiclePublicKey};

pub const VEHICLE_KEY_PREFIX: &str = "rdzv-vehicle-v1:";
pub const TICKET_PREFIX: &str = "rdzv-ticket-v1:";
const MAX_VEHICLE_TEXT_CHARS: usize = 512;
const MAX_TICKET_TEXT_CHARS: usize = 2048;

/// Text that is not the form it claims to be.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TextFormError(pub String);

impl std::fmt::Display for TextFormError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for TextFormError {}

fn body(text: &str, prefix: &str, max_chars: usize) -> Result<Vec<u8>, TextFormError> {
    let rest = text
        .strip_prefix(prefix)
        .filter(|_| text.len() <= max_chars)
        .ok_or_else(|| TextFormError(format!("expected text starting with {prefix:?}")))?;
    // The Python readers accept trailing "=" padding too (they re-pad before decoding).
    URL_SAFE_NO_PAD
        .decode(rest.trim().trim_end_matches('='))
        .map_err(|error| TextFormError(format!("not base64url: {error}")))
}

/// A vehicle's public identity from `rdzv-vehicle-v1:...`: a key-safe id and two 32-byte keys.
pub fn vehicle_key_from_text(text: &str) -> Result<VehiclePublicKey, TextFormError> {
    let raw = body(text, VEHICLE_KEY_PREFIX, MAX_VEHICLE_TEXT_CHARS)?;
    let key = VehiclePublicKey::decode(raw.as_slice())
        .map_err(|error| TextFormError(format!("not a VehiclePublicKey: {error}")))?;
    check_vehicle_key(&key)?;
    Ok(key)
}

/// `Ok` if the key's id is key-safe and both public keys are valid points of their curves.
pub fn check_vehicle_key(key: &VehiclePublicKey) -> Result<(), TextFormError> {
    check_id(&key.vehicle_id, "vehicle id").map_err(|error| TextFormError(error.0))?;
    if key.encryption_key_x25519.len() != X25519_KEY_BYTES {
        return Err(TextFormError("encryption key is not 32 bytes".into()));
    }
    let signing: [u8; ED25519_KEY_BYTES] = key
        .signing_key_ed25519
        .as_slice()
        .try_into()
        .map_err(|_| TextFormError("signing key is not 32 bytes".into()))?;
    ed25519_dalek::VerifyingKey::from_bytes(&signing)
        .map_err(|error| TextFormError(format!("signing key is not an Ed25519 point: {error}")))?;
    Ok(())
}

/// The booking's SignedRideTicket from `rdzv-ticket-v1:...` (body and signature both present).
pub fn ticket_from_text(text: &str) -> Result<SignedRideTicket, TextFormError> {
    let raw = body(text, TICKET_PREFIX, MAX_TICKET_TEXT_CHARS)?;
    if raw.is_empty() {
        return Err(TextFormError("empty ticket".into()));
    }
    let ticket = SignedRideTicket::decode(raw.as_slice())
        .map_err(|error| TextFormError(format!("not a SignedRideTicket: {error}")))?;
    if ticket.ticket.is_empty() || ticket.signature.is_empty() {
        return Err(TextFormError("a ticket needs its body and its signature".into()));
    }
    Ok(ticket)
}

/// The bytes of unpadded base64url text, as key files hold raw keys (trailing `=` tolerated).
pub fn unb64(text: &str) -> Result<Vec<u8>, TextFormError> {
    URL_SAFE_NO_PAD
        .decode(text.trim().trim_end_matches('='))
        .map_err(|error| TextFormError(format!("not base64url: {error}")))
}
