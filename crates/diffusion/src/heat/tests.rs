//! Tests of the heat mode: analytic cases, the kernel mass, the integrators, the support, the
//! solvers and independence of the thread count.

use super::*;
use crate::reference::kernel_mass_fine;
use crate::sparse::cholesky::Cholesky;
use crate::test_support::{max_abs_diff, nearest_face, Rng};

/// The heat mode with a choice of restricting to the support and of integrator.
fn diffuse_with(
    m: &Mesh,
    t: &Topology,
    restrict: bool,
    v: &[f64],
    s: f64,
    i: Integrator,
) -> Vec<f64> {
    let options = HeatOptions {
        restrict,
        integrator: i,
        mass: kernel_mass,
    };
    diffuse_with_options(m, t, v, s, options, None, &|_, _| {})
}

/// The heat mode as [`crate::diffuse`] runs it.
fn heat_diffuse(m: &Mesh, t: &Topology, v: &[f64], s: f64, steps: u32) -> Vec<f64> {
    diffuse_with_options(m, t, v, s, HeatOptions::fitted(steps), None, &|_, _| {})
}

/// The faces within 4 sigma of a hit (`distance(f)`) and, beside their values in `out`, Eq. 9's
/// Gaussian there.
fn near_gaussian(out: &[f64], distance: impl Fn(usize) -> f64, sigma: f64) -> (Vec<f64>, Vec<f64>) {
    (0..out.len())
        .filter_map(|f| {
            let d = distance(f);
            (d < 4.0 * sigma).then(|| (out[f], (-d * d / (2.0 * sigma * sigma)).exp()))
        })
        .unzip()
}
use glam::Vec3;
use meshgaze_mesh::procedural::{demo_scene, grid_plane, icosphere, parallel_plates, u_strip};
use std::path::Path;

/// One hit at the centre of a flat square: heat map vs the analytic Gaussian of the centroid
/// distance, within 4 sigma. Returns (CC, max |error| / 1, peak at the hit face).
fn flat_single_hit(integrator: Integrator) -> (f64, f64, f64) {
    let mesh = grid_plane(1.0, 200);
    let sigma = 0.02 * mesh.aabb_diagonal() as f64;
    let hit = nearest_face(&mesh, Vec3::ZERO);
    let mut raw = vec![0.0; mesh.faces.len()];
    raw[hit] = 1.0;
    let out = diffuse_with(
        &mesh,
        &Topology::build(&mesh),
        false,
        &raw,
        sigma,
        integrator,
    );
    let centroids = mesh.face_centroids();
    let (h, g) = near_gaussian(
        &out,
        |f| centroids[f].distance(centroids[hit]) as f64,
        sigma,
    );
    let max_err = max_abs_diff(&h, &g);
    (
        meshgaze_metrics::cc(&h, &g).unwrap_or(f64::NAN),
        max_err,
        out[hit],
    )
}

#[test]
fn heat_flat_single_hit_matches_the_gaussian_and_its_scale() {
    let mesh = grid_plane(1.0, 200);
    let topo = Topology::build(&mesh);
    let sigma = 0.02 * mesh.aabb_diagonal() as f64;
    let hit = nearest_face(&mesh, Vec3::ZERO);
    let mut raw = vec![0.0; mesh.faces.len()];
    raw[hit] = 1.0;
    let out = heat_diffuse(&mesh, &topo, &raw, sigma, 4);
    let (cc, max_err, peak) = flat_single_hit(Integrator::Fitted(4));
    println!("flat: CC {cc:.5}, peak {peak:.4}, max error {max_err:.4}");
    assert!(cc > 0.99, "CC {cc}");
    assert!((peak - 1.0).abs() < 0.15, "peak {peak}");
    assert!(max_err < 0.15, "max error {max_err}");
    // The support-restricted solve (heat_diffuse) agrees with the whole-mesh one.
    assert!(
        (out[hit] - peak).abs() < 1e-5 * peak,
        "{} vs {peak}",
        out[hit]
    );
    // Mass: sum S_diff * area = 2 pi sigma^2 per hit (the border is 17 sigma away).
    let areas = mesh.face_areas();
    let total: f64 = out.iter().zip(&areas).map(|(v, a)| v * a).sum();
    let expected = std::f64::consts::TAU * sigma * sigma;
    assert!(
        (total / expected - 1.0).abs() < 0.01,
        "{total} vs {expected}"
    );
}

/// The kernel mass from cells of side sigma / 2 with second moments against the sum over
/// cells of side sigma / 4 (the previous method): within 1% of `2 pi sigma^2` on a plane
/// (interior and boundary), a sphere, a thin tube, the demo scene and the real meshes of
/// `../shared/meshes` when present, with dense hits.
#[test]
fn heat_kernel_mass_matches_the_fine_sum() {
    let check = |name: &str, mesh: &Mesh, sigma: f64, every: usize| {
        let topo = Topology::build(mesh);
        let nf = mesh.faces.len();
        let raw: Vec<f64> = (0..nf)
            .map(|f| {
                if f % every == 0 {
                    1.0 + (f % 3) as f64
                } else {
                    0.0
                }
            })
            .collect();
        let hits = Hits {
            mesh,
            topology: &topo,
            values: &raw,
            sigma,
        };
        let coarse = kernel_mass(&hits);
        let fine = kernel_mass_fine(&hits);
        let flat = std::f64::consts::TAU * sigma * sigma;
        let (mut worst, mut sum, mut n) = (0.0f64, 0.0, 0);
        for f in 0..nf {
            if raw[f] != 0.0 {
                let e = (coarse[f] - fine[f]).abs() / flat;
                worst = worst.max(e);
                sum += e;
                n += 1;
            } else {
                assert_eq!(coarse[f], 0.0);
            }
        }
        println!(
            "{name}: {n} hit faces, Z difference mean {:.2e}, max {worst:.2e} of 2 pi sigma^2",
            sum / n.max(1) as f64
        );
        assert!(worst < 0.01, "{name}: {worst}");
    };
    let plane = grid_plane(1.0, 200);
    check("plane", &plane, 0.02 * plane.aabb_diagonal() as f64, 1);
    let sphere = icosphere(1.0, 5);
    check("sphere", &sphere, 0.02 * sphere.aabb_diagonal() as f64, 1);
    let tube = meshgaze_mesh::procedural::cylinder(0.0025, 0.5, 16, 500);
    check("thin tube", &tube, 0.02, 1);
    let scene = demo_scene();
    check("demo scene", &scene, 0.02 * scene.aabb_diagonal() as f64, 2);
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/meshes");
    for name in [
        "lt100k/spot/spot.obj",
        "lt100k/armadillo_29k.ply",
        "200k_300k/igea.ply",
    ] {
        let path = root.join(name);
        let Ok(prepared) = meshgaze_mesh::PreparedMesh::open(&path, &Default::default()) else {
            println!("skipping {name}");
            continue;
        };
        let mesh = &prepared.mesh;
        check(name, mesh, 0.02 * mesh.aabb_diagonal() as f64, 1);
    }
}

/// Fitted resolvent polynomial vs backward Euler with the same number of solves: the table
/// behind the default `heat_steps`; fails if the fit is not better than backward Euler.
/// Eq. 9 at its own face is 1 per hit wherever the hit is; the normalised heat kernel alone
/// would give about 2 at a boundary, 8 on a sphere of radius sigma / 4 and 3 on a tube of
/// radius sigma / 8. The kernel mass Z keeps the scale.
#[test]
fn heat_keeps_eq9s_scale_at_boundaries_small_parts_and_thin_tubes() {
    let single = |mesh: &Mesh, hit: usize, sigma: f64| {
        let topo = Topology::build(mesh);
        let mut raw = vec![0.0; mesh.faces.len()];
        raw[hit] = 1.0;
        heat_diffuse(mesh, &topo, &raw, sigma, 4)
    };
    // Boundary: a hit on the edge of a square.
    let mesh = grid_plane(1.0, 200);
    let sigma = 0.02 * mesh.aabb_diagonal() as f64;
    let hit = nearest_face(&mesh, Vec3::new(0.0, -0.5, 0.0));
    let out = single(&mesh, hit, sigma);
    let c = mesh.face_centroids();
    let (h, g) = near_gaussian(&out, |f| c[f].distance(c[hit]) as f64, sigma);
    let cc = meshgaze_metrics::cc(&h, &g).unwrap_or(f64::NAN);
    println!("boundary: peak {:.4}, CC {cc:.5}", out[hit]);
    assert!(
        (out[hit] - 1.0).abs() < 0.15 && cc > 0.99,
        "boundary: peak {}, CC {cc}",
        out[hit]
    );

    // A part smaller than the kernel: a sphere of radius sigma / 4.
    let sigma = 0.02;
    let mesh = icosphere(0.25 * sigma as f32, 3);
    let hit = 0;
    let out = single(&mesh, hit, sigma);
    let c = mesh.face_centroids();
    let dir = c[hit].normalize().as_dvec3();
    let worst = c
        .iter()
        .zip(&out)
        .map(|(x, v)| {
            let gd = 0.25 * sigma * x.normalize().as_dvec3().dot(dir).clamp(-1.0, 1.0).acos();
            (v / (-gd * gd / (2.0 * sigma * sigma)).exp() - 1.0).abs()
        })
        .fold(0.0, f64::max);
    println!(
        "small sphere: peak {:.4}, worst ratio error {worst:.3}",
        out[hit]
    );
    // Heat evens out over so small a part (Eq. 9 falls to 0.73 at the far side): the scale
    // holds, the shape only roughly.
    assert!(
        (out[hit] - 1.0).abs() < 0.15,
        "small sphere: peak {}",
        out[hit]
    );
    assert!(worst < 0.35, "small sphere: {worst}");

    // A thin tube: radius sigma / 8; Eq. 9 is a Gaussian of the distance along it.
    let mesh = meshgaze_mesh::procedural::cylinder(0.125 * sigma as f32, 0.5, 16, 500);
    let hit = nearest_face(&mesh, Vec3::new(0.0025, 0.0, 0.25));
    let out = single(&mesh, hit, sigma);
    let c = mesh.face_centroids();
    let (h, g) = near_gaussian(&out, |f| (c[f].z - c[hit].z).abs() as f64, sigma);
    let cc = meshgaze_metrics::cc(&h, &g).unwrap_or(f64::NAN);
    println!("thin tube: peak {:.4}, CC {cc:.5}", out[hit]);
    assert!(
        (out[hit] - 1.0).abs() < 0.2 && cc > 0.98,
        "tube: peak {}, CC {cc}",
        out[hit]
    );
}

#[test]
fn heat_fitted_polynomial_beats_backward_euler() {
    println!("solves | fitted: CC, max err, peak | backward Euler: CC, max err, peak");
    for n in [1usize, 2, 3, 4, 6, 8] {
        let f = flat_single_hit(Integrator::Fitted(n));
        let b = flat_single_hit(Integrator::BackwardEuler(n));
        println!(
            "{n:6} | {:.5} {:.4} {:.4} | {:.5} {:.4} {:.4}",
            f.0, f.1, f.2, b.0, b.1, b.2
        );
        if n >= 3 {
            assert!(
                f.1 < 0.5 * b.1,
                "n = {n}: fitted {f:?}, backward Euler {b:?}"
            );
        }
    }
}

#[test]
fn heat_resolvent_polynomial_conserves_mass_and_has_no_source_spike() {
    for m in 2..=12 {
        let (a, c) = resolvent_polynomial(m);
        assert!(a > 0.0 && a.is_finite());
        let q1: f64 = c.iter().sum();
        let q0: f64 = c
            .iter()
            .enumerate()
            .map(|(k, c)| if k % 2 == 0 { *c } else { -c })
            .sum();
        assert!((q1 - 1.0).abs() < 1e-12 && q0.abs() < 1e-12, "m {m}: {c:?}");
    }
}

#[test]
fn heat_never_crosses_the_gap_between_parallel_plates() {
    let mesh = parallel_plates(1.0, 60, 0.01);
    let topo = Topology::build(&mesh);
    let sigma = 0.02 * mesh.aabb_diagonal() as f64;
    let half = mesh.faces.len() / 2;
    let mut rng = Rng::new(7);
    let mut raw = vec![0.0; mesh.faces.len()];
    let centroids = mesh.face_centroids();
    for _ in 0..200 {
        let f = rng.below(half);
        raw[f] += 1.0;
    }
    // Hits also right above the middle of the lower plate.
    raw[nearest_face(&mesh, Vec3::ZERO)] += 5.0;
    let areas = mesh.face_areas();
    // Both the whole-mesh solve and the support-restricted one.
    for restrict in [false, true] {
        let out = diffuse_with(&mesh, &topo, restrict, &raw, sigma, Integrator::Fitted(4));
        let mass = |r: std::ops::Range<usize>| r.map(|f| out[f] * areas[f]).sum::<f64>();
        let (upper, lower) = (mass(0..half), mass(half..out.len()));
        assert!(upper > 0.0);
        assert!(lower < 1e-6 * upper, "lower plate got {lower} of {upper}");
    }
    assert!(centroids[..half].iter().all(|c| c.z == 0.0));
}

#[test]
fn heat_stays_on_its_arm_of_a_u_strip() {
    // Arms 0.02 apart (about one sigma), 2 apart along the surface.
    let mesh = u_strip(1.0, 0.3, 0.02, 100);
    let topo = Topology::build(&mesh);
    let sigma = 0.02 * mesh.aabb_diagonal() as f64;
    let centroids = mesh.face_centroids();
    // Hits near the free end of the upper arm (x ~ 0.9, z > 0).
    let src = nearest_face(&mesh, Vec3::new(0.9, 0.0, 0.01));
    let facing = nearest_face(&mesh, Vec3::new(0.9, 0.0, -0.01));
    assert!(centroids[src].z > 0.0 && centroids[facing].z < 0.0);
    assert!(centroids[src].distance(centroids[facing]) < 0.03);
    let mut raw = vec![0.0; mesh.faces.len()];
    raw[src] = 10.0;
    for n in topo.face_neighbors.row(src) {
        raw[n.face as usize] += 3.0;
    }
    for restrict in [false, true] {
        let out = diffuse_with(&mesh, &topo, restrict, &raw, sigma, Integrator::Fitted(4));
        let peak = out.iter().copied().fold(0.0, f64::max);
        assert!(peak > 1.0);
        // The whole lower arm beyond the bend region stays dark.
        let lower_max = centroids
            .iter()
            .zip(&out)
            .filter(|(c, _)| c.z < 0.0 && c.x > 0.5)
            .map(|(_, v)| *v)
            .fold(0.0, f64::max);
        let facing = out[facing];
        assert!(facing < 1e-6 * peak, "facing face {facing} of {peak}");
        assert!(lower_max < 1e-6 * peak, "lower arm {lower_max} of {peak}");
    }
}

#[test]
fn heat_restricted_to_the_support_matches_the_whole_mesh_solve() {
    let mesh = icosphere(1.0, 6);
    let topo = Topology::build(&mesh);
    let sigma = 0.02 * mesh.aabb_diagonal() as f64;
    let centroids = mesh.face_centroids();
    // A cluster of hits around one point, as from a few fixations.
    let mut rng = Rng::new(9);
    let mut raw = vec![0.0; mesh.faces.len()];
    let centre = Vec3::new(0.6, -0.3, 0.74).normalize();
    let near: Vec<usize> = (0..mesh.faces.len())
        .filter(|&f| centroids[f].distance(centre) < 0.15)
        .collect();
    for _ in 0..500 {
        raw[near[rng.below(near.len())]] += 1.0;
    }
    let Some(region) = support(&mesh, &raw, SUPPORT_SIGMAS * sigma) else {
        panic!("the support of a cluster should be small");
    };
    let inside = region.iter().filter(|&&r| r).count();
    assert!(inside < mesh.faces.len() / 4, "{inside} faces");
    let whole = diffuse_with(&mesh, &topo, false, &raw, sigma, Integrator::Fitted(4));
    let restricted = heat_diffuse(&mesh, &topo, &raw, sigma, 4);
    let peak = whole.iter().copied().fold(0.0, f64::max);
    let err = max_abs_diff(&whole, &restricted);
    println!(
        "support: {inside} of {} faces, max difference {:.2e} of the peak",
        mesh.faces.len(),
        err / peak
    );
    assert!(err < 1e-5 * peak, "max difference {err} vs peak {peak}");
}

#[test]
fn heat_on_a_sphere_follows_the_great_circle_gaussian() {
    let mesh = icosphere(1.0, 5);
    let topo = Topology::build(&mesh);
    let sigma = 0.02 * mesh.aabb_diagonal() as f64;
    let centroids = mesh.face_centroids();
    let hit = nearest_face(&mesh, Vec3::new(0.3, 0.5, 0.8).normalize());
    let mut raw = vec![0.0; mesh.faces.len()];
    raw[hit] = 1.0;
    let out = heat_diffuse(&mesh, &topo, &raw, sigma, 4);
    let dir = centroids[hit].normalize().as_dvec3();
    let great_circle = |f: usize| {
        let c = centroids[f].normalize().as_dvec3();
        c.dot(dir).clamp(-1.0, 1.0).acos()
    };
    let (h, g) = near_gaussian(&out, great_circle, sigma);
    let cc = meshgaze_metrics::cc(&h, &g).unwrap_or(f64::NAN);
    println!("sphere: CC {cc:.5}, peak {:.4}", out[hit]);
    assert!(cc > 0.99, "CC {cc}");
    assert!((out[hit] - 1.0).abs() < 0.2, "peak {}", out[hit]);
}

#[test]
fn heat_of_no_hits_is_zero_and_bad_input_stays_finite() {
    let mesh = grid_plane(1.0, 20);
    let topo = Topology::build(&mesh);
    let zero = heat_diffuse(&mesh, &topo, &vec![0.0; mesh.faces.len()], 0.03, 4);
    assert!(zero.iter().all(|&v| v == 0.0));
    // Too short, NaN and infinite input: treated as 0, nothing panics.
    let mut raw = vec![0.0; 10];
    raw[3] = f64::NAN;
    raw[4] = f64::INFINITY;
    raw[5] = 2.0;
    let out = heat_diffuse(&mesh, &topo, &raw, 0.03, 4);
    assert_eq!(out.len(), mesh.faces.len());
    assert!(out.iter().all(|v| v.is_finite() && *v >= 0.0));
    assert!(out[5] > 0.0);
    // sigma 0: the delta kernel.
    let delta = heat_diffuse(&mesh, &topo, &raw, 0.0, 4);
    assert_eq!(delta[5], 2.0);
    assert_eq!(delta[3], 0.0);
}

#[test]
fn heat_handles_degenerate_faces_and_keeps_components_apart() {
    let mut mesh = demo_scene();
    let n0 = mesh.positions.len() as u32;
    // A repeated-vertex face on existing vertices, a zero-area (collinear) face on new
    // vertices, a sliver, and an isolated vertex.
    mesh.faces.push([0, 0, 1]);
    mesh.positions.extend([
        Vec3::new(2.0, 0.0, 0.0),
        Vec3::new(2.1, 0.0, 0.0),
        Vec3::new(2.2, 0.0, 0.0),
        Vec3::new(3.0, 0.0, 0.0),
        Vec3::new(3.1, 0.0, 0.0),
        Vec3::new(3.05, 1e-9, 0.0),
        Vec3::new(9.0, 9.0, 9.0),
    ]);
    mesh.faces.push([n0, n0 + 1, n0 + 2]);
    mesh.faces.push([n0 + 3, n0 + 4, n0 + 5]);
    let topo = Topology::build(&mesh);
    let sigma = 0.02 * mesh.aabb_diagonal() as f64;
    let nf = mesh.faces.len();
    let comp = &topo.face_component;
    // Hits everywhere, degenerate faces included: all finite.
    let mut rng = Rng::new(3);
    let mut raw = vec![0.0; nf];
    for _ in 0..5000 {
        raw[rng.below(nf)] += 1.0;
    }
    raw[nf - 3..].iter_mut().for_each(|v| *v = 4.0);
    let out = heat_diffuse(&mesh, &topo, &raw, sigma, 4);
    assert!(out.iter().all(|v| v.is_finite() && *v >= 0.0));
    // Hits on one component only (the upper stacked plate's): no other component gets any.
    let target = comp[nf - 4 - 900]; // a face of the last plate pair (30 x 30 x 2 per plate)
    let mut raw = vec![0.0; nf];
    for f in 0..nf {
        if comp[f] == target && rng.below(10) == 0 {
            raw[f] = 1.0;
        }
    }
    let out = heat_diffuse(&mesh, &topo, &raw, sigma, 4);
    let inside: f64 = (0..nf).filter(|&f| comp[f] == target).map(|f| out[f]).sum();
    let outside = (0..nf)
        .filter(|&f| comp[f] != target)
        .map(|f| out[f])
        .fold(0.0, f64::max);
    assert!(inside > 0.0);
    assert_eq!(outside, 0.0, "signal crossed components");
}

#[test]
fn heat_does_not_pass_through_a_vertex_shared_by_two_components() {
    // Two squares touching at one corner (a bow-tie): two components for the face
    // adjacency, one vertex for a naive Laplacian.
    let mut mesh = grid_plane(0.2, 10);
    let corner = mesh.positions.len() as u32 - 1; // (+0.1, +0.1)
    let other =
        grid_plane(0.2, 10).transformed(1.0, glam::Quat::IDENTITY, Vec3::new(0.2, 0.2, 0.0));
    let base = mesh.positions.len() as u32;
    mesh.append(&other);
    for face in mesh.faces.iter_mut().skip(200) {
        for v in face.iter_mut() {
            if *v == base {
                *v = corner; // the other square's (-0.1, -0.1) corner, welded
            }
        }
    }
    let topo = Topology::build(&mesh);
    assert_eq!(topo.stats.components, 2);
    let mut raw = vec![0.0; mesh.faces.len()];
    raw[199] = 5.0; // the first square's face at the shared corner
    let out = heat_diffuse(&mesh, &topo, &raw, 0.02, 4);
    assert!(out[199] > 0.1);
    assert!(
        out[200..].iter().all(|&v| v == 0.0),
        "heat crossed the shared vertex"
    );
}

#[test]
fn heat_cholesky_and_cg_solve_the_same_system() {
    let mesh = icosphere(1.0, 3);
    let system = CotanLaplacian::assemble(&mesh, &[], None);
    let matrix = system.shifted(0.01);
    let (offsets, adjacency) = matrix.graph();
    let order = nested_dissection(&offsets, &adjacency, &mesh.positions);
    let Some(llt) = Cholesky::factorize(&matrix, &order) else {
        panic!("the SPD matrix did not factorise");
    };
    let mut rng = Rng::new(11);
    let b: Vec<f64> = (0..system.lumped_mass.len())
        .map(|_| rng.below(1000) as f64 / 1000.0)
        .collect();
    let (mut x1, mut x2) = (b.clone(), b.clone());
    Solver::Cholesky(Box::new(llt)).solve(&mut x1);
    crate::sparse::cg::solve(&matrix, &mut x2);
    let err = max_abs_diff(&x1, &x2);
    let scale = x1.iter().map(|v| v.abs()).fold(0.0, f64::max);
    assert!(err < 1e-8 * scale, "{err} vs {scale}");
    // And the solution solves the system.
    let res = matrix.residual(&x1, &b);
    assert!(res < 1e-10, "residual {res}");
}

#[test]
fn heat_does_not_depend_on_the_thread_count() {
    let mesh = icosphere(1.0, 5);
    let topo = Topology::build(&mesh);
    let mut rng = Rng::new(13);
    let mut raw = vec![0.0; mesh.faces.len()];
    for _ in 0..3000 {
        raw[rng.below(mesh.faces.len())] += 1.0;
    }
    let run = |threads: usize| {
        let Ok(pool) = rayon::ThreadPoolBuilder::new().num_threads(threads).build() else {
            panic!("no thread pool");
        };
        pool.install(|| heat_diffuse(&mesh, &topo, &raw, 0.05, 4))
    };
    let one = run(1);
    assert!(one.iter().any(|&v| v > 0.0));
    assert_eq!(one, run(2));
    assert_eq!(one, run(3));
}
