//! The one source of randomness: the operating system's (grant ids, batch keys, nonces, ride keys).

use rand_core::{OsRng, TryRngCore, UnwrapErr};

/// `N` bytes from the operating system's CSPRNG (panics only if the OS has none, as every crypto library does).
pub fn random_bytes<const N: usize>() -> [u8; N] {
    let mut out = [0u8; N];
    OsRng.try_fill_bytes(&mut out).expect("the operating system's random source works");
    out
}

/// An RNG for libraries that take one (HPKE's ephemeral key).
pub fn os_rng() -> UnwrapErr<OsRng> {
    UnwrapErr(OsRng)
}
