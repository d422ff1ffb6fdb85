//! Four-lane `f32` arithmetic for the BVH kernels: SSE2 on x86_64 (part of its baseline, so no
//! run-time detection is needed), plain arrays elsewhere. Every operation is a single IEEE
//! operation per lane (no fused multiply-add), so results equal scalar code bit for bit.

#[cfg(target_arch = "x86_64")]
mod imp {
    use std::arch::x86_64::*;

    /// Four `f32` lanes.
    #[derive(Clone, Copy, Debug)]
    pub struct F4(__m128);

    /// A lane mask from a comparison.
    #[derive(Clone, Copy, Debug)]
    pub struct M4(__m128);

    // SAFETY (all blocks below): SSE and SSE2 are enabled on every x86_64 target, and the only
    // memory accesses read or write four `f32` through a slice or array of at least four.
    impl F4 {
        #[inline(always)]
        pub fn splat(x: f32) -> F4 {
            F4(unsafe { _mm_set1_ps(x) })
        }
        /// The first four values of `a` (which must hold at least four).
        #[inline(always)]
        pub fn load_slice(a: &[f32]) -> F4 {
            assert!(a.len() >= 4);
            F4(unsafe { _mm_loadu_ps(a.as_ptr()) })
        }
        #[inline(always)]
        pub fn to_array(self) -> [f32; 4] {
            let mut out = [0.0f32; 4];
            unsafe { _mm_storeu_ps(out.as_mut_ptr(), self.0) };
            out
        }
        #[inline(always)]
        pub fn add(self, b: F4) -> F4 {
            F4(unsafe { _mm_add_ps(self.0, b.0) })
        }
        #[inline(always)]
        pub fn sub(self, b: F4) -> F4 {
            F4(unsafe { _mm_sub_ps(self.0, b.0) })
        }
        #[inline(always)]
        pub fn mul(self, b: F4) -> F4 {
            F4(unsafe { _mm_mul_ps(self.0, b.0) })
        }
        #[inline(always)]
        pub fn div(self, b: F4) -> F4 {
            F4(unsafe { _mm_div_ps(self.0, b.0) })
        }
        /// `if a < b { a } else { b }` per lane.
        #[inline(always)]
        pub fn min(self, b: F4) -> F4 {
            F4(unsafe { _mm_min_ps(self.0, b.0) })
        }
        /// `if a > b { a } else { b }` per lane.
        #[inline(always)]
        pub fn max(self, b: F4) -> F4 {
            F4(unsafe { _mm_max_ps(self.0, b.0) })
        }
        #[inline(always)]
        pub fn lt(self, b: F4) -> M4 {
            M4(unsafe { _mm_cmplt_ps(self.0, b.0) })
        }
        #[inline(always)]
        pub fn le(self, b: F4) -> M4 {
            M4(unsafe { _mm_cmple_ps(self.0, b.0) })
        }
        #[inline(always)]
        pub fn ge(self, b: F4) -> M4 {
            M4(unsafe { _mm_cmpge_ps(self.0, b.0) })
        }
        #[inline(always)]
        pub fn ne(self, b: F4) -> M4 {
            M4(unsafe { _mm_cmpneq_ps(self.0, b.0) })
        }
        /// Bit `i` set where lane `i` of `a | b | c` (as bits) has its sign bit set.
        #[inline(always)]
        pub fn any_sign(a: F4, b: F4, c: F4) -> u32 {
            unsafe { _mm_movemask_ps(_mm_or_ps(_mm_or_ps(a.0, b.0), c.0)) as u32 }
        }
    }

    impl M4 {
        #[inline(always)]
        pub fn and(self, b: M4) -> M4 {
            M4(unsafe { _mm_and_ps(self.0, b.0) })
        }
        /// Bit `i` set where lane `i` is true.
        #[inline(always)]
        pub fn bits(self) -> u32 {
            unsafe { _mm_movemask_ps(self.0) as u32 }
        }
    }
}

#[cfg(not(target_arch = "x86_64"))]
mod imp {
    /// Four `f32` lanes.
    #[derive(Clone, Copy, Debug)]
    pub struct F4([f32; 4]);

    /// A lane mask from a comparison.
    #[derive(Clone, Copy, Debug)]
    pub struct M4([bool; 4]);

    #[inline(always)]
    fn map2(a: [f32; 4], b: [f32; 4], f: impl Fn(f32, f32) -> f32) -> [f32; 4] {
        [f(a[0], b[0]), f(a[1], b[1]), f(a[2], b[2]), f(a[3], b[3])]
    }

    #[inline(always)]
    fn cmp(a: [f32; 4], b: [f32; 4], f: impl Fn(f32, f32) -> bool) -> M4 {
        M4([f(a[0], b[0]), f(a[1], b[1]), f(a[2], b[2]), f(a[3], b[3])])
    }

    impl F4 {
        #[inline(always)]
        pub fn splat(x: f32) -> F4 {
            F4([x; 4])
        }
        /// The first four values of `a` (which must hold at least four).
        #[inline(always)]
        pub fn load_slice(a: &[f32]) -> F4 {
            F4([a[0], a[1], a[2], a[3]])
        }
        #[inline(always)]
        pub fn to_array(self) -> [f32; 4] {
            self.0
        }
        #[inline(always)]
        pub fn add(self, b: F4) -> F4 {
            F4(map2(self.0, b.0, |x, y| x + y))
        }
        #[inline(always)]
        pub fn sub(self, b: F4) -> F4 {
            F4(map2(self.0, b.0, |x, y| x - y))
        }
        #[inline(always)]
        pub fn mul(self, b: F4) -> F4 {
            F4(map2(self.0, b.0, |x, y| x * y))
        }
        #[inline(always)]
        pub fn div(self, b: F4) -> F4 {
            F4(map2(self.0, b.0, |x, y| x / y))
        }
        /// `if a < b { a } else { b }` per lane.
        #[inline(always)]
        pub fn min(self, b: F4) -> F4 {
            F4(map2(self.0, b.0, |x, y| if x < y { x } else { y }))
        }
        /// `if a > b { a } else { b }` per lane.
        #[inline(always)]
        pub fn max(self, b: F4) -> F4 {
            F4(map2(self.0, b.0, |x, y| if x > y { x } else { y }))
        }
        #[inline(always)]
        pub fn lt(self, b: F4) -> M4 {
            cmp(self.0, b.0, |x, y| x < y)
        }
        #[inline(always)]
        pub fn le(self, b: F4) -> M4 {
            cmp(self.0, b.0, |x, y| x <= y)
        }
        #[inline(always)]
        pub fn ge(self, b: F4) -> M4 {
            cmp(self.0, b.0, |x, y| x >= y)
        }
        #[inline(always)]
        pub fn ne(self, b: F4) -> M4 {
            cmp(self.0, b.0, |x, y| x != y)
        }
        /// Bit `i` set where lane `i` of `a | b | c` (as bits) has its sign bit set.
        #[inline(always)]
        pub fn any_sign(a: F4, b: F4, c: F4) -> u32 {
            let mut m = 0;
            for i in 0..4 {
                let bits = a.0[i].to_bits() | b.0[i].to_bits() | c.0[i].to_bits();
                m |= (bits >> 31) << i;
            }
            m
        }
    }

    impl M4 {
        #[inline(always)]
        pub fn and(self, b: M4) -> M4 {
            M4([
                self.0[0] && b.0[0],
                self.0[1] && b.0[1],
                self.0[2] && b.0[2],
                self.0[3] && b.0[3],
            ])
        }
        /// Bit `i` set where lane `i` is true.
        #[inline(always)]
        pub fn bits(self) -> u32 {
            let mut m = 0;
            for i in 0..4 {
                m |= u32::from(self.0[i]) << i;
            }
            m
        }
    }
}

pub(crate) use imp::F4;

impl std::ops::Add for F4 {
    type Output = F4;
    #[inline(always)]
    fn add(self, b: F4) -> F4 {
        F4::add(self, b)
    }
}

impl std::ops::Sub for F4 {
    type Output = F4;
    #[inline(always)]
    fn sub(self, b: F4) -> F4 {
        F4::sub(self, b)
    }
}

impl std::ops::Mul for F4 {
    type Output = F4;
    #[inline(always)]
    fn mul(self, b: F4) -> F4 {
        F4::mul(self, b)
    }
}

impl std::ops::Div for F4 {
    type Output = F4;
    #[inline(always)]
    fn div(self, b: F4) -> F4 {
        F4::div(self, b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lanes_match_scalar_arithmetic() {
        let a = [1.5f32, -2.0, 0.0, 3.25];
        let b = [0.5f32, 4.0, -0.0, 3.25];
        let (x, y) = (F4::load_slice(&a), F4::load_slice(&b));
        let s = (x * y + x - y).to_array();
        let d = (x / y).to_array();
        for i in 0..4 {
            assert_eq!(s[i].to_bits(), (a[i] * b[i] + a[i] - b[i]).to_bits());
            // 0 / -0 is a NaN whose bits depend on who computes it (hardware or compiler).
            let q = a[i] / b[i];
            assert!(d[i].to_bits() == q.to_bits() || (d[i].is_nan() && q.is_nan()));
        }
        assert_eq!(x.lt(y).bits(), 0b0010);
        assert_eq!(x.le(y).bits(), 0b1110);
        assert_eq!(x.ge(y).bits(), 0b1101);
        assert_eq!(x.ne(y).bits(), 0b0011);
        assert_eq!(x.ge(y).and(x.ne(y)).bits(), 0b0001);
        assert_eq!(x.min(y).to_array(), [0.5, -2.0, -0.0, 3.25]);
        assert_eq!(x.max(y).to_array(), [1.5, 4.0, -0.0, 3.25]);
        assert_eq!(F4::any_sign(x, y, F4::splat(1.0)), 0b0110);
    }
}
