//! Selective consent exactly as docs/protocol.md fixes it (`phone_sdk.consent`): ride keys, grants and
//! revocations. Pure functions over keys and messages (no Zenoh).
//!
//! The rider's ride key (Ed25519, fresh for every ride) signs a grant for one ride, one vehicle, a set of
//! fields and a few minutes; the grant carries the booking's ticket for that key and a fresh 32-byte batch
//! key, and travels only sealed to the vehicle (HPKE).

use ed25519_dalek::{Signer, SigningKey};
use prost::Message;

use crate::contract::{
    signing_input, SealKind, BATCH_KEY_BYTES, ED25519_KEY_BYTES, GRANT_CONTEXT, GRANT_ID_BYTES, MAX_GRANT_VALIDITY_NS,
    REVOCATION_CONTEXT,
};
use crate::fields::Fields;
use crate::grant_id::GrantId;
use crate::keys::check_id;
use crate::proto::{
    consent_message, ConsentGrant, ConsentMessage, Purpose, Revocation, RideTicket, SignedGrant, SignedRevocation,
    SignedRideTicket, VehiclePublicKey,
};
use crate::random::random_bytes;
use crate::sealing::{seal, seal_grant, BatchKey, SealError};
use crate::text::check_vehicle_key;

/// A grant cannot be made as asked.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConsentError(pub String);

impl std::fmt::Display for ConsentError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ConsentError {}

impl From<SealError> for ConsentError {
    fn from(error: SealError) -> ConsentError {
        ConsentError(error.0)
    }
}

/// The rider's Ed25519 ride key: a fresh one every ride; the booking signs a ticket for its public half.
#[derive(Clone)]
pub struct DeviceKey(SigningKey);

impl DeviceKey {
    /// A fresh random ride key.
    pub fn generate() -> DeviceKey {
        DeviceKey(SigningKey::from_bytes(&random_bytes()))
    }

    /// The key of its 32 raw private bytes (an RFC 8032 seed).
    pub fn from_private_bytes(raw: &[u8]) -> Result<DeviceKey, ConsentError> {
        let seed: [u8; ED25519_KEY_BYTES] =
            raw.try_into().map_err(|_| ConsentError("a device key is 32 raw Ed25519 private bytes".into()))?;
        Ok(DeviceKey(SigningKey::from_bytes(&seed)))
    }

    /// The 32 raw private bytes (secret).
    pub fn private_bytes(&self) -> [u8; ED25519_KEY_BYTES] {
        self.0.to_bytes()
    }

    /// The 32-byte public key.
    pub fn public_bytes(&self) -> [u8; ED25519_KEY_BYTES] {
        self.0.verifying_key().to_bytes()
    }

    /// Ed25519 over `signing_input(context, message)` (deterministic).
    pub fn sign(&self, context: &[u8], message: &[u8]) -> Vec<u8> {
        self.0.sign(&signing_input(context, message)).to_bytes().to_vec()
    }
}

impl std::fmt::Debug for DeviceKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "DeviceKey(public={})", crate::hex::encode(&self.public_bytes()))
    }
}

/// The phone's own sanity check of a ticket: it names this ride key, ride and vehicle (the vehicle verifies
/// its signature).
pub fn check_ticket(
    ticket: &SignedRideTicket,
    rider_key: &[u8],
    ride_id: &str,
    vehicle_id: &str,
) -> Result<RideTicket, ConsentError> {
    let body = RideTicket::decode(ticket.ticket.as_slice())
        .map_err(|error| ConsentError(format!("ride ticket holds no RideTicket: {error}")))?;
    if body.rider_public_key_ed25519 != rider_key {
        return Err(ConsentError(
            "the ride ticket is for another ride key: sign the grant with the key the booking vouched for".into(),
        ));
    }
    if body.ride_id != ride_id || body.vehicle_id != vehicle_id {
        return Err(ConsentError("the ride ticket is for another ride or vehicle".into()));
    }
    Ok(body)
}

/// A signed grant and the secrets the phone keeps for it.
#[derive(Clone)]
pub struct Grant {
    pub ride_id: String,
    pub grant_id: GrantId,
    /// The one vehicle allowed to read the stream.
    pub vehicle: VehiclePublicKey,
    pub fields: Fields,
    /// Validity, UTC ns.
    pub not_before_utc_ns: i64,
    pub not_after_utc_ns: i64,
    /// The SignedGrant (it travels only sealed to the vehicle).
    pub signed_grant: SignedGrant,
    /// The grant's ChaCha20-Poly1305 key (secret).
    pub batch_key: BatchKey,
}

impl std::fmt::Debug for Grant {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Grant")
            .field("ride_id", &self.ride_id)
            .field("grant_id", &self.grant_id)
            .field("vehicle_id", &self.vehicle.vehicle_id)
            .field("not_before_utc_ns", &self.not_before_utc_ns)
            .field("not_after_utc_ns", &self.not_after_utc_ns)
            .finish_non_exhaustive()
    }
}

impl Grant {
    /// The ConsentMessage bytes published on `grant/{grant_id}`: the SignedGrant sealed to the vehicle.
    pub fn consent_message(&self) -> Result<Vec<u8>, SealError> {
        let sealed = seal_grant(
            &self.signed_grant.encode_to_vec(),
            &self.vehicle.encryption_key_x25519,
            &self.ride_id,
            self.grant_id.as_bytes(),
        )?;
        Ok(ConsentMessage { body: Some(consent_message::Body::SealedGrant(sealed)) }.encode_to_vec())
    }
}

/// What a grant says, every value fixed: [`sign_grant`] turns it into the signed message deterministically.
#[derive(Clone, Debug)]
pub struct GrantContent {
    pub ride_id: String,
    pub grant_id: GrantId,
    pub vehicle: VehiclePublicKey,
    pub fields: Fields,
    /// UTC ns.
    pub not_before_utc_ns: i64,
    pub not_after_utc_ns: i64,
    pub issued_utc_ns: i64,
    pub batch_key: BatchKey,
    pub ticket: SignedRideTicket,
}

/// The ConsentGrant of `content` signed by `device_key` (the rider key it names).
pub fn sign_grant(device_key: &DeviceKey, content: GrantContent) -> Grant {
    let message = ConsentGrant {
        ride_id: content.ride_id.clone(),
        grant_id: content.grant_id.as_bytes().to_vec(),
        rider_public_key_ed25519: device_key.public_bytes().to_vec(),
        vehicle: Some(content.vehicle.clone()),
        fields: content.fields.to_wire(),
        not_before_utc_ns: content.not_before_utc_ns,
        not_after_utc_ns: content.not_after_utc_ns,
        purpose: Purpose::Rendezvous as i32,
        issued_utc_ns: content.issued_utc_ns,
        batch_key: content.batch_key.to_vec(),
        ticket: Some(content.ticket),
    }
    .encode_to_vec();
    let signature = device_key.sign(GRANT_CONTEXT, &message);
    Grant {
        ride_id: content.ride_id,
        grant_id: content.grant_id,
        vehicle: content.vehicle,
        fields: content.fields,
        not_before_utc_ns: content.not_before_utc_ns,
        not_after_utc_ns: content.not_after_utc_ns,
        signed_grant: SignedGrant { grant: message, signature },
        batch_key: content.batch_key,
    }
}

/// Make and sign a grant for one ride and one vehicle, valid from `now_utc_ns` for `validity_ns` (at most
/// [`MAX_GRANT_VALIDITY_NS`], and never past the ticket), with a fresh grant id and batch key.
pub fn create_grant(
    device_key: &DeviceKey,
    ride_id: &str,
    vehicle: &VehiclePublicKey,
    ticket: &SignedRideTicket,
    fields: Fields,
    validity_ns: i64,
    now_utc_ns: i64,
) -> Result<Grant, ConsentError> {
    check_id(ride_id, "ride id").map_err(|error| ConsentError(error.0))?;
    check_vehicle_key(vehicle).map_err(|error| ConsentError(error.0))?;
    let ticket_body = check_ticket(ticket, &device_key.public_bytes(), ride_id, &vehicle.vehicle_id)?;
    if !(0 < validity_ns && validity_ns <= MAX_GRANT_VALIDITY_NS) {
        return Err(ConsentError(format!("validity of {validity_ns} ns outside (0, {MAX_GRANT_VALIDITY_NS}] ns")));
    }
    // A grant never outlives the booking's ticket: the vehicle would refuse it.
    let not_after = (now_utc_ns + validity_ns).min(ticket_body.not_after_utc_ns);
    if not_after <= now_utc_ns {
        return Err(ConsentError("the ride ticket has expired: ask the booking for a new one".into()));
    }
    let batch_key: [u8; BATCH_KEY_BYTES] = random_bytes();
    Ok(sign_grant(
        device_key,
        GrantContent {
            ride_id: ride_id.to_owned(),
            grant_id: GrantId::generate(),
            vehicle: vehicle.clone(),
            fields,
            not_before_utc_ns: now_utc_ns,
            not_after_utc_ns: not_after,
            issued_utc_ns: now_utc_ns,
            batch_key,
            ticket: ticket.clone(),
        },
    ))
}

/// The SignedRevocation of a grant (ride, grant id, time of revocation, UTC ns), signed by `device_key`.
pub fn sign_revocation(
    device_key: &DeviceKey,
    ride_id: &str,
    grant_id: &[u8; GRANT_ID_BYTES],
    revoked_utc_ns: i64,
) -> SignedRevocation {
    let revocation =
        Revocation { ride_id: ride_id.to_owned(), grant_id: grant_id.to_vec(), revoked_utc_ns }.encode_to_vec();
    let signature = device_key.sign(REVOCATION_CONTEXT, &revocation);
    SignedRevocation { revocation, signature }
}

/// The ConsentMessage bytes that withdraw `grant` (signed by the key that signed it, sealed under its batch key).
pub fn create_revocation(device_key: &DeviceKey, grant: &Grant, now_utc_ns: i64) -> Result<Vec<u8>, ConsentError> {
    let signer = ConsentGrant::decode(grant.signed_grant.grant.as_slice())
        .map_err(|error| ConsentError(format!("the grant does not decode: {error}")))?
        .rider_public_key_ed25519;
    if signer != device_key.public_bytes() {
        return Err(ConsentError("only the device key that signed a grant can revoke it".into()));
    }
    let signed = sign_revocation(device_key, &grant.ride_id, grant.grant_id.as_bytes(), now_utc_ns).encode_to_vec();
    let sealed = seal(SealKind::Revocation, &grant.batch_key, &grant.ride_id, grant.grant_id.as_bytes(), &signed);
    Ok(ConsentMessage { body: Some(consent_message::Body::SealedRevocation(sealed)) }.encode_to_vec())
}
