//! The phone's check of what arrives on `match/{grant_id}` (`phone_sdk.consent.MatchResultGate`): a result
//! is delivered only if it opens under the grant's key, the granted vehicle signed it, it names this ride,
//! vehicle and grant, its window ends within the grant's validity (± the clock tolerance), and its sequence
//! is above the last one delivered, so a replayed or reordered old result is dropped as `stale`.

use ed25519_dalek::{Signature, Verifier, VerifyingKey};
use prost::Message;

use crate::consent::Grant;
use crate::contract::{signing_input, SealKind, CLOCK_TOLERANCE_NS, MATCH_CONTEXT};
use crate::proto::{MatchResult, SignedMatchResult};
use crate::sealing::open_sealed;

/// Why a result was refused; `as_str` is the stable name counted as `match_<reason>`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum MatchRejection {
    Unsealed,
    Malformed,
    BadSignature,
    OtherRideOrVehicle,
    OtherGrant,
    OutsideGrant,
    Stale,
}

impl MatchRejection {
    pub fn as_str(self) -> &'static str {
        match self {
            MatchRejection::Unsealed => "unsealed",
            MatchRejection::Malformed => "malformed",
            MatchRejection::BadSignature => "bad_signature",
            MatchRejection::OtherRideOrVehicle => "other_ride_or_vehicle",
            MatchRejection::OtherGrant => "other_grant",
            MatchRejection::OutsideGrant => "outside_grant",
            MatchRejection::Stale => "stale",
        }
    }
}

impl std::fmt::Display for MatchRejection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::error::Error for MatchRejection {}

/// The gate of one grant's results.
#[derive(Debug, Clone)]
pub struct MatchResultGate {
    pub grant: Grant,
    /// ns of slack on the grant's validity (the clocks of phone and vehicle differ a little).
    pub clock_tolerance_ns: i64,
    /// The sequence of the last result delivered.
    pub last_sequence: Option<u64>,
    vehicle_key: Option<VerifyingKey>,
}

impl MatchResultGate {
    pub fn new(grant: Grant) -> MatchResultGate {
        let vehicle_key = grant
            .vehicle
            .signing_key_ed25519
            .as_slice()
            .try_into()
            .ok()
            .and_then(|raw: [u8; 32]| VerifyingKey::from_bytes(&raw).ok());
        MatchResultGate { grant, clock_tolerance_ns: CLOCK_TOLERANCE_NS, last_sequence: None, vehicle_key }
    }

    /// The MatchResult of a sealed SignedMatchResult `payload`, or why it was refused.
    pub fn accept(&mut self, payload: &[u8]) -> Result<MatchResult, MatchRejection> {
        let grant = &self.grant;
        let signed_bytes =
            open_sealed(SealKind::Match, &grant.batch_key, &grant.ride_id, grant.grant_id.as_bytes(), payload)
                .map_err(|_| MatchRejection::Unsealed)?;
        let signed = SignedMatchResult::decode(signed_bytes.as_slice()).map_err(|_| MatchRejection::Malformed)?;
        let signature = Signature::from_slice(&signed.signature).map_err(|_| MatchRejection::BadSignature)?;
        self.vehicle_key
            .ok_or(MatchRejection::BadSignature)?
            .verify(&signing_input(MATCH_CONTEXT, &signed.result), &signature)
            .map_err(|_| MatchRejection::BadSignature)?;
        let result = MatchResult::decode(signed.result.as_slice()).map_err(|_| MatchRejection::Malformed)?;
        if result.ride_id != grant.ride_id || result.vehicle_id != grant.vehicle.vehicle_id {
            return Err(MatchRejection::OtherRideOrVehicle);
        }
        if result.grant_id != grant.grant_id.as_bytes() {
            return Err(MatchRejection::OtherGrant);
        }
        let tolerance = self.clock_tolerance_ns;
        if !(grant.not_before_utc_ns - tolerance <= result.window_end_utc_ns
            && result.window_end_utc_ns <= grant.not_after_utc_ns + tolerance)
        {
            return Err(MatchRejection::OutsideGrant);
        }
        if self.last_sequence.is_some_and(|last| result.sequence <= last) {
            return Err(MatchRejection::Stale);
        }
        self.last_sequence = Some(result.sequence);
        Ok(result)
    }
}
