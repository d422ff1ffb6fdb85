//! Tests of the packet BVH against brute force and of its kernels against each other.

use glam::DVec3;
use meshgaze_core::lanes::{with_lanes, Avx2, Plain};
use meshgaze_mesh::{procedural, Mesh};
use obvhs::{bvh2::builder::build_bvh2_from_tris, triangle::Triangle, BvhBuildParams};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

use super::bundle::{Bundle, GROUPS};
use super::layout::{Node, EMPTY, RUN, W};
use super::{PacketBvh, MAX_PACKET};
use crate::test_support::{cone, watertight};

fn triangles(mesh: &Mesh) -> Vec<Triangle> {
    (0..mesh.faces.len())
        .map(|f| {
            let [a, b, c] = mesh.triangle(f);
            Triangle {
                v0: a.into(),
                v1: b.into(),
                v2: c.into(),
            }
        })
        .collect()
}

/// The casts return input triangle indices.
fn build(tris: &[Triangle], params: BvhBuildParams) -> PacketBvh {
    let ids: Vec<u32> = (0..tris.len() as u32).collect();
    PacketBvh::build(tris, &ids, params)
}

/// Every triangle tested with the scalar watertight test ([`watertight`]): the closest
/// `(index, t)` by the tie rule, written out on its own: at equal distances a front face
/// before a back face, then the smaller index.
fn brute_force(tris: &[Triangle], o: DVec3, d: DVec3) -> Option<(u32, f32)> {
    let mut best: Option<(u32, f32, bool)> = None;
    for (i, tri) in tris.iter().enumerate() {
        let (t, front) = watertight(tri, o, d);
        if t == f32::INFINITY {
            continue;
        }
        let better = match best {
            None => true,
            Some((_, bt, bfront)) => t < bt || (t == bt && front && !bfront),
        };
        if better {
            best = Some((i as u32, t, front));
        }
    }
    best.map(|(i, t, _)| (i, t))
}

/// The packet result for each ray is brute force's: the same distance, bit for bit, and the
/// same triangle, ties at shared edges and vertices included.
fn check_bundle(bvh: &PacketBvh, tris: &[Triangle], o: DVec3, dirs: &[DVec3]) {
    let mut got = vec![(0, 0.0); dirs.len()];
    let mut each = vec![(0, 0.0); dirs.len()];
    bvh.cast_packet(o, dirs, &mut got);
    bvh.cast_each(o, dirs, &mut each);
    // Limited to the median hit distance: the same hit up to it, a miss beyond.
    let mut ts: Vec<f32> = got.iter().map(|h| h.1).filter(|t| t.is_finite()).collect();
    ts.sort_by(f32::total_cmp);
    let limit = ts.get(ts.len() / 2).copied().unwrap_or(1.0);
    let mut within = vec![(0, 0.0); dirs.len()];
    bvh.cast_packet_within(o, dirs, limit, &mut within);
    for (i, (&w, &g)) in within.iter().zip(&got).enumerate() {
        let want = if g.1 <= limit {
            g
        } else {
            (u32::MAX, f32::INFINITY)
        };
        assert_eq!(w.0, want.0, "ray {i} within {limit}");
        assert_eq!(w.1.to_bits(), want.1.to_bits(), "ray {i} within {limit}");
    }
    for (i, &d) in dirs.iter().enumerate() {
        let want = brute_force(tris, o, d);
        let (f, t) = got[i];
        assert_eq!(got[i].0, each[i].0, "packet vs single, ray {i}");
        assert_eq!(
            got[i].1.to_bits(),
            each[i].1.to_bits(),
            "packet vs single, ray {i}"
        );
        match want {
            None => assert_eq!(f, u32::MAX, "ray {i} {o} {d} should miss"),
            Some((face, wt)) => {
                assert_eq!(f, face, "ray {i} {o} {d}: face");
                assert_eq!(t.to_bits(), wt.to_bits(), "ray {i} {o} {d}: t");
            }
        }
    }
}

fn random_unit(rng: &mut Pcg64Mcg) -> DVec3 {
    loop {
        let v = DVec3::new(
            rng.random::<f64>() * 2.0 - 1.0,
            rng.random::<f64>() * 2.0 - 1.0,
            rng.random::<f64>() * 2.0 - 1.0,
        );
        if (0.01..1.0).contains(&v.length_squared()) {
            return v.normalize();
        }
    }
}

#[test]
fn bundles_match_brute_force_on_procedural_meshes() {
    let mut rng = Pcg64Mcg::seed_from_u64(11);
    let meshes = [
        procedural::icosphere(1.0, 3),
        procedural::demo_scene(),
        procedural::parallel_plates(1.0, 8, 0.01),
        procedural::grid_plane(1.0, 12),
    ];
    // The hits do not depend on the tree: the default build and obvhs' preset both give brute
    // force's.
    let builds = [crate::Caster::BUILD, BvhBuildParams::fast_build()];
    for (mesh, params) in meshes
        .iter()
        .flat_map(|m| builds.iter().map(move |b| (m, *b)))
    {
        let tris = triangles(mesh);
        let bvh = build(&tris, params);
        for k in 0..60 {
            // Origins outside (looking at the mesh, across its silhouette, or away) and
            // inside it.
            let o = if k % 4 == 3 {
                random_unit(&mut rng) * 0.2
            } else {
                random_unit(&mut rng) * 1.5
            };
            let axis = match k % 3 {
                0 => -o,
                1 => -o + random_unit(&mut rng) * 0.8,
                _ => random_unit(&mut rng),
            };
            let half = [0.5f64, 2.5, 10.0][k % 3].to_radians();
            let dirs = cone(&mut rng, axis, half, 100);
            check_bundle(&bvh, &tris, o, &dirs);
        }
    }
}

#[test]
fn grid_rays_through_shared_edges_and_vertices_never_slip_through() {
    // Rays aimed exactly at grid vertices and edge midpoints of a plane: a hit must be
    // found (on either neighbouring face) every time.
    let mesh = procedural::grid_plane(1.0, 10);
    let tris = triangles(&mesh);
    let bvh = build(&tris, BvhBuildParams::fast_build());
    let o = DVec3::new(0.013, -0.021, 1.3);
    let dirs: Vec<DVec3> = (0..=20)
        .flat_map(|i| (0..=20).map(move |j| (i, j)))
        .map(|(i, j)| DVec3::new(i as f64 / 20.0 - 0.5, j as f64 / 20.0 - 0.5, 0.0))
        .filter(|p| p.x.abs() < 0.5 && p.y.abs() < 0.5)
        .map(|p| (p - o).normalize())
        .collect();
    for chunk in dirs.chunks(MAX_PACKET) {
        check_bundle(&bvh, &tris, o, chunk);
    }
}

#[test]
fn single_leaf_meshes_and_misses() {
    let mesh = procedural::grid_plane(1.0, 1);
    let tris = triangles(&mesh);
    let bvh = build(&tris, BvhBuildParams::fast_build());
    let o = DVec3::new(0.1, 0.2, 1.0);
    let dirs = [
        DVec3::new(0.0, 0.0, -1.0),
        DVec3::new(0.0, 0.0, 1.0),
        DVec3::new(1.0, 0.0, 0.0),
        DVec3::new(0.6, 0.0, -0.8),
    ];
    check_bundle(&bvh, &tris, o, &dirs);
    let empty = PacketBvh::from_bvh2(&obvhs::bvh2::Bvh2::default(), &[], &[]);
    let mut out = [(0, 0.0); 4];
    empty.cast_packet(o, &dirs, &mut out);
    assert!(out
        .iter()
        .all(|&(p, t)| p == u32::MAX && t == f32::INFINITY));
}

#[test]
fn avx_and_portable_node_tests_agree() {
    let mesh = procedural::demo_scene();
    let tris = triangles(&mesh);
    let mut bvh = build(&tris, BvhBuildParams::fast_build());
    let mut rng = Pcg64Mcg::seed_from_u64(5);
    for _ in 0..200 {
        let o = random_unit(&mut rng) * 1.2;
        let dirs = cone(&mut rng, -o, 2.5f64.to_radians(), 100);
        let mut a = vec![(0, 0.0); 100];
        let mut b = vec![(0, 0.0); 100];
        bvh.set_avx(true);
        bvh.cast_packet(o, &dirs, &mut a);
        bvh.set_avx(false);
        bvh.cast_packet(o, &dirs, &mut b);
        assert_eq!(a, b);
    }
}

#[test]
fn leaves_of_several_runs_and_ids() {
    // Leaves of up to 40 triangles: several runs of eight, and a partial one.
    let mesh = procedural::icosphere(1.0, 3);
    let tris = triangles(&mesh);
    let params = BvhBuildParams {
        max_prims_per_leaf: 40,
        collapse_traversal_cost: 40.0,
        ..BvhBuildParams::fast_build()
    };
    let mut bvh = build(&tris, params);
    let bvh2 = build_bvh2_from_tris(&tris, params, &mut std::time::Duration::default());
    let longest = bvh2
        .nodes
        .iter()
        .filter(|n| n.is_leaf())
        .map(|n| n.prim_count)
        .max()
        .unwrap();
    assert!(
        longest > RUN as u32,
        "leaves of at most {longest} triangles"
    );
    let mut rng = Pcg64Mcg::seed_from_u64(3);
    for avx in [true, false] {
        bvh.set_avx(avx);
        for _ in 0..20 {
            let o = random_unit(&mut rng) * 1.5;
            let dirs = cone(&mut rng, -o, 4f64.to_radians(), 100);
            check_bundle(&bvh, &tris, o, &dirs);
        }
    }
    // Ids are returned as given.
    let ids: Vec<u32> = (0..tris.len() as u32).map(|i| 3 * i + 7).collect();
    let shifted = PacketBvh::from_bvh2(&bvh2, &tris, &ids);
    let o = DVec3::new(0.1, 0.2, 2.0);
    let dirs = cone(&mut rng, -o, 2f64.to_radians(), 100);
    let (mut a, mut b) = (vec![(0, 0.0); 100], vec![(0, 0.0); 100]);
    bvh.set_avx(true);
    bvh.cast_packet(o, &dirs, &mut a);
    shifted.cast_packet(o, &dirs, &mut b);
    for (a, b) in a.iter().zip(&b) {
        assert_eq!(b.1.to_bits(), a.1.to_bits());
        assert_eq!(
            b.0,
            if a.0 == u32::MAX {
                u32::MAX
            } else {
                3 * a.0 + 7
            }
        );
    }
}

/// Every node mask of the packet descent, with and without the range pre-test.
#[test]
fn the_range_test_never_changes_a_mask() {
    let mesh = procedural::demo_scene();
    let tris = triangles(&mesh);
    let bvh = build(&tris, BvhBuildParams::fast_build());
    let mut rng = Pcg64Mcg::seed_from_u64(8);
    let mut b = Bundle::empty();
    let mut compared = 0;
    for k in 0..60 {
        let o = random_unit(&mut rng) * 1.3;
        let axis = if k % 2 == 0 {
            -o
        } else {
            random_unit(&mut rng)
        };
        let dirs = cone(&mut rng, axis, [1.0f64, 5.0, 30.0][k % 3].to_radians(), 128);
        b.load(o, &dirs, f32::INFINITY);
        // Some rays with a closest hit already, to exercise the `tmax` bound.
        for (i, t) in b.tmax.iter_mut().flatten().enumerate().take(128) {
            if i % 3 == 0 {
                *t = 0.5 + (i % 7) as f32 * 0.3;
            }
        }
        for node in &bvh.nodes {
            for mask in [b.full, b.full & 0x5555_5555_5555_5555_5555_5555_5555_5555] {
                let exact = exact_masks(&b, node, mask);
                assert_eq!(b.node_masks(Plain, node, mask), exact);
                if let Some(avx) = Avx2::detect() {
                    assert_eq!(
                        with_lanes!(Some(avx), |l| b.node_masks(l, node, mask)),
                        exact
                    );
                }
                compared += 1;
            }
        }
    }
    assert!(compared > 1000);
}

/// [`Bundle::node_masks`] without the range pre-test: every child against every group.
fn exact_masks(b: &Bundle, node: &Node, mask: u128) -> [u128; W] {
    let bits = mask.to_le_bytes();
    let mut out = [0u128; W];
    for (c, out) in out.iter_mut().enumerate() {
        if node.child[c] == EMPTY {
            continue;
        }
        let p = &node.planes;
        let lo = [p[0][c] - b.o[0], p[1][c] - b.o[1], p[2][c] - b.o[2]];
        let hi = [p[3][c] - b.o[0], p[4][c] - b.o[1], p[5][c] - b.o[2]];
        let mut m = [0u8; GROUPS];
        for (g, &bg) in bits.iter().enumerate() {
            m[g] = bg & b.group_test::<_, false>(Plain, g, lo, hi) as u8;
        }
        *out = u128::from_le_bytes(m);
    }
    out
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn random_bundles_match_brute_force(
        seed in any::<u64>(),
        n in 1usize..=MAX_PACKET,
        half_deg in 0.0f64..15.0,
        dist in 0.3f64..3.0,
        aim in 0.0f64..1.0,
        packet_min in 1u32..40,
    ) {
        let mesh = procedural::icosphere(1.0, 2);
        let tris = triangles(&mesh);
        let mut bvh = build(&tris, BvhBuildParams::very_fast_build());
        bvh.set_packet_min(packet_min);
        let mut rng = Pcg64Mcg::seed_from_u64(seed);
        let o = random_unit(&mut rng) * dist;
        // From aimed at the centre (aim = 0) to tangent to the sphere and beyond.
        let axis = (-o.normalize() + random_unit(&mut rng) * aim * 1.5).normalize();
        let dirs = cone(&mut rng, axis, half_deg.to_radians(), n);
        check_bundle(&bvh, &tris, o, &dirs);
    }
}

/// A ray through the ridge of a roof, seeing one slope from the front and the other from
/// behind, hits both at the same distance when the two plane distances round alike: the tie
/// rule then takes the front face, though the back face has the smaller id.
#[test]
fn at_a_shared_edge_the_front_face_wins_the_tie() {
    let (a, b) = (DVec3::new(0.0, 0.0, 0.0), DVec3::new(0.0, 1.0, 0.0));
    let (left, right) = (DVec3::new(-1.0, 0.5, -1.0), DVec3::new(1.0, 0.5, -1.0));
    let tri = |p: DVec3, q: DVec3, r: DVec3| Triangle {
        v0: p.as_vec3().into(),
        v1: q.as_vec3().into(),
        v2: r.as_vec3().into(),
    };
    // Face 0 the left slope, face 1 the right one, both wound to face up and out.
    let tris = vec![tri(a, b, left), tri(b, a, right)];
    let bvh = build(&tris, crate::Caster::BUILD);
    let (mut ties, mut rays) = (0, 0);
    for i in 1..200 {
        let y = i as f64 / 200.0;
        let o = DVec3::new(3.0, y + 0.013, -1.0);
        let d = DVec3::new(0.0, y, 0.0) - o;
        let ((t0, f0), (t1, f1)) = (watertight(&tris[0], o, d), watertight(&tris[1], o, d));
        let mut out = [(0, 0.0)];
        bvh.cast_packet(o, &[d], &mut out);
        assert_eq!(Some(out[0]), brute_force(&tris, o, d), "ray {i}");
        if t0 == t1 && t0.is_finite() {
            assert!(f1 && !f0, "ray {i}: the right slope faces the ray");
            assert_eq!(out[0].0, 1, "ray {i}: a tie goes to the front face");
            ties += 1;
        }
        rays += 1;
    }
    assert!(ties > 10, "{ties} ties in {rays} rays");
}
