//! Eight-lane `f32` arithmetic and SIMD dispatch, shared by the BVH kernels (sampling) and the
//! kernel sums (diffusion).
//!
//! Two ways to run a kernel, both over one [`Avx2`] token (run-time feature detection is the
//! only way to make one):
//! - written once, generic over [`Lanes`], and compiled twice by [`with_lanes!`]: over [`Avx2`]
//!   (AVX2 intrinsics, one instruction per operation) and over [`Plain`] (arrays, any CPU);
//! - written lane by lane in plain loops (as [`exp_neg_f64`] and [`exp2_f32`]) and compiled
//!   for the widest instruction set the CPU has by [`dispatch`] (AVX-512, AVX2 or plain).
//!
//! Only `+`, `-`, `*`, `/`, `min`, `max`, comparisons and bit operations are used (no fused
//! multiply-add, no library calls), each a single IEEE operation per lane, so every build of a
//! kernel gives the same bits: results do not depend on the machine.

use std::ops::{Add, Div, Mul, Sub};

/// Lanes per vector.
pub const LANES: usize = 8;

/// An eight-lane instruction set. Comparisons return the bit mask of the lanes where they hold
/// (bit `i` for lane `i`).
pub trait Lanes: Copy {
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
#[doc(hidden)]
#[macro_export]
macro_rules! __with_lanes {
    ($avx:expr, |$l:ident| $body:expr) => {{
        #[cfg(target_arch = "x86_64")]
        match $avx {
            Some($l) => $crate::lanes::Avx2::run($l, || $body),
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
#[doc(inline)]
pub use crate::__with_lanes as with_lanes;

/// Lanes as plain arrays, for any CPU.
#[derive(Clone, Copy, Debug)]
pub struct Plain;

/// Eight `f32` of [`Plain`].
#[derive(Clone, Copy, Debug)]
pub struct PlainF([f32; LANES]);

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

/// A zero-sized proof that the CPU has the features `$features` (all of `$detect`): only its
/// `detect` creates one, and its `run` executes a closure compiled with them enabled.
macro_rules! feature_token {
    ($(#[$doc:meta])* $name:ident, $features:literal, $($detect:tt),+) => {
        $(#[$doc])*
        #[derive(Clone, Copy, Debug)]
        pub struct $name(());

        impl $name {
            /// `Some` where the CPU has the features (checked at run time).
            pub fn detect() -> Option<Self> {
                #[cfg(target_arch = "x86_64")]
                if $(std::arch::is_x86_feature_detected!($detect))&&+ {
                    return Some($name(()));
                }
                None
            }

            /// Runs `f` compiled with the features enabled: `f` and what it inlines (the
            /// kernels are `#[inline(always)]`) become code for them.
            #[cfg(target_arch = "x86_64")]
            #[inline(always)]
            pub fn run<R>(self, f: impl FnOnce() -> R) -> R {
                /// # Safety
                /// The CPU must support the features.
                #[target_feature(enable = $features)]
                unsafe fn enabled<R>(f: impl FnOnce() -> R) -> R {
                    f()
                }
                // SAFETY: `self` exists only where the CPU has the features (see `detect`).
                unsafe { enabled(f) }
            }
        }
    };
}

feature_token!(
    /// Proof that the CPU running this process has AVX2: only [`Avx2::detect`] makes one.
    Avx2,
    "avx2",
    "avx2"
);
feature_token!(
    /// Proof that the CPU has AVX-512F and AVX2.
    Avx512,
    "avx512f,avx2",
    "avx512f",
    "avx2"
);

/// The widest instruction set found, as the token that proves it.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
enum Level {
    Avx512(Avx512),
    Avx2(Avx2),
    Plain,
}

/// The widest instruction set of this CPU, detected once and then cached.
#[cfg(target_arch = "x86_64")]
fn level() -> Level {
    static LEVEL: std::sync::OnceLock<Level> = std::sync::OnceLock::new();
    *LEVEL.get_or_init(|| {
        if let Some(t) = Avx512::detect() {
            Level::Avx512(t)
        } else if let Some(t) = Avx2::detect() {
            Level::Avx2(t)
        } else {
            Level::Plain
        }
    })
}

/// Runs `f` compiled for AVX-512 or AVX2 when the CPU has them (checked once, then cached), or
/// as plain code otherwise. `f` should be `#[inline(always)]` so that it is compiled into each
/// variant.
#[inline(always)]
pub fn dispatch<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    {
        match level() {
            Level::Avx512(t) => t.run(f),
            Level::Avx2(t) => t.run(f),
            Level::Plain => f(),
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        f()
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
    pub struct AvxF(__m256);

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
#[cfg(target_arch = "x86_64")]
pub use avx::AvxF;

/// `exp(x)` for `x` in [-700, 0] to about 2e-13 relative error (`exp(-700)` below -700).
#[inline(always)]
pub fn exp_neg_f64(x: f64) -> f64 {
    const LN2_HI: f64 = 0.693_147_180_369_123_8;
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    const INV_LN2: f64 = std::f64::consts::LOG2_E;
    // Rounds to the nearest integer for |v| < 2^51.
    const MAGIC: f64 = 6_755_399_441_055_744.0;
    let x = if x < -700.0 { -700.0 } else { x };
    let shifted = x * INV_LN2 + MAGIC;
    let k = shifted - MAGIC;
    // The integer k sits in the low bits of `shifted` (no float-to-int conversion, which
    // would not vectorise).
    let ki = shifted.to_bits().wrapping_sub(MAGIC.to_bits()) as i64;
    let r = (x - k * LN2_HI) - k * LN2_LO;
    // Taylor series of exp(r) on |r| <= ln 2 / 2, degree 11.
    let mut p = 1.0 / 39_916_800.0;
    p = p * r + 1.0 / 3_628_800.0;
    p = p * r + 1.0 / 362_880.0;
    p = p * r + 1.0 / 40_320.0;
    p = p * r + 1.0 / 5_040.0;
    p = p * r + 1.0 / 720.0;
    p = p * r + 1.0 / 120.0;
    p = p * r + 1.0 / 24.0;
    p = p * r + 1.0 / 6.0;
    p = p * r + 0.5;
    p = p * r + 1.0;
    p = p * r + 1.0;
    let scale = f64::from_bits(((ki + 1023) as u64) << 52);
    p * scale
}

/// `2^y` for `y` in [-126, 0] to about 3e-7 relative error (`2^-126` below), in single
/// precision: `2^k p(y - k)` with `k` the nearest integer and `p` a near-minimax quintic with
/// `p(0) = 1` (so `2^0` is exactly 1).
#[inline(always)]
// The linear coefficient is fitted, close to but not ln 2.
#[allow(clippy::approx_constant)]
pub fn exp2_f32(y: f32) -> f32 {
    // Rounds to the nearest integer for |v| < 2^22.
    const MAGIC: f32 = 12_582_912.0;
    let y = if y < -126.0 { -126.0 } else { y };
    let shifted = y + MAGIC;
    let k = shifted - MAGIC;
    // The integer k sits in the low bits of `shifted` (no float-to-int conversion, which
    // would not vectorise).
    let ki = shifted.to_bits().wrapping_sub(MAGIC.to_bits()) as i32;
    let r = y - k;
    let mut p = 0.001_326_472_7;
    p = p * r + 0.009_671_513;
    p = p * r + 0.055_507_337;
    p = p * r + 0.240_222_42;
    p = p * r + 0.693_147;
    // Exactly 1 at 0: a kernel at zero distance is exactly 1.
    p = p * r + 1.0;
    p * f32::from_bits(((ki + 127) as u32) << 23)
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
            let fast = with_lanes!(Some(avx), |l| all_ops(l, &a, &b));
            assert_eq!(fast.1, plain.1);
            for (p, f) in plain.0.iter().flatten().zip(fast.0.iter().flatten()) {
                assert!(p.to_bits() == f.to_bits() || (p.is_nan() && f.is_nan()));
            }
        }
    }

    #[test]
    fn exp_matches_the_library() {
        let mut worst64: f64 = 0.0;
        let mut worst2: f64 = 0.0;
        for i in 0..=200_000 {
            let x = -(i as f64) * 80.0 / 200_000.0;
            let e = x.exp();
            worst64 = worst64.max((exp_neg_f64(x) / e - 1.0).abs());
            let y = (x * 1.55) as f32;
            worst2 = worst2.max((exp2_f32(y) as f64 / (y as f64).exp2() - 1.0).abs());
        }
        // The whole range of the f64 version, more coarsely.
        for i in 0..=70_000 {
            let x = -(i as f64) * 0.01;
            worst64 = worst64.max((exp_neg_f64(x) / x.exp() - 1.0).abs());
        }
        assert!(worst64 < 5e-13, "f64: {worst64}");
        assert!(worst2 < 4e-7, "f32: {worst2}");
        assert_eq!(exp_neg_f64(0.0), 1.0);
        assert!(exp_neg_f64(-1e6) >= 0.0 && exp_neg_f64(-1e6) < 1e-300);
        assert!((exp2_f32(-1e6) / f32::MIN_POSITIVE - 1.0).abs() < 1e-6);
        assert_eq!(exp2_f32(0.0), 1.0);
        // The dispatched and the plain code give the same bits.
        let plain: Vec<f64> = (0..1000).map(|i| exp_neg_f64(-0.013 * i as f64)).collect();
        let fast = dispatch(|| {
            (0..1000)
                .map(|i| exp_neg_f64(-0.013 * i as f64))
                .collect::<Vec<f64>>()
        });
        assert_eq!(plain, fast);
    }
}
