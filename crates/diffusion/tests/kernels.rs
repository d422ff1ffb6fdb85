//! Eq. 9 on analytic cases: a plane, two plates with a gap, a folded strip, a sphere.

use glam::DVec3;
use meshgaze_diffusion::{diffuse, DiffusionParams, HcdMode, Method};
use meshgaze_mesh::{procedural, Mesh, Topology};

fn params(method: Method, mode: HcdMode) -> DiffusionParams {
    DiffusionParams {
        method,
        hcd_mode: mode,
        ..Default::default()
    }
}

/// One hit on the middle face of a fine square.
fn plane_with_one_hit() -> (Mesh, Topology, Vec<f64>, usize) {
    let n = 150;
    let m = procedural::grid_plane(1.0, n);
    let t = Topology::build(&m);
    let src = 2 * ((n / 2) * n + n / 2);
    let mut hits = vec![0.0; m.faces.len()];
    hits[src] = 1.0;
    (m, t, hits, src)
}

#[test]
fn flat_square_matches_the_analytic_gaussian_and_is_zero_beyond_3_sigma() {
    let (m, t, hits, src) = plane_with_one_hit();
    let sigma = 0.02 * m.aabb_diagonal() as f64;
    let c = m.face_centroids();
    let d: Vec<f64> = c.iter().map(|p| (*p - c[src]).length() as f64).collect();
    let analytic: Vec<f64> = d
        .iter()
        .map(|d| (-d * d / (2.0 * sigma * sigma)).exp())
        .collect();
    for (method, mode) in [
        (Method::Hcd, HcdMode::Geodesic),
        (Method::Hcd, HcdMode::Heat),
        (Method::Euclidean, HcdMode::Geodesic),
    ] {
        let s = diffuse(&m, &t, &hits, &params(method, mode));
        let near: Vec<usize> = (0..d.len()).filter(|&f| d[f] < 4.0 * sigma).collect();
        let a: Vec<f64> = near.iter().map(|&f| analytic[f]).collect();
        let b: Vec<f64> = near.iter().map(|&f| s[f]).collect();
        let cc = meshgaze_metrics::cc(&a, &b).unwrap_or(f64::NAN);
        assert!(cc > 0.99, "{method:?}/{mode:?}: CC = {cc}");
        if mode == HcdMode::Geodesic {
            // Graph distances are never shorter than straight lines: nothing past 3 sigma.
            for f in 0..d.len() {
                if d[f] > 3.0 * sigma * 1.0001 {
                    assert_eq!(s[f], 0.0, "{method:?}: face {f} at {} sigma", d[f] / sigma);
                }
            }
            assert!((s[src] - 1.0).abs() < 1e-12, "peak of a unit hit is 1");
        }
    }
}

#[test]
fn hcd_never_crosses_the_gap_between_parallel_plates_euclidean_leaks() {
    let m = procedural::parallel_plates(1.0, 80, 0.01);
    let t = Topology::build(&m);
    let half = m.faces.len() / 2;
    let mut hits = vec![0.0; m.faces.len()];
    for f in (0..half).step_by(97) {
        hits[f] = 1.0 + (f % 5) as f64;
    }
    let lower_share = |s: &[f64]| s[half..].iter().sum::<f64>() / s.iter().sum::<f64>();
    for mode in [HcdMode::Geodesic, HcdMode::Heat] {
        let s = diffuse(&m, &t, &hits, &params(Method::Hcd, mode));
        assert!(lower_share(&s) < 1e-6, "{mode:?}: {}", lower_share(&s));
    }
    let e = diffuse(&m, &t, &hits, &params(Method::Euclidean, HcdMode::Geodesic));
    assert!(
        lower_share(&e) > 0.3,
        "Euclidean leaks: {}",
        lower_share(&e)
    );
}

#[test]
fn folded_strip_arms_stay_apart() {
    // Arms 0.02 apart (closer than 3 sigma), 1.0 long: far apart along the surface.
    let m = procedural::u_strip(1.0, 0.2, 0.02, 100);
    let t = Topology::build(&m);
    let c = m.face_centroids();
    // Hits near the free end of the upper arm (z > 0, x near 1).
    let hits: Vec<f64> = c
        .iter()
        .map(|p| {
            if p.z > 0.0 && p.x > 0.9 && p.x < 0.92 {
                1.0
            } else {
                0.0
            }
        })
        .collect();
    let lower = |s: &[f64]| {
        (0..s.len())
            .filter(|&f| c[f].z < 0.0 && c[f].x > 0.5)
            .map(|f| s[f])
            .sum::<f64>()
            / s.iter().sum::<f64>()
    };
    for mode in [HcdMode::Geodesic, HcdMode::Heat] {
        let s = diffuse(&m, &t, &hits, &params(Method::Hcd, mode));
        assert!(lower(&s) < 1e-6, "{mode:?}: {}", lower(&s));
    }
    let e = diffuse(&m, &t, &hits, &params(Method::Euclidean, HcdMode::Geodesic));
    assert!(lower(&e) > 0.2, "Euclidean leaks: {}", lower(&e));
}

#[test]
fn zero_hits_give_zeros_and_direct_is_identity() {
    let m = procedural::demo_scene();
    let t = Topology::build(&m);
    let zeros = vec![0.0; m.faces.len()];
    for (method, mode) in [
        (Method::Hcd, HcdMode::Geodesic),
        (Method::Hcd, HcdMode::Heat),
        (Method::Euclidean, HcdMode::Geodesic),
        (Method::Direct, HcdMode::Geodesic),
    ] {
        let s = diffuse(&m, &t, &zeros, &params(method, mode));
        assert!(s.iter().all(|&v| v == 0.0), "{method:?}/{mode:?}");
    }
    let mut hits = zeros.clone();
    hits[5] = 3.0;
    assert_eq!(
        diffuse(&m, &t, &hits, &params(Method::Direct, HcdMode::Geodesic)),
        hits
    );
    let _ = DVec3::ZERO;
}
