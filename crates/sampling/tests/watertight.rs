//! Rays aimed exactly at shared edges and vertices, checked against geometric truth: a ray
//! from outside a closed convex mesh toward a point of its surface hits that point (at its
//! distance, on a face incident to it), and a ray toward an interior edge or vertex of an open
//! fan or strip hits one of the faces around it. The mesh coordinates are rotated `f32`
//! values, so the aimed-at points are not exactly on the rounded rays: the casts must still
//! find a face, whichever neighbour the rounding picks (Woop, Benthin and Wald 2013).

use std::collections::{HashMap, HashSet};

use glam::{DVec3, Quat, Vec3};
use meshgaze_mesh::{procedural, Mesh};
use meshgaze_sampling::{reference::CwbvhCaster, Caster, Hit};
use proptest::prelude::*;

/// Largest relative error allowed between a hit's distance and the aimed-at point's.
const DIST_TOL: f64 = 1e-4;

/// A point aimed at, and the faces whose closure contains it.
struct Target {
    point: DVec3,
    faces: HashSet<u32>,
}

/// Every vertex and every edge midpoint of `mesh` that lies inside it (on at least two faces,
/// so not on a boundary edge or boundary vertex of an open mesh), with its incident faces.
fn shared_targets(mesh: &Mesh) -> Vec<Target> {
    let mut edges: HashMap<(u32, u32), HashSet<u32>> = HashMap::new();
    let mut vertex_faces: HashMap<u32, HashSet<u32>> = HashMap::new();
    for (f, tri) in mesh.faces.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            edges
                .entry((a.min(b), a.max(b)))
                .or_default()
                .insert(f as u32);
            vertex_faces.entry(a).or_default().insert(f as u32);
        }
    }
    let interior_vertex = |v: u32| {
        edges
            .iter()
            .filter(|((a, b), _)| *a == v || *b == v)
            .all(|(_, fs)| fs.len() == 2)
    };
    let p = |v: u32| mesh.positions[v as usize].as_dvec3();
    let mut out: Vec<Target> = edges
        .iter()
        .filter(|(_, fs)| fs.len() == 2)
        .map(|(&(a, b), fs)| Target {
            point: (p(a) + p(b)) * 0.5,
            faces: fs.clone(),
        })
        .collect();
    out.extend(
        vertex_faces
            .into_iter()
            .filter(|&(v, _)| interior_vertex(v))
            .map(|(v, fs)| Target {
                point: p(v),
                faces: fs,
            }),
    );
    out.sort_by(|a, b| a.point.to_array().partial_cmp(&b.point.to_array()).unwrap());
    out
}

/// Whether `hit`, of the ray from `o` toward `target`, is on one of its faces at its distance.
fn hits_target(o: DVec3, target: &Target, hit: Option<Hit>) -> bool {
    let dist = (target.point - o).length();
    hit.is_some_and(|h| {
        target.faces.contains(&h.face) && ((h.t as f64) / dist - 1.0).abs() < DIST_TOL
    })
}

/// Casts unit rays from `o` toward every target, as one bundle and one by one; returns the
/// number of targets each way misses.
fn count_slips(caster: &Caster, o: DVec3, targets: &[&Target]) -> (usize, usize) {
    let dirs: Vec<DVec3> = targets.iter().map(|t| (t.point - o).normalize()).collect();
    let mut hits = vec![None; dirs.len()];
    caster.cast_bundle(o, &dirs, &mut hits);
    let packet = targets
        .iter()
        .zip(&hits)
        .filter(|(t, &h)| !hits_target(o, t, h))
        .count();
    let single = targets
        .iter()
        .zip(&dirs)
        .filter(|(t, &d)| !hits_target(o, t, caster.closest_hit(o, d)))
        .count();
    (packet, single)
}

/// A viewpoint outside a unit sphere around `centre`, at distance 3 from it in direction
/// `eye_dir`, and the targets it sees well (within 60 degrees of `eye_dir` from the centre;
/// a point of the sphere is visible from there within 70.5 degrees, `acos(1 / 3)`).
fn visible(targets: &[Target], centre: DVec3, eye_dir: DVec3) -> (DVec3, Vec<&Target>) {
    let eye_dir = eye_dir.normalize();
    let seen = targets
        .iter()
        .filter(|t| (t.point - centre).normalize().dot(eye_dir) > 0.5)
        .collect();
    (centre + eye_dir * 3.0, seen)
}

/// Viewpoints spread over the sphere (no symmetry of the icosahedron).
fn eye_dirs() -> Vec<DVec3> {
    (0..12)
        .map(|i| {
            let a = i as f64 * 2.399_963_229_728_653; // golden angle, radians
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / 12.0;
            let r = (1.0 - z * z).sqrt();
            DVec3::new(r * a.cos(), r * a.sin(), z)
        })
        .collect()
}

#[test]
fn rays_at_the_vertices_and_edges_of_an_icosphere_never_pass_through() {
    // Subdivided four times (5,120 faces), then rotated and moved so that no coordinate is
    // special; the sphere stays centred at `centre` with radius about 1.
    let centre = Vec3::new(0.137, -0.291, 0.053);
    let rotation = Quat::from_euler(glam::EulerRot::XYZ, 0.3, 1.1, -0.7);
    let mesh = procedural::icosphere(1.0, 4).transformed(1.0, rotation, centre);
    let targets = shared_targets(&mesh);
    assert_eq!(
        targets.len(),
        5120 * 3 / 2 + 2562,
        "every edge and vertex is shared"
    );
    let caster = Caster::new(&mesh);
    let previous = CwbvhCaster::new(&mesh);
    let (mut aimed, mut previous_slips) = (0, 0);
    for eye_dir in eye_dirs() {
        let (eye, seen) = visible(&targets, centre.as_dvec3(), eye_dir);
        for chunk in seen.chunks(128) {
            assert_eq!(count_slips(&caster, eye, chunk), (0, 0), "from {eye}");
        }
        aimed += seen.len();
        previous_slips += seen
            .iter()
            .filter(|t| {
                let h = previous.closest_hit(eye, (t.point - eye).normalize());
                !hits_target(eye, t, h)
            })
            .count();
    }
    eprintln!("{aimed} rays; the previous caster misses the aimed-at point for {previous_slips}");
    assert!(aimed > 10_000, "{aimed} rays");
    // The same rays find gaps in the previous (Möller-Trumbore) test: the check can fail.
    assert!(
        previous_slips > 0,
        "previous caster: {previous_slips} slips"
    );
}

/// A fan of `n` triangles around a centre vertex, closed all the way round (so every spoke is
/// shared), or a strip of `n` triangles zig-zagging along x, in the plane z = 0 before
/// `rotation` and `offset`.
fn fan_or_strip(fan: bool, n: usize, rotation: Quat, offset: Vec3) -> Mesh {
    let (positions, faces): (Vec<Vec3>, Vec<[u32; 3]>) = if fan {
        let rim = (0..n).map(|i| {
            let a = i as f32 * std::f32::consts::TAU / n as f32;
            // Uneven radii: spokes of different lengths.
            Vec3::new(a.cos(), a.sin(), 0.0) * (0.7 + 0.3 * (i as f32 * 1.7).sin().abs())
        });
        let positions = std::iter::once(Vec3::ZERO).chain(rim).collect();
        let faces = (0..n as u32)
            .map(|i| [0, 1 + i, 1 + (i + 1) % n as u32])
            .collect();
        (positions, faces)
    } else {
        let positions = (0..n + 2)
            .map(|i| Vec3::new(i as f32 * 0.3, if i % 2 == 0 { 0.0 } else { 0.37 }, 0.0))
            .collect();
        let faces = (0..n as u32).map(|i| [i, i + 1, i + 2]).collect();
        (positions, faces)
    };
    Mesh {
        positions,
        faces,
        ..Default::default()
    }
    .transformed(1.0, rotation, offset)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn rays_at_shared_edges_of_fans_and_strips_hit_a_face_around_them(
        fan in any::<bool>(),
        n in 3usize..40,
        euler in (-3.2f32..3.2, -3.2f32..3.2, -3.2f32..3.2),
        offset in (-5.0f32..5.0, -5.0f32..5.0, -5.0f32..5.0),
        eye in (-1.0f64..1.0, -1.0f64..1.0, 0.5f64..4.0),
    ) {
        let rotation = Quat::from_euler(glam::EulerRot::XYZ, euler.0, euler.1, euler.2);
        let offset = Vec3::new(offset.0, offset.1, offset.2);
        let mesh = fan_or_strip(fan, n, rotation, offset);
        let targets = shared_targets(&mesh);
        prop_assert!(!targets.is_empty());
        let caster = Caster::new(&mesh);
        // The eye above the plane (or below it, by symmetry of the test).
        let eye = (rotation.as_dquat() * DVec3::new(eye.0, eye.1, eye.2)) + offset.as_dvec3();
        let all: Vec<&Target> = targets.iter().collect();
        prop_assert_eq!(count_slips(&caster, eye, &all), (0, 0));
        let below = 2.0 * offset.as_dvec3() - eye;
        prop_assert_eq!(count_slips(&caster, below, &all), (0, 0));
    }
}
