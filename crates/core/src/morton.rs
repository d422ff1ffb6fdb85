//! Morton codes: the space-filling curve that orders work spatially (in 3-D, samples by where
//! they look and faces for the geodesic searches; in 2-D, the rays of a bundle).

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

/// Interleaves the low 16 bits of `x` and `y` (x in bit 0, y in bit 1).
pub fn morton2(x: u32, y: u32) -> u32 {
    fn spread(mut v: u32) -> u32 {
        v &= 0xffff;
        v = (v | (v << 8)) & 0x00ff_00ff;
        v = (v | (v << 4)) & 0x0f0f_0f0f;
        v = (v | (v << 2)) & 0x3333_3333;
        v = (v | (v << 1)) & 0x5555_5555;
        v
    }
    spread(x) | (spread(y) << 1)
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
        assert_eq!(morton2(1, 0), 1);
        assert_eq!(morton2(0, 1), 2);
        assert_eq!(morton2(3, 0), 5);
        assert_eq!(morton2(0xffff, 0xffff), u32::MAX);
    }
}
