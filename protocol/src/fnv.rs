//! FNV-1a 64, the project's one fingerprint of declarations (reference-set keys, grid plans,
//! model identities on the wire): not cryptographic, stable across platforms and versions.

/// The FNV-1a 64 offset basis: the state before any byte.
pub const OFFSET: u64 = 0xcbf2_9ce4_8422_2325;

/// Continues the hash state `h` over `bytes`.
pub fn extend(mut h: u64, bytes: &[u8]) -> u64 {
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// FNV-1a 64 of `bytes`.
pub fn hash(bytes: &[u8]) -> u64 {
    extend(OFFSET, bytes)
}

#[cfg(test)]
mod tests {
    /// The published test vectors of FNV-1a 64 (Fowler, Noll, Vo).
    #[test]
    fn published_vectors() {
        assert_eq!(super::hash(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(super::hash(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(super::hash(b"foobar"), 0x8594_4171_f739_67e8);
    }
}
