//! The phone's answer to the vehicle's clock probes (`phone_sdk.consent.answer_clock_probe`): a sealed
//! ClockProbe in (kind `SEAL_CLOCK_PROBE`), a sealed ClockReply out (kind `SEAL_CLOCK_REPLY`) with t2 and t3
//! on the phone's UTC clock and the probe's id, t1 and challenge echoed.

use prost::Message;

use crate::consent::Grant;
use crate::contract::{SealKind, CHALLENGE_BYTES};
use crate::proto::{ClockProbe, ClockReply};
use crate::sealing::{open_sealed, seal};

/// A payload that is not a well-formed probe sealed under the grant's key.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ClockProbeError(pub String);

impl std::fmt::Display for ClockProbeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ClockProbeError {}

/// The ClockReply to a sealed probe `payload`, unsealed (t2 = `receive_utc_ns`, t3 = `send_utc_ns`, UTC ns).
pub fn clock_reply(
    grant: &Grant,
    payload: &[u8],
    receive_utc_ns: i64,
    send_utc_ns: i64,
) -> Result<ClockReply, ClockProbeError> {
    let plaintext =
        open_sealed(SealKind::ClockProbe, &grant.batch_key, &grant.ride_id, grant.grant_id.as_bytes(), payload)
            .map_err(|error| ClockProbeError(format!("not a clock probe of this grant's vehicle: {error}")))?;
    let probe = ClockProbe::decode(plaintext.as_slice())
        .map_err(|error| ClockProbeError(format!("not a clock probe of this grant's vehicle: {error}")))?;
    if probe.challenge.len() != CHALLENGE_BYTES {
        return Err(ClockProbeError("clock probe without a 16-byte challenge".into()));
    }
    Ok(ClockReply {
        probe_id: probe.probe_id,
        vehicle_send_utc_ns: probe.vehicle_send_utc_ns,
        phone_receive_utc_ns: receive_utc_ns,
        phone_send_utc_ns: send_utc_ns,
        challenge: probe.challenge,
    })
}

/// [`clock_reply`] sealed: the bytes the phone's queryable replies with.
pub fn answer_clock_probe(
    grant: &Grant,
    payload: &[u8],
    receive_utc_ns: i64,
    send_utc_ns: i64,
) -> Result<Vec<u8>, ClockProbeError> {
    let reply = clock_reply(grant, payload, receive_utc_ns, send_utc_ns)?.encode_to_vec();
    Ok(seal(SealKind::ClockReply, &grant.batch_key, &grant.ride_id, grant.grant_id.as_bytes(), &reply).encode_to_vec())
}
