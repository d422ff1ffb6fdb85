//! The 64-bit content hash of meshgaze: FNV-1a (Fowler, Noll and Vo), from the `fnv` crate.
//! Recorded in outputs (a mesh's hash in every summary) and fingerprints, so its values must
//! never change.

use std::hash::Hasher;

/// An FNV-1a (64-bit) hash fed bytes in order. Numbers are fed as the caller's explicit bytes
/// (e.g. `to_le_bytes`), never native-endian, so the hash is the same on every machine.
#[derive(Default)]
pub struct Fnv1a(fnv::FnvHasher);

impl Fnv1a {
    /// The hash of no bytes (the FNV-1a offset basis).
    pub fn new() -> Self {
        Self::default()
    }

    /// Feeds `bytes`.
    #[inline]
    pub fn write(&mut self, bytes: &[u8]) {
        self.0.write(bytes);
    }

    /// The hash of the bytes fed so far.
    #[inline]
    pub fn finish(&self) -> u64 {
        self.0.finish()
    }
}

impl std::fmt::Debug for Fnv1a {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Fnv1a({:#018x})", self.finish())
    }
}

/// The FNV-1a (64-bit) hash of `bytes`.
pub fn content_hash(bytes: &[u8]) -> u64 {
    let mut h = Fnv1a::new();
    h.write(bytes);
    h.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Published FNV-1a 64 values, and the hand-written loop the crate replaced.
    #[test]
    fn known_values() {
        assert_eq!(content_hash(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(content_hash(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(content_hash(b"foobar"), 0x8594_4171_f739_67e8);
        let by_hand = |s: &[u8]| {
            s.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
                (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
            })
        };
        let text = b"bunny/spot.obj \xff 0123456789";
        assert_eq!(content_hash(text), by_hand(text));
        // Fed in pieces, the same as at once.
        let mut h = Fnv1a::new();
        h.write(&text[..5]);
        h.write(&text[5..]);
        assert_eq!(h.finish(), by_hand(text));
    }
}
