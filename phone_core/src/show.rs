//! Show requests on the phone (`shared_proto.show`, `phone_sdk.show`): the vehicle asks the rider to move the
//! phone to a beat, so that it can tell a still rider from other still people (docs/protocol.md, "Show requests").
//!
//! [`ShowRequestGate`] is the phone's whole check of what arrives on `show/{grant_id}`: a request is prompted only
//! if it opens under the grant's key and the grant's vehicle signed it (`forged`), is well formed (`malformed`),
//! names this ride, vehicle and grant (`other_ride`), carries an unseen nonce and a sequence above the last
//! accepted (`replayed`), its deadline has not passed (`stale`), its first beat is at most `MAX_SHOW_LEAD_NS`
//! ahead (`too_early`), both on the phone's clock with the clock tolerance, and the rider was not prompted in
//! the last `min_interval_ns` (`too_frequent`).

use std::collections::VecDeque;

use ed25519_dalek::{Signature, Verifier, VerifyingKey};
use prost::Message;

use crate::consent::Grant;
use crate::contract::{
    signing_input, SealKind, CLOCK_TOLERANCE_NS, GRANT_ID_BYTES, MAX_MESSAGE_BYTES, MAX_SHOW_BEATS, MAX_SHOW_LEAD_NS,
    MAX_SHOW_SPAN_MS, MAX_SHOW_WINDOW_NS, SHOW_CONTEXT, SHOW_NONCE_BYTES,
};
use crate::proto::{GestureKind, ShowRequest, SignedShowRequest};
use crate::sealing::open_sealed;

/// ns: the rider is prompted at most once in this long (10 s), whatever the vehicle asks.
pub const DEFAULT_MIN_PROMPT_INTERVAL_NS: i64 = 10_000_000_000;
/// Nonces remembered per grant (older ones also fail the sequence check).
pub const SEEN_NONCES: usize = 256;

/// Why a show request was not prompted; `as_str` is the name counted as `show_<reason>`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ShowRejection {
    Forged,
    Malformed,
    OtherRide,
    Replayed,
    Stale,
    TooEarly,
    TooFrequent,
    Revoked,
}

impl ShowRejection {
    pub fn as_str(self) -> &'static str {
        match self {
            ShowRejection::Forged => "forged",
            ShowRejection::Malformed => "malformed",
            ShowRejection::OtherRide => "other_ride",
            ShowRejection::Replayed => "replayed",
            ShowRejection::Stale => "stale",
            ShowRejection::TooEarly => "too_early",
            ShowRejection::TooFrequent => "too_frequent",
            ShowRejection::Revoked => "revoked",
        }
    }
}

impl std::fmt::Display for ShowRejection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::error::Error for ShowRejection {}

/// `Ok` if a request is well formed: 16-byte grant id and nonce; a known gesture of 1 to `MAX_SHOW_BEATS`
/// beats, the first at 0 ms, strictly increasing, the last at most `MAX_SHOW_SPAN_MS`; a deadline after the
/// last beat and at most `MAX_SHOW_WINDOW_NS` after the start.
pub fn check_show_request(request: &ShowRequest) -> Result<(), ShowRejection> {
    let gesture = request.gesture.as_ref().ok_or(ShowRejection::Malformed)?;
    let known = matches!(GestureKind::try_from(gesture.kind), Ok(GestureKind::Raise | GestureKind::Shake));
    let beats = &gesture.beat_offsets_ms;
    let well_formed = request.grant_id.len() == GRANT_ID_BYTES
        && request.nonce.len() == SHOW_NONCE_BYTES
        && known
        && (1..=MAX_SHOW_BEATS).contains(&beats.len())
        && beats[0] == 0
        && beats.windows(2).all(|pair| pair[1] > pair[0])
        && i64::from(*beats.last().expect("at least one beat")) <= MAX_SHOW_SPAN_MS;
    if !well_formed {
        return Err(ShowRejection::Malformed);
    }
    let last_beat_utc_ns = request.start_utc_ns.saturating_add(i64::from(*beats.last().expect("checked")) * 1_000_000);
    if last_beat_utc_ns < request.deadline_utc_ns
        && request.deadline_utc_ns <= request.start_utc_ns.saturating_add(MAX_SHOW_WINDOW_NS)
    {
        Ok(())
    } else {
        Err(ShowRejection::Malformed)
    }
}

/// The ShowRequest sealed in `payload` if it opens under the grant's key, the grant's vehicle signed it
/// (`Forged` otherwise) and it is well formed (`Malformed` otherwise).
pub fn open_show_request(grant: &Grant, payload: &[u8]) -> Result<ShowRequest, ShowRejection> {
    if payload.len() > MAX_MESSAGE_BYTES {
        return Err(ShowRejection::Malformed);
    }
    let signed_bytes =
        open_sealed(SealKind::Show, &grant.batch_key, &grant.ride_id, grant.grant_id.as_bytes(), payload)
            .map_err(|_| ShowRejection::Forged)?;
    let signed = SignedShowRequest::decode(signed_bytes.as_slice()).map_err(|_| ShowRejection::Malformed)?;
    let key: [u8; 32] = grant.vehicle.signing_key_ed25519.as_slice().try_into().map_err(|_| ShowRejection::Forged)?;
    let signature = Signature::from_slice(&signed.signature).map_err(|_| ShowRejection::Forged)?;
    VerifyingKey::from_bytes(&key)
        .and_then(|key| key.verify(&signing_input(SHOW_CONTEXT, &signed.request), &signature))
        .map_err(|_| ShowRejection::Forged)?;
    let request = ShowRequest::decode(signed.request.as_slice()).map_err(|_| ShowRejection::Malformed)?;
    check_show_request(&request)?;
    Ok(request)
}

/// What the app shows: the gesture and its beats on the phone's UTC clock.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ShowPrompt {
    /// `rendezvous.v1.GestureKind`: raise or shake the phone on each beat.
    pub gesture: GestureKind,
    /// The beats in ms after `start_utc_ns` (the first is 0).
    pub beat_offsets_ms: Vec<u32>,
    /// The first beat and the deadline, UTC ns.
    pub start_utc_ns: i64,
    pub deadline_utc_ns: i64,
    /// The request's 16 fresh bytes (prompted once per nonce) and its sequence.
    pub nonce: Vec<u8>,
    pub sequence: u64,
    /// When the core handed the prompt to the app, UTC ns.
    pub shown_utc_ns: i64,
}

impl ShowPrompt {
    /// What the app tells the rider for this gesture (`phone_sdk.show.PROMPT_TEXT`, word for word).
    pub fn text(&self) -> &'static str {
        match self.gesture {
            GestureKind::Shake => "Raise your phone and shake it to the beat",
            // Raise: the only other gesture a prompt can carry (check_show_request).
            _ => "Raise your phone and move it to the beat",
        }
    }

    /// The beats as UTC ns.
    pub fn beat_utc_ns(&self) -> Vec<i64> {
        self.beat_offsets_ms.iter().map(|&beat| self.start_utc_ns + i64::from(beat) * 1_000_000).collect()
    }
}

/// The gate of one grant's show requests.
#[derive(Debug, Clone)]
pub struct ShowRequestGate {
    pub grant: Grant,
    /// ns between two prompts at least.
    pub min_interval_ns: i64,
    pub clock_tolerance_ns: i64,
    pub last_sequence: Option<u64>,
    pub last_prompt_utc_ns: Option<i64>,
    nonces: VecDeque<Vec<u8>>,
}

impl ShowRequestGate {
    pub fn new(grant: Grant, min_interval_ns: i64) -> ShowRequestGate {
        ShowRequestGate {
            grant,
            min_interval_ns,
            clock_tolerance_ns: CLOCK_TOLERANCE_NS,
            last_sequence: None,
            last_prompt_utc_ns: None,
            nonces: VecDeque::with_capacity(SEEN_NONCES),
        }
    }

    /// The prompt of `payload`, shown at `now_utc_ns`, or why not. A request that passes the replay check is
    /// remembered even when a later check refuses it, so it can never be prompted afterwards.
    pub fn accept(&mut self, payload: &[u8], now_utc_ns: i64) -> Result<ShowPrompt, ShowRejection> {
        let request = open_show_request(&self.grant, payload)?;
        let grant = &self.grant;
        if request.ride_id != grant.ride_id
            || request.vehicle_id != grant.vehicle.vehicle_id
            || request.grant_id != grant.grant_id.as_bytes()
        {
            return Err(ShowRejection::OtherRide);
        }
        if self.nonces.contains(&request.nonce) || self.last_sequence.is_some_and(|last| request.sequence <= last) {
            return Err(ShowRejection::Replayed);
        }
        if self.nonces.len() == SEEN_NONCES {
            self.nonces.pop_front();
        }
        self.nonces.push_back(request.nonce.clone());
        self.last_sequence = Some(request.sequence);
        let tolerance = self.clock_tolerance_ns;
        if now_utc_ns > request.deadline_utc_ns.saturating_add(tolerance) {
            return Err(ShowRejection::Stale);
        }
        if request.start_utc_ns > now_utc_ns.saturating_add(MAX_SHOW_LEAD_NS + tolerance) {
            return Err(ShowRejection::TooEarly);
        }
        if self.last_prompt_utc_ns.is_some_and(|last| now_utc_ns - last < self.min_interval_ns) {
            return Err(ShowRejection::TooFrequent);
        }
        self.last_prompt_utc_ns = Some(now_utc_ns);
        let gesture = request.gesture.expect("checked well formed");
        Ok(ShowPrompt {
            gesture: GestureKind::try_from(gesture.kind).expect("checked well formed"),
            beat_offsets_ms: gesture.beat_offsets_ms,
            start_utc_ns: request.start_utc_ns,
            deadline_utc_ns: request.deadline_utc_ns,
            nonce: request.nonce,
            sequence: request.sequence,
            shown_utc_ns: now_utc_ns,
        })
    }
}
