//! VCS statistics against the analytic distribution: rays cast from the centre of a finely
//! tessellated sphere, hit angles vs the truncated half-normal of Eq. 1 (Kolmogorov-Smirnov).

use glam::DVec3;
use meshgaze_mesh::procedural;
use meshgaze_sampling::{
    rng::sample_rng,
    view_cone::{align_to, bundle},
    Caster, SamplingParams, Spread,
};

/// erf by Abramowitz & Stegun 7.1.26 (|error| < 1.5e-7), enough for a KS test.
fn erf(x: f64) -> f64 {
    let s = x.signum();
    let x = x.abs();
    let t = 1.0 / (1.0 + 0.327_591_1 * x);
    let y = 1.0
        - (((((1.061_405_429 * t - 1.453_152_027) * t) + 1.421_413_741) * t - 0.284_496_736) * t
            + 0.254_829_592)
            * t
            * (-x * x).exp();
    s * y
}

/// Kolmogorov-Smirnov statistic of `samples` against `cdf`.
fn ks(mut samples: Vec<f64>, cdf: impl Fn(f64) -> f64) -> f64 {
    samples.sort_by(f64::total_cmp);
    let n = samples.len() as f64;
    samples
        .iter()
        .enumerate()
        .map(|(i, &x)| {
            let f = cdf(x);
            (f - i as f64 / n).abs().max((f - (i + 1) as f64 / n).abs())
        })
        .fold(0.0, f64::max)
}

/// Angles and rolls of the hit points of `samples` bundles cast from the sphere's centre.
fn hit_angles(params: &SamplingParams, samples: u32) -> (Vec<f64>, Vec<f64>, usize) {
    let sphere = procedural::icosphere(10.0, 6);
    let caster = Caster::new(&sphere);
    let mut angles = Vec::new();
    let mut rolls = Vec::new();
    let mut cast = 0;
    let mut dirs = Vec::new();
    for i in 0..samples {
        // Gaze directions spread over the sphere.
        let g = DVec3::new(
            (i as f64 * 0.7).sin(),
            (i as f64 * 1.3).cos(),
            0.4 + (i as f64).sin(),
        )
        .normalize();
        let mut rng = sample_rng(params.seed, 0, i);
        dirs.clear();
        bundle(g, params, &mut rng, &mut dirs);
        let inv = align_to(g).inverse();
        for &d in &dirs {
            cast += 1;
            let hit = caster
                .closest_hit(DVec3::ZERO, d)
                .expect("a closed sphere is always hit");
            let p = d * hit.t as f64;
            angles.push(p.normalize().dot(g).clamp(-1.0, 1.0).acos());
            // Eq. 4 puts roll r at local (sin e sin r, -sin e cos r, cos e).
            let l = inv * p;
            rolls.push(l.x.atan2(-l.y).rem_euclid(std::f64::consts::TAU));
        }
    }
    (angles, rolls, cast)
}

#[test]
fn vcs_hit_angles_follow_the_truncated_half_normal_and_roll_is_uniform() {
    let params = SamplingParams {
        seed: 11,
        ..Default::default()
    };
    let (angles, rolls, cast) = hit_angles(&params, 100);
    assert_eq!(angles.len(), cast);
    assert_eq!(cast, 100 * 100);
    let sigma = (5.0f64 / 6.0).to_radians();
    let max = 2.5f64.to_radians();
    assert!(angles.iter().all(|&a| a < max), "an angle reached R_f / 2");
    let z = |x: f64| erf(x / (sigma * 2f64.sqrt()));
    let d = ks(angles.clone(), |x| z(x) / z(max));
    // Critical value at alpha = 0.001: 1.95 / sqrt(n).
    let crit = 1.95 / (cast as f64).sqrt();
    assert!(d < crit, "angle KS D = {d} >= {crit}");
    // The untruncated half-normal with twice the sigma is clearly rejected: the test has power.
    let z2 = |x: f64| erf(x / (2.0 * sigma * 2f64.sqrt()));
    assert!(ks(angles, |x| z2(x) / z2(max)) > 5.0 * crit);
    let d = ks(rolls, |r| r / std::f64::consts::TAU);
    assert!(d < crit, "roll KS D = {d} >= {crit}");
}

#[test]
fn bivariate_spread_has_rayleigh_angles() {
    let params = SamplingParams {
        seed: 3,
        spread: Spread::Bivariate,
        ..Default::default()
    };
    let (angles, _, cast) = hit_angles(&params, 60);
    let sigma = (5.0f64 / 6.0).to_radians();
    let max = 2.5f64.to_radians();
    let rayleigh = |x: f64| 1.0 - (-x * x / (2.0 * sigma * sigma)).exp();
    let d = ks(angles, |x| rayleigh(x) / rayleigh(max));
    assert!(d < 1.95 / (cast as f64).sqrt(), "D = {d}");
}
