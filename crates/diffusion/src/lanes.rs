//! Small fixed-width kernels written lane by lane (plain arrays and loops) so that the compiler
//! turns them into SIMD code, and a way to run them with the widest instruction set the CPU
//! has.
//!
//! Only `+`, `-`, `*`, `/`, comparisons and bit operations are used (no fused multiply-add, no
//! library calls), so that the scalar, SSE2, AVX2 and AVX-512 builds of a kernel give the same
//! bits: results do not depend on the machine.

/// A zero-sized proof that the CPU has the features `$features` (all of `$detect`): only its
/// `detect` creates one, and its `run` executes a closure compiled with them enabled.
macro_rules! feature_token {
    ($(#[$doc:meta])* $name:ident, $features:literal, $($detect:tt),+) => {
        $(#[$doc])*
        #[cfg(target_arch = "x86_64")]
        #[derive(Clone, Copy)]
        pub(crate) struct $name(());

        #[cfg(target_arch = "x86_64")]
        impl $name {
            fn detect() -> Option<Self> {
                ($(std::arch::is_x86_feature_detected!($detect))&&+).then_some($name(()))
            }

            /// Runs `f` compiled with the features enabled.
            #[inline(always)]
            fn run<R>(self, f: impl FnOnce() -> R) -> R {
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
    /// Proof that the CPU has AVX2.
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

/// Runs `f` compiled for AVX-512 or AVX2 when the CPU has them (checked once, then cached), or
/// as plain code otherwise. `f` should be `#[inline(always)]` so that it is compiled into each
/// variant.
#[inline(always)]
pub(crate) fn dispatch<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    {
        static LEVEL: std::sync::OnceLock<Level> = std::sync::OnceLock::new();
        let level = *LEVEL.get_or_init(|| {
            if let Some(t) = Avx512::detect() {
                Level::Avx512(t)
            } else if let Some(t) = Avx2::detect() {
                Level::Avx2(t)
            } else {
                Level::Plain
            }
        });
        match level {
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

/// `exp(x)` for `x` in [-700, 0] to about 2e-13 relative error (`exp(-700)` below -700).
#[inline(always)]
pub(crate) fn exp_neg_f64(x: f64) -> f64 {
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
pub(crate) fn exp2_f32(y: f32) -> f32 {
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
