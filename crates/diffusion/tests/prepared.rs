//! One `PreparedDiffusion` reused for many maps: each map equals a fresh `diffuse` bit for bit,
//! in any order, in parallel, on analytic meshes (a plane, a sphere, two plates with a gap).

use meshgaze_diffusion::{diffuse, DiffusionParams, HcdMode, Method, PreparedDiffusion};
use meshgaze_mesh::{procedural, Mesh, Topology};
use proptest::prelude::*;
use rayon::prelude::*;

const KERNELS: [(Method, HcdMode); 4] = [
    (Method::Direct, HcdMode::Geodesic),
    (Method::Euclidean, HcdMode::Geodesic),
    (Method::Hcd, HcdMode::Geodesic),
    (Method::Hcd, HcdMode::Heat),
];

fn params(method: Method, hcd_mode: HcdMode) -> DiffusionParams {
    DiffusionParams {
        method,
        hcd_mode,
        ..Default::default()
    }
}

/// Hit sets of several kinds: dense (more than half the faces: the heat mode then solves on the
/// whole mesh, with the operator it keeps), sparse (a restricted support), one face, none.
fn hit_sets(faces: usize) -> Vec<Vec<f64>> {
    let dense: Vec<f64> = (0..faces).map(|f| ((f * 7) % 5) as f64).collect();
    let mut sparse = vec![0.0; faces];
    for k in 0..6 {
        sparse[(k * 131 + 17) % faces] = 1.0 + k as f64;
    }
    let mut one = vec![0.0; faces];
    one[faces / 2] = 1.0;
    let dense_again: Vec<f64> = (0..faces).map(|f| ((f * 3) % 4) as f64).collect();
    vec![dense, sparse, one, vec![0.0; faces], dense_again]
}

fn meshes() -> Vec<(&'static str, Mesh)> {
    vec![
        ("plane", procedural::grid_plane(1.0, 40)),
        ("sphere", procedural::icosphere(1.0, 3)),
        ("plates", procedural::parallel_plates(1.0, 30, 0.01)),
    ]
}

#[test]
fn a_reused_kernel_gives_each_map_bit_for_bit_in_any_order_and_in_parallel() {
    for (name, mesh) in meshes() {
        let topo = Topology::build(&mesh);
        let sets = hit_sets(mesh.faces.len());
        for (method, mode) in KERNELS {
            let p = params(method, mode);
            let fresh: Vec<Vec<f64>> = sets.iter().map(|h| diffuse(&mesh, &topo, h, &p)).collect();
            assert!(fresh[0].iter().any(|&v| v > 0.0), "{name} {method:?}");
            let prepared = PreparedDiffusion::new(&mesh, &topo, &p);
            assert_eq!(prepared.params(), &p);
            // Forwards, backwards, twice: the kept state changes nothing.
            for (k, hits) in sets.iter().enumerate().chain(sets.iter().enumerate().rev()) {
                assert_eq!(
                    prepared.diffuse(hits),
                    fresh[k],
                    "{name} {method:?}/{mode:?} set {k}"
                );
            }
            let prepared = PreparedDiffusion::new(&mesh, &topo, &p);
            let parallel: Vec<Vec<f64>> = sets
                .par_iter()
                .chain(sets.par_iter())
                .map(|h| prepared.diffuse(h))
                .collect();
            for (k, map) in parallel.iter().enumerate() {
                assert_eq!(
                    map,
                    &fresh[k % sets.len()],
                    "{name} {method:?}/{mode:?} parallel {k}"
                );
            }
        }
    }
}

#[test]
fn a_reused_kernel_never_crosses_the_gap_between_plates() {
    // Two 1 x 1 plates 0.01 apart; dense hits on the lower plate only.
    let mesh = procedural::parallel_plates(1.0, 30, 0.01);
    let topo = Topology::build(&mesh);
    let z: Vec<f32> = mesh.face_centroids().iter().map(|c| c.z).collect();
    let low = z.iter().cloned().fold(f32::INFINITY, f32::min);
    let lower: Vec<bool> = z.iter().map(|&z| z < low + 0.005).collect();
    assert!(lower.iter().any(|&l| l) && lower.iter().any(|&l| !l));
    let hits: Vec<f64> = lower.iter().map(|&l| if l { 1.0 } else { 0.0 }).collect();
    for mode in [HcdMode::Geodesic, HcdMode::Heat] {
        let prepared = PreparedDiffusion::new(&mesh, &topo, &params(Method::Hcd, mode));
        for _ in 0..2 {
            let s = prepared.diffuse(&hits);
            let peak = s.iter().cloned().fold(0.0, f64::max);
            let across = s
                .iter()
                .zip(&lower)
                .filter(|(_, &l)| !l)
                .map(|(v, _)| *v)
                .fold(0.0, f64::max);
            assert!(peak > 0.5, "{mode:?}: {peak}");
            assert!(across < 1e-6 * peak, "{mode:?}: {across} across the gap");
        }
    }
}

/// Where Eq. 9 is linear in the hits (Euclidean, Direct, heat on a fixed operator), a reused
/// kernel is too: the map of a sum is the sum of the maps.
#[test]
fn maps_of_a_reused_kernel_add_where_the_kernel_is_linear() {
    let mesh = procedural::icosphere(1.0, 3);
    let topo = Topology::build(&mesh);
    let nf = mesh.faces.len();
    // Dense sets (the heat mode solves on the whole mesh for each and for their sum).
    let a: Vec<f64> = (0..nf).map(|f| (f % 3) as f64).collect();
    let b: Vec<f64> = (0..nf).map(|f| ((f + 1) % 2) as f64).collect();
    let sum: Vec<f64> = a.iter().zip(&b).map(|(x, y)| x + y).collect();
    for (method, mode) in [
        (Method::Direct, HcdMode::Geodesic),
        (Method::Euclidean, HcdMode::Geodesic),
        (Method::Hcd, HcdMode::Heat),
    ] {
        let prepared = PreparedDiffusion::new(&mesh, &topo, &params(method, mode));
        let (sa, sb, ss) = (
            prepared.diffuse(&a),
            prepared.diffuse(&b),
            prepared.diffuse(&sum),
        );
        let peak = ss.iter().cloned().fold(0.0, f64::max);
        let worst = ss
            .iter()
            .zip(sa.iter().zip(&sb))
            .map(|(s, (x, y))| (s - x - y).abs())
            .fold(0.0, f64::max);
        // The Euclidean sum runs in single precision (1e-6 of the peak); the heat mode's kernel
        // masses take the flat-surface value on a closed sphere, so its sum holds to rounding.
        let tolerance = match method {
            Method::Euclidean => 1e-6,
            _ => 1e-9,
        };
        assert!(
            worst <= tolerance * peak,
            "{method:?}/{mode:?}: {worst} of {peak}"
        );
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    #[test]
    fn random_hits_on_a_reused_kernel_equal_fresh_maps(
        seeds in proptest::collection::vec((0usize..1280, 1u32..5), 1..80),
        kernel in 0usize..4,
    ) {
        let mesh = procedural::icosphere(1.0, 3);
        let topo = Topology::build(&mesh);
        let (method, mode) = KERNELS[kernel];
        let p = params(method, mode);
        let prepared = PreparedDiffusion::new(&mesh, &topo, &p);
        let mut hits = vec![0.0; mesh.faces.len()];
        for &(f, n) in &seeds {
            hits[f % mesh.faces.len()] += n as f64;
        }
        // A dense map first, so the heat mode's kept operator is in use.
        let dense: Vec<f64> = (0..mesh.faces.len()).map(|f| (f % 2) as f64).collect();
        prop_assert_eq!(prepared.diffuse(&dense), diffuse(&mesh, &topo, &dense, &p));
        prop_assert_eq!(prepared.diffuse(&hits), diffuse(&mesh, &topo, &hits, &p));
    }
}
