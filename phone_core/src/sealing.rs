//! Sealing and opening the protocol's encrypted messages (`shared_proto.sealing`), byte for byte as the
//! Python does:
//!
//! - a SignedGrant is sealed to its vehicle with HPKE (RFC 9180: DHKEM(X25519, HKDF-SHA256), HKDF-SHA256,
//!   ChaCha20-Poly1305, single-shot base mode, `info` = [`grant_seal_info`], empty associated data), as
//!   `enc (32 bytes) || ciphertext`;
//! - an ImuBatch travels as a `SealedBatch`: padded to one of [`PADDED_BATCH_BYTES`], ChaCha20-Poly1305 under
//!   the grant's 32-byte batch key with a random 12-byte nonce, associated data [`batch_associated_data`];
//! - everything else of a grant travels as a `Sealed` under the batch key, associated data
//!   [`sealed_associated_data`] naming the kind.

use chacha20poly1305::aead::{Aead, KeyInit, Payload};
use chacha20poly1305::{ChaCha20Poly1305, Key, Nonce};
use hpke::aead::ChaCha20Poly1305 as HpkeChaCha;
use hpke::kdf::HkdfSha256;
use hpke::kem::X25519HkdfSha256;
use hpke::{Deserializable, Kem, OpModeR, OpModeS, Serializable};
use prost::Message;

use crate::contract::{
    batch_associated_data, grant_seal_info, sealed_associated_data, SealKind, BATCH_KEY_BYTES, GRANT_ID_BYTES,
    MAX_MESSAGE_BYTES, NONCE_BYTES, PADDED_BATCH_BYTES, TAG_BYTES, X25519_KEY_BYTES,
};
use crate::proto::{ImuBatch, Sealed, SealedBatch};
use crate::random::{os_rng, random_bytes};

/// A sealed message is malformed, or does not open under this key, ride, grant and kind.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SealError(pub String);

impl std::fmt::Display for SealError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for SealError {}

/// A grant's 32-byte ChaCha20-Poly1305 key.
pub type BatchKey = [u8; BATCH_KEY_BYTES];

/// The length of HPKE's encapsulated key (X25519: 32 bytes) in front of a sealed grant.
const HPKE_ENC_BYTES: usize = X25519_KEY_BYTES;

/// `enc || ciphertext` of a serialised SignedGrant, readable only by the vehicle holding the private half
/// of `vehicle_encryption_key_x25519` (32 bytes).
pub fn seal_grant(
    signed_grant: &[u8],
    vehicle_encryption_key_x25519: &[u8],
    ride_id: &str,
    grant_id: &[u8],
) -> Result<Vec<u8>, SealError> {
    let recipient = <X25519HkdfSha256 as Kem>::PublicKey::from_bytes(vehicle_encryption_key_x25519)
        .map_err(|error| SealError(format!("not an X25519 public key: {error}")))?;
    let info = grant_seal_info(ride_id, grant_id);
    let (encapsulated, ciphertext) = hpke::single_shot_seal::<HpkeChaCha, HkdfSha256, X25519HkdfSha256, _>(
        &OpModeS::Base,
        &recipient,
        &info,
        signed_grant,
        b"",
        &mut os_rng(),
    )
    .map_err(|error| SealError(format!("HPKE sealing failed: {error}")))?;
    let mut out = encapsulated.to_bytes().to_vec();
    out.extend_from_slice(&ciphertext);
    Ok(out)
}

/// The SignedGrant bytes of [`seal_grant`]'s output, with the vehicle's X25519 private key (32 bytes). The
/// phone never needs this; it is here so that the core's own tests (and a vehicle in Rust) can check seals.
pub fn open_grant(
    sealed: &[u8],
    vehicle_private_key_x25519: &[u8],
    ride_id: &str,
    grant_id: &[u8],
) -> Result<Vec<u8>, SealError> {
    let refused = || SealError("the sealed grant does not open with this vehicle's key for this ride and grant".into());
    if sealed.len() < HPKE_ENC_BYTES + TAG_BYTES {
        return Err(refused());
    }
    let private =
        <X25519HkdfSha256 as Kem>::PrivateKey::from_bytes(vehicle_private_key_x25519).map_err(|_| refused())?;
    let encapsulated =
        <X25519HkdfSha256 as Kem>::EncappedKey::from_bytes(&sealed[..HPKE_ENC_BYTES]).map_err(|_| refused())?;
    hpke::single_shot_open::<HpkeChaCha, HkdfSha256, X25519HkdfSha256>(
        &OpModeR::Base,
        &private,
        &encapsulated,
        &grant_seal_info(ride_id, grant_id),
        &sealed[HPKE_ENC_BYTES..],
        b"",
    )
    .map_err(|_| refused())
}

fn aead(key: &BatchKey) -> ChaCha20Poly1305 {
    ChaCha20Poly1305::new(Key::from_slice(key))
}

fn encrypt(key: &BatchKey, nonce: &[u8; NONCE_BYTES], plaintext: &[u8], associated: &[u8]) -> Vec<u8> {
    aead(key)
        .encrypt(Nonce::from_slice(nonce), Payload { msg: plaintext, aad: associated })
        .expect("ChaCha20-Poly1305 encrypts any message under 256 GiB")
}

/// A `Sealed` of `plaintext` under the grant's batch key, `kind` bound in, with a fresh random nonce.
pub fn seal(kind: SealKind, batch_key: &BatchKey, ride_id: &str, grant_id: &[u8], plaintext: &[u8]) -> Sealed {
    seal_with_nonce(kind, batch_key, ride_id, grant_id, plaintext, random_bytes())
}

/// [`seal`] with a given nonce (never reuse one under a key: for tests and vectors only).
pub fn seal_with_nonce(
    kind: SealKind,
    batch_key: &BatchKey,
    ride_id: &str,
    grant_id: &[u8],
    plaintext: &[u8],
    nonce: [u8; NONCE_BYTES],
) -> Sealed {
    let associated = sealed_associated_data(kind, ride_id, grant_id);
    Sealed { nonce: nonce.to_vec(), ciphertext: encrypt(batch_key, &nonce, plaintext, &associated) }
}

/// The plaintext of a `Sealed` message's bytes under this key, ride, grant and kind.
pub fn open_sealed(
    kind: SealKind,
    batch_key: &BatchKey,
    ride_id: &str,
    grant_id: &[u8],
    sealed: &[u8],
) -> Result<Vec<u8>, SealError> {
    if sealed.len() > MAX_MESSAGE_BYTES {
        return Err(SealError("sealed message larger than MAX_MESSAGE_BYTES".into()));
    }
    let sealed = Sealed::decode(sealed).map_err(|error| SealError(format!("not a Sealed message: {error}")))?;
    open_sealed_message(kind, batch_key, ride_id, grant_id, &sealed)
}

/// The plaintext of a parsed `Sealed` under this key, ride, grant and kind.
pub fn open_sealed_message(
    kind: SealKind,
    batch_key: &BatchKey,
    ride_id: &str,
    grant_id: &[u8],
    sealed: &Sealed,
) -> Result<Vec<u8>, SealError> {
    if sealed.nonce.len() != NONCE_BYTES || sealed.ciphertext.len() < TAG_BYTES {
        return Err(SealError("sealed message has a malformed nonce or ciphertext".into()));
    }
    let associated = sealed_associated_data(kind, ride_id, grant_id);
    aead(batch_key)
        .decrypt(Nonce::from_slice(&sealed.nonce), Payload { msg: &sealed.ciphertext, aad: &associated })
        .map_err(|_| SealError("sealed message does not authenticate under this key, ride, grant and kind".into()))
}

/// Length L ≥ 1 of a `padding` field that adds exactly `gap` bytes (1 tag byte + varint(L) + L), or None:
/// gaps of 1, 2 and 130 bytes have no such field (an empty bytes field is not serialised at all).
fn filler_bytes(gap: usize) -> Option<usize> {
    (1..=3).find_map(|varint_bytes: usize| {
        let length = gap.checked_sub(1 + varint_bytes).filter(|&length| length >= 1)?;
        let bits = usize::BITS - length.leading_zeros();
        ((bits as usize).div_ceil(7).max(1) == varint_bytes).then_some(length)
    })
}

/// `batch` serialised with zero `padding` to exactly one of [`PADDED_BATCH_BYTES`]: the smallest size it
/// lands on exactly, with a padding field or without one; a batch that lands on none (past the largest size,
/// or in one of the few holes) goes unpadded.
pub fn pad_batch(batch: &ImuBatch) -> Vec<u8> {
    let mut padded = ImuBatch { padding: Vec::new(), ..batch.clone() };
    let size = padded.encoded_len();
    for target in PADDED_BATCH_BYTES {
        if target == size {
            break;
        }
        if let Some(filler) = (target > size).then(|| filler_bytes(target - size)).flatten() {
            padded.padding = vec![0; filler];
            break;
        }
    }
    padded.encode_to_vec()
}

/// Seals the ImuBatches of one grant for its vehicle (a fresh random 12-byte nonce per batch).
#[derive(Clone)]
pub struct BatchSealer {
    ride_id: String,
    grant_id: [u8; GRANT_ID_BYTES],
    batch_key: BatchKey,
}

impl std::fmt::Debug for BatchSealer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // The batch key is a secret: never printed.
        f.debug_struct("BatchSealer").field("ride_id", &self.ride_id).finish_non_exhaustive()
    }
}

impl BatchSealer {
    pub fn new(batch_key: BatchKey, ride_id: &str, grant_id: [u8; GRANT_ID_BYTES]) -> BatchSealer {
        BatchSealer { ride_id: ride_id.to_owned(), grant_id, batch_key }
    }

    /// The SealedBatch of `batch`, padded; its `sequence` goes outside too, and into the associated data.
    pub fn seal(&self, batch: &ImuBatch) -> SealedBatch {
        self.seal_with_nonce(batch, random_bytes())
    }

    /// [`seal`](Self::seal) with a given nonce (never reuse one under a key: for tests only).
    pub fn seal_with_nonce(&self, batch: &ImuBatch, nonce: [u8; NONCE_BYTES]) -> SealedBatch {
        let associated = batch_associated_data(&self.ride_id, &self.grant_id, batch.sequence);
        SealedBatch {
            grant_id: self.grant_id.to_vec(),
            sequence: batch.sequence,
            nonce: nonce.to_vec(),
            ciphertext: encrypt(&self.batch_key, &nonce, &pad_batch(batch), &associated),
        }
    }
}

/// The inverse of [`BatchSealer::seal`] on a SealedBatch's bytes: decrypt, authenticate, check the inner sequence.
pub fn open_sealed_batch(sealed: &[u8], batch_key: &BatchKey, ride_id: &str) -> Result<ImuBatch, SealError> {
    if sealed.len() > MAX_MESSAGE_BYTES {
        return Err(SealError("sealed batch larger than MAX_MESSAGE_BYTES".into()));
    }
    let sealed = SealedBatch::decode(sealed).map_err(|error| SealError(format!("not a SealedBatch: {error}")))?;
    if sealed.nonce.len() != NONCE_BYTES || sealed.grant_id.len() != GRANT_ID_BYTES {
        return Err(SealError("sealed batch has a malformed nonce or grant id".into()));
    }
    let associated = batch_associated_data(ride_id, &sealed.grant_id, sealed.sequence);
    let plaintext = aead(batch_key)
        .decrypt(Nonce::from_slice(&sealed.nonce), Payload { msg: &sealed.ciphertext, aad: &associated })
        .map_err(|_| SealError("sealed batch does not authenticate under this key, ride and sequence".into()))?;
    let batch = ImuBatch::decode(plaintext.as_slice())
        .map_err(|error| SealError(format!("sealed batch holds no ImuBatch: {error}")))?;
    if batch.sequence != sealed.sequence {
        return Err(SealError("inner sequence differs from the outer one".into()));
    }
    Ok(batch)
}
