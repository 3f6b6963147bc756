//! `GrantId`: the 16 random bytes that name one grant (`shared_proto.grant_id`). On the wire it is 16
//! bytes in protobuf fields and 32 lowercase hex characters in key expressions.

use std::fmt;

use crate::contract::GRANT_ID_BYTES;
use crate::random::random_bytes;

/// One grant's id: exactly 16 bytes; its key form is 32 lowercase hex characters.
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct GrantId([u8; GRANT_ID_BYTES]);

/// Bytes or text that are not a grant id.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct InvalidGrantId(pub String);

impl fmt::Display for InvalidGrantId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for InvalidGrantId {}

impl GrantId {
    /// A fresh random grant id (every grant gets one, so rides do not link).
    pub fn generate() -> GrantId {
        GrantId(random_bytes())
    }

    /// The grant id of 16 raw bytes.
    pub fn from_bytes(raw: &[u8]) -> Result<GrantId, InvalidGrantId> {
        raw.try_into()
            .map(GrantId)
            .map_err(|_| InvalidGrantId(format!("grant id must be {GRANT_ID_BYTES} bytes, got {}", raw.len())))
    }

    /// The grant id of a key chunk: exactly 32 lowercase hex characters.
    pub fn from_hex(text: &str) -> Result<GrantId, InvalidGrantId> {
        let error =
            || InvalidGrantId(format!("a grant id is {} lowercase hex characters, not {text:?}", 2 * GRANT_ID_BYTES));
        if text.len() != 2 * GRANT_ID_BYTES || !text.bytes().all(|c| c.is_ascii_digit() || (b'a'..=b'f').contains(&c)) {
            return Err(error());
        }
        let mut raw = [0u8; GRANT_ID_BYTES];
        for (i, byte) in raw.iter_mut().enumerate() {
            *byte = u8::from_str_radix(&text[2 * i..2 * i + 2], 16).map_err(|_| error())?;
        }
        Ok(GrantId(raw))
    }

    /// The 16 bytes.
    pub fn as_bytes(&self) -> &[u8; GRANT_ID_BYTES] {
        &self.0
    }

    /// The key form: 32 lowercase hex characters.
    pub fn hex(&self) -> String {
        crate::hex::encode(&self.0)
    }
}

impl fmt::Display for GrantId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.hex())
    }
}

impl fmt::Debug for GrantId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "GrantId({})", self.hex())
    }
}
