//! Eight-lane `f32` arithmetic for the BVH kernels. Each kernel is written once, generic over
//! [`Lanes`], and compiled twice: over [`Avx2`] (AVX2 intrinsics, one instruction per
//! operation), which only run-time feature detection can create, and over [`Plain`] (arrays,
//! for any CPU). [`dispatch!`] picks one.
//!
//! Only `+`, `-`, `*`, `/`, `min`, `max` and comparisons are used (no fused multiply-add, no
//! library calls), each a single IEEE operation per lane, so both give the same bits: results
//! do not depend on the machine.

use std::ops::{Add, Div, Mul, Sub};

/// Lanes per vector.
pub(crate) const LANES: usize = 8;

/// An eight-lane instruction set. Comparisons return the bit mask of the lanes where they hold
/// (bit `i` for lane `i`).
pub(crate) trait Lanes: Copy {
    /// Eight `f32`.
    type F: Copy
        + Add<Output = Self::F>
        + Sub<Output = Self::F>
        + Mul<Output = Self::F>
        + Div<Output = Self::F>;
    fn splat(self, x: f32) -> Self::F;
    /// The first eight values of `a`, which must hold at least eight.
    fn load(self, a: &[f32]) -> Self::F;
    /// `a[at..at + 8]`.
    fn load_at(self, a: &[f32], at: usize) -> Self::F;
    fn to_array(self, v: Self::F) -> [f32; LANES];
    /// `if a < b { a } else { b }` per lane: `b` where either is NaN.
    fn min(self, a: Self::F, b: Self::F) -> Self::F;
    /// `if a > b { a } else { b }` per lane: `b` where either is NaN.
    fn max(self, a: Self::F, b: Self::F) -> Self::F;
    fn lt(self, a: Self::F, b: Self::F) -> u32;
    fn le(self, a: Self::F, b: Self::F) -> u32;
    fn ge(self, a: Self::F, b: Self::F) -> u32;
    fn eq(self, a: Self::F, b: Self::F) -> u32;
    /// Not equal, or unordered (true where either is NaN).
    fn ne(self, a: Self::F, b: Self::F) -> u32;
    /// The lanes where some of `a`, `b`, `c` has its sign bit set, and where all three have.
    fn sign_bits(self, a: Self::F, b: Self::F, c: Self::F) -> (u32, u32);
    /// The lanes where some of `a`, `b`, `c` is zero (of either sign).
    fn any_zero(self, a: Self::F, b: Self::F, c: Self::F) -> u32;
}

/// Runs `$body` with `$l` bound to the AVX2 token where `$avx` (an `Option<Avx2>`) holds one,
/// compiled with AVX2 enabled, else with `$l = Plain`.
macro_rules! dispatch {
    ($avx:expr, |$l:ident| $body:expr) => {{
        #[cfg(target_arch = "x86_64")]
        match $avx {
            Some($l) => $l.run(|| $body),
            None => {
                let $l = $crate::lanes::Plain;
                $body
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let _ = $avx;
            let $l = $crate::lanes::Plain;
            $body
        }
    }};
}
pub(crate) use dispatch;

/// Lanes as plain arrays, for any CPU.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Plain;

/// Eight `f32` of [`Plain`].
#[derive(Clone, Copy, Debug)]
pub(crate) struct PlainF([f32; LANES]);

#[inline(always)]
fn map2(a: PlainF, b: PlainF, f: impl Fn(f32, f32) -> f32) -> PlainF {
    let mut out = a.0;
    for (o, &y) in out.iter_mut().zip(&b.0) {
        *o = f(*o, y);
    }
    PlainF(out)
}

#[inline(always)]
fn bits(a: PlainF, b: PlainF, f: impl Fn(f32, f32) -> bool) -> u32 {
    let mut m = 0;
    for (i, (&x, &y)) in a.0.iter().zip(&b.0).enumerate() {
        m |= u32::from(f(x, y)) << i;
    }
    m
}

/// `impl $trait for $ty` with `fn $f(a, b) = $body`.
macro_rules! lane_op {
    ($ty:ident, $trait:ident, $f:ident, |$a:ident, $b:ident| $body:expr) => {
        impl $trait for $ty {
            type Output = $ty;
            #[inline(always)]
            fn $f(self, $b: $ty) -> $ty {
                let $a = self;
                $body
            }
        }
    };
}
lane_op!(PlainF, Add, add, |a, b| map2(a, b, |x, y| x + y));
lane_op!(PlainF, Sub, sub, |a, b| map2(a, b, |x, y| x - y));
lane_op!(PlainF, Mul, mul, |a, b| map2(a, b, |x, y| x * y));
lane_op!(PlainF, Div, div, |a, b| map2(a, b, |x, y| x / y));

impl Lanes for Plain {
    type F = PlainF;
    #[inline(always)]
    fn splat(self, x: f32) -> PlainF {
        PlainF([x; LANES])
    }
    #[inline(always)]
    fn load(self, a: &[f32]) -> PlainF {
        let mut out = [0.0; LANES];
        out.copy_from_slice(&a[..LANES]);
        PlainF(out)
    }
    #[inline(always)]
    fn load_at(self, a: &[f32], at: usize) -> PlainF {
        self.load(&a[at..at + LANES])
    }
    #[inline(always)]
    fn to_array(self, v: PlainF) -> [f32; LANES] {
        v.0
    }
    #[inline(always)]
    fn sign_bits(self, a: PlainF, b: PlainF, c: PlainF) -> (u32, u32) {
        let (mut any, mut all) = (0, 0);
        for i in 0..LANES {
            let [x, y, z] = [a.0[i], b.0[i], c.0[i]].map(f32::to_bits);
            any |= ((x | y | z) >> 31) << i;
            all |= ((x & y & z) >> 31) << i;
        }
        (any, all)
    }
    #[inline(always)]
    fn any_zero(self, a: PlainF, b: PlainF, c: PlainF) -> u32 {
        let zero = self.splat(0.0);
        self.eq(a, zero) | self.eq(b, zero) | self.eq(c, zero)
    }
    #[inline(always)]
    fn min(self, a: PlainF, b: PlainF) -> PlainF {
        map2(a, b, |x, y| if x < y { x } else { y })
    }
    #[inline(always)]
    fn max(self, a: PlainF, b: PlainF) -> PlainF {
        map2(a, b, |x, y| if x > y { x } else { y })
    }
    #[inline(always)]
    fn lt(self, a: PlainF, b: PlainF) -> u32 {
        bits(a, b, |x, y| x < y)
    }
    #[inline(always)]
    fn le(self, a: PlainF, b: PlainF) -> u32 {
        bits(a, b, |x, y| x <= y)
    }
    #[inline(always)]
    fn ge(self, a: PlainF, b: PlainF) -> u32 {
        bits(a, b, |x, y| x >= y)
    }
    #[inline(always)]
    fn eq(self, a: PlainF, b: PlainF) -> u32 {
        bits(a, b, |x, y| x == y)
    }
    #[inline(always)]
    fn ne(self, a: PlainF, b: PlainF) -> u32 {
        bits(a, b, |x, y| x != y)
    }
}

/// Proof that the CPU running this process has AVX2: only [`Avx2::detect`] makes one.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Avx2(());

impl Avx2 {
    /// `Some` where the CPU has AVX2 (checked at run time).
    pub(crate) fn detect() -> Option<Avx2> {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            return Some(Avx2(()));
        }
        None
    }
}

#[cfg(target_arch = "x86_64")]
mod avx {
    use std::arch::x86_64::*;
    use std::ops::{Add, Div, Mul, Sub};

    use super::{Avx2, Lanes, LANES};

    /// Eight `f32` of [`Avx2`]. Made only by the methods of an [`Avx2`] token, so one exists
    /// only where the CPU has AVX2: that is what makes its safe methods sound.
    #[derive(Clone, Copy, Debug)]
    pub(crate) struct AvxF(__m256);

    impl Avx2 {
        /// Runs `f` compiled with AVX2 enabled: `f` and what it inlines (the kernels are
        /// `#[inline(always)]`) become AVX2 code.
        #[inline(always)]
        pub(crate) fn run<R>(self, f: impl FnOnce() -> R) -> R {
            #[target_feature(enable = "avx2")]
            unsafe fn avx2<R>(f: impl FnOnce() -> R) -> R {
                f()
            }
            // SAFETY: `self` exists, so `detect` found AVX2 on this CPU.
            unsafe { avx2(f) }
        }
    }

    // SAFETY (the four below): an `AvxF` exists only where the CPU has AVX2 (see `AvxF`).
    lane_op!(AvxF, Add, add, |a, b| AvxF(unsafe {
        _mm256_add_ps(a.0, b.0)
    }));
    lane_op!(AvxF, Sub, sub, |a, b| AvxF(unsafe {
        _mm256_sub_ps(a.0, b.0)
    }));
    lane_op!(AvxF, Mul, mul, |a, b| AvxF(unsafe {
        _mm256_mul_ps(a.0, b.0)
    }));
    lane_op!(AvxF, Div, div, |a, b| AvxF(unsafe {
        _mm256_div_ps(a.0, b.0)
    }));

    macro_rules! avx_cmp {
        ($f:ident, $pred:ident) => {
            #[inline(always)]
            fn $f(self, a: AvxF, b: AvxF) -> u32 {
                // SAFETY: `self` proves AVX2 (see `Avx2`).
                unsafe { _mm256_movemask_ps(_mm256_cmp_ps::<$pred>(a.0, b.0)) as u32 }
            }
        };
    }

    // SAFETY (every block below): `self` is an `Avx2` token, so the CPU has AVX2; loads and
    // stores read or write eight `f32` through a slice or array of at least eight.
    impl Lanes for Avx2 {
        type F = AvxF;
        #[inline(always)]
        fn splat(self, x: f32) -> AvxF {
            AvxF(unsafe { _mm256_set1_ps(x) })
        }
        #[inline(always)]
        fn load(self, a: &[f32]) -> AvxF {
            assert!(a.len() >= LANES);
            AvxF(unsafe { _mm256_loadu_ps(a.as_ptr()) })
        }
        #[inline(always)]
        fn load_at(self, a: &[f32], at: usize) -> AvxF {
            let a = &a[at..at + LANES];
            AvxF(unsafe { _mm256_loadu_ps(a.as_ptr()) })
        }
        #[inline(always)]
        fn sign_bits(self, a: AvxF, b: AvxF, c: AvxF) -> (u32, u32) {
            unsafe {
                let any = _mm256_or_ps(_mm256_or_ps(a.0, b.0), c.0);
                let all = _mm256_and_ps(_mm256_and_ps(a.0, b.0), c.0);
                (
                    _mm256_movemask_ps(any) as u32,
                    _mm256_movemask_ps(all) as u32,
                )
            }
        }
        #[inline(always)]
        fn any_zero(self, a: AvxF, b: AvxF, c: AvxF) -> u32 {
            unsafe {
                let z = _mm256_setzero_ps();
                let eq = |x| _mm256_cmp_ps::<_CMP_EQ_OQ>(x, z);
                _mm256_movemask_ps(_mm256_or_ps(_mm256_or_ps(eq(a.0), eq(b.0)), eq(c.0))) as u32
            }
        }
        #[inline(always)]
        fn to_array(self, v: AvxF) -> [f32; LANES] {
            let mut out = [0.0f32; LANES];
            unsafe { _mm256_storeu_ps(out.as_mut_ptr(), v.0) };
            out
        }
        #[inline(always)]
        fn min(self, a: AvxF, b: AvxF) -> AvxF {
            AvxF(unsafe { _mm256_min_ps(a.0, b.0) })
        }
        #[inline(always)]
        fn max(self, a: AvxF, b: AvxF) -> AvxF {
            AvxF(unsafe { _mm256_max_ps(a.0, b.0) })
        }
        avx_cmp!(lt, _CMP_LT_OQ);
        avx_cmp!(le, _CMP_LE_OQ);
        avx_cmp!(ge, _CMP_GE_OQ);
        avx_cmp!(eq, _CMP_EQ_OQ);
        avx_cmp!(ne, _CMP_NEQ_UQ);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every operation of `l` on lanes `a`, `b`: arithmetic results and comparison masks.
    fn all_ops<L: Lanes>(l: L, a: &[f32], b: &[f32]) -> ([[f32; LANES]; 6], [u32; 8]) {
        let (x, y) = (l.load(a), l.load(b));
        let arr = |v| l.to_array(v);
        (
            [
                arr(x + y),
                arr(x - y),
                arr(x * y),
                arr(x / y),
                arr(l.min(x, y)),
                arr(l.max(x, y)),
            ],
            [
                l.lt(x, y),
                l.le(x, y),
                l.ge(x, y),
                l.eq(x, y),
                l.ne(x, y),
                l.sign_bits(x, y, y).0,
                l.sign_bits(x, y, y).1,
                l.any_zero(x, y, y),
            ],
        )
    }

    #[test]
    fn lanes_match_scalar_arithmetic() {
        let a = [1.5f32, -2.0, 0.0, 3.25, f32::NAN, 7.0, -0.5, 1e30];
        let b = [0.5f32, 4.0, -0.0, 3.25, 1.0, f32::NAN, -0.25, 1e-30];
        let plain = all_ops(Plain, &a, &b);
        let scalar: [fn(f32, f32) -> f32; 6] = [
            |x, y| x + y,
            |x, y| x - y,
            |x, y| x * y,
            |x, y| x / y,
            |x, y| if x < y { x } else { y },
            |x, y| if x > y { x } else { y },
        ];
        for (k, f) in scalar.iter().enumerate() {
            for i in 0..LANES {
                let (got, want) = (plain.0[k][i], f(a[i], b[i]));
                // NaN bits depend on who computes them (hardware or compiler).
                assert!(got.to_bits() == want.to_bits() || (got.is_nan() && want.is_nan()));
            }
        }
        assert_eq!(
            plain.1,
            [
                0b0100_0010,
                0b0100_1110,
                0b1000_1101,
                0b0000_1100,
                0b1111_0011,
                0b0100_0110,
                0b0100_0000,
                0b0000_0100,
            ]
        );
        // NaN lanes take the second operand of `min` and `max`.
        assert_eq!(plain.0[4][4], 1.0);
        assert!(plain.0[5][5].is_nan());
        if let Some(avx) = Avx2::detect() {
            let fast = dispatch!(Some(avx), |l| all_ops(l, &a, &b));
            assert_eq!(fast.1, plain.1);
            for (p, f) in plain.0.iter().flatten().zip(fast.0.iter().flatten()) {
                assert!(p.to_bits() == f.to_bits() || (p.is_nan() && f.is_nan()));
            }
        }
    }
}
