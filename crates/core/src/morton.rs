//! 3-D Morton codes: the space-filling curve that orders work spatially (samples by where they
//! look, faces for the geodesic searches).

/// Bits per coordinate of a code in a `u64`.
pub const BITS: u32 = 21;

/// Interleaves the low [`BITS`] bits of `x`, `y` and `z` (x in bit 0, y in bit 1, z in bit 2;
/// the standard "binary magic numbers" spread).
pub fn morton3(x: u64, y: u64, z: u64) -> u64 {
    fn spread(mut v: u64) -> u64 {
        v &= 0x1f_ffff;
        v = (v | (v << 32)) & 0x001f_0000_0000_ffff;
        v = (v | (v << 16)) & 0x001f_0000_ff00_00ff;
        v = (v | (v << 8)) & 0x100f_00f0_0f00_f00f;
        v = (v | (v << 4)) & 0x10c3_0c30_c30c_30c3;
        v = (v | (v << 2)) & 0x1249_2492_4924_9249;
        v
    }
    spread(x) | (spread(y) << 1) | (spread(z) << 2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn morton_interleaves_bits() {
        assert_eq!(morton3(1, 0, 0), 1);
        assert_eq!(morton3(0, 1, 0), 2);
        assert_eq!(morton3(0, 0, 1), 4);
        assert_eq!(morton3(3, 0, 0), 9);
        assert_eq!(morton3((1 << 21) - 1, 0, 0) >> 60, 1);
    }
}
