//! View Cone Sampling ray bundles, Eqs. 1-4.

use std::f64::consts::TAU;

use glam::{DQuat, DVec3};
use rand::Rng;

use meshgaze_gaze::MeshRay;

use crate::{rng::sample_rng, SamplingParams, Spread};

/// A ray's angular offset from the cone axis, in radians.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConeOffset {
    /// R_s, the angle between the ray and the gaze direction, in [0, R_f / 2).
    pub eccentricity: f64,
    /// R_r, the roll about the gaze direction, in [0, 2 pi).
    pub roll: f64,
}

/// Uniform in (0, 1]: safe for `ln`.
#[inline]
fn open_unit<R: Rng>(rng: &mut R) -> f64 {
    1.0 - rng.random::<f64>()
}

/// Draws one offset. `HalfNormal` is Eq. 1: `R_s = sigma_1 sqrt(-2 ln u1) sin(2 pi u2)`, taken
/// in absolute value and redrawn while `>= R_f / 2`; roll `R_r ~ U[0, 2 pi)`. `Bivariate`
/// draws the 2-D offset from an isotropic Gaussian and redraws outside the cone.
pub fn draw_offset<R: Rng>(rng: &mut R, params: &SamplingParams) -> ConeOffset {
    let sigma = params.sigma().to_radians();
    let max = (params.view_cone_deg / 2.0).to_radians();
    match params.spread {
        Spread::HalfNormal => loop {
            let (u1, u2) = (open_unit(rng), rng.random::<f64>());
            let rs = (sigma * (-2.0 * u1.ln()).sqrt() * (TAU * u2).sin()).abs();
            if rs < max {
                let roll = rng.random::<f64>() * TAU;
                return ConeOffset {
                    eccentricity: rs,
                    roll,
                };
            }
        },
        Spread::Bivariate => loop {
            let (u1, u2) = (open_unit(rng), rng.random::<f64>());
            let r = sigma * (-2.0 * u1.ln()).sqrt();
            let (x, y) = (r * (TAU * u2).cos(), r * (TAU * u2).sin());
            let e = x.hypot(y);
            if e < max {
                return ConeOffset {
                    eccentricity: e,
                    roll: y.atan2(x).rem_euclid(TAU),
                };
            }
        },
    }
}

/// Eq. 4: `d_N = M_C M_R M_S d_0` with `d_0 = (0, 0, 1)`: tilt by R_s about x (M_S), roll by
/// R_r about z (M_R), then align z with the unit gaze direction (`align` = M_C).
#[inline]
pub fn ray_direction(align: DQuat, offset: ConeOffset) -> DVec3 {
    let m_s = DQuat::from_rotation_x(offset.eccentricity);
    let m_r = DQuat::from_rotation_z(offset.roll);
    align * (m_r * (m_s * DVec3::Z))
}

/// M_C: the rotation taking (0, 0, 1) to the unit vector `gaze`.
#[inline]
pub fn align_to(gaze: DVec3) -> DQuat {
    DQuat::from_rotation_arc(DVec3::Z, gaze)
}

/// Replaces `out` with the directions of gaze sample `s`: [`bundle`] drawn from the sample's
/// own random stream ([`sample_rng`] of the seed, subject and sample index), so that they do not
/// depend on the order or the thread in which samples are cast.
pub fn sample_bundle(s: &MeshRay, params: &SamplingParams, out: &mut Vec<DVec3>) {
    out.clear();
    let mut rng = sample_rng(params.seed, s.subject, s.index);
    bundle(s.ray.direction, params, &mut rng, out);
}

/// Appends the `params.rays()` directions of one gaze sample to `out`: the gaze direction
/// itself for SRS, the Eq. 4 bundle for VCS.
pub fn bundle<R: Rng>(gaze: DVec3, params: &SamplingParams, rng: &mut R, out: &mut Vec<DVec3>) {
    match params.strategy {
        crate::Strategy::Srs => out.push(gaze),
        crate::Strategy::Vcs => {
            let align = align_to(gaze);
            out.extend(
                (0..params.rays_per_sample).map(|_| ray_direction(align, draw_offset(rng, params))),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::sample_rng;
    use crate::Strategy;

    #[test]
    fn bundle_directions_are_unit_and_inside_the_cone() {
        let params = SamplingParams::default();
        let gaze = DVec3::new(0.3, -0.5, 0.8).normalize();
        let mut rng = sample_rng(7, 0, 0);
        let mut out = Vec::new();
        for _ in 0..200 {
            bundle(gaze, &params, &mut rng, &mut out);
        }
        assert_eq!(out.len(), 200 * 100);
        let half = 2.5f64.to_radians();
        for d in &out {
            assert!((d.length() - 1.0).abs() < 1e-12);
            assert!(d.dot(gaze).clamp(-1.0, 1.0).acos() < half + 1e-12);
        }
        let srs = SamplingParams {
            strategy: Strategy::Srs,
            ..Default::default()
        };
        let mut one = Vec::new();
        bundle(gaze, &srs, &mut rng, &mut one);
        assert_eq!(one, vec![gaze]);
    }

    #[test]
    fn eq4_tilts_then_rolls_then_aligns() {
        let off = ConeOffset {
            eccentricity: 0.1,
            roll: std::f64::consts::FRAC_PI_2,
        };
        // Tilt about x sends z towards -y; a roll of 90 deg about z sends -y to +x.
        let d = ray_direction(DQuat::IDENTITY, off);
        assert!((d - DVec3::new(0.1f64.sin(), 0.0, 0.1f64.cos())).length() < 1e-12);
        let g = DVec3::new(1.0, 0.0, 0.0);
        let d = ray_direction(align_to(g), off);
        assert!((d.dot(g) - 0.1f64.cos()).abs() < 1e-12);
    }

    #[test]
    fn bivariate_eccentricity_is_rayleigh() {
        // With a wide cone the truncation is negligible: E[e] = sigma sqrt(pi / 2).
        let params = SamplingParams {
            spread: Spread::Bivariate,
            view_cone_deg: 60.0,
            sigma_deg: Some(2.0),
            ..Default::default()
        };
        let mut rng = sample_rng(1, 0, 0);
        let n = 20_000;
        let mean: f64 = (0..n)
            .map(|_| draw_offset(&mut rng, &params).eccentricity)
            .sum::<f64>()
            / n as f64;
        let expected = 2f64.to_radians() * (std::f64::consts::PI / 2.0).sqrt();
        assert!((mean / expected - 1.0).abs() < 0.02, "{mean} vs {expected}");
    }
}
