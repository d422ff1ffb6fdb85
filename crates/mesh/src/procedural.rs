//! Procedural meshes made in code: analytic test fixtures and the built-in demo scene, so that
//! the repository alone builds, runs and tests.

use std::collections::HashMap;

use glam::{Quat, Vec3};

use crate::Mesh;

impl Mesh {
    /// Appends `other`'s vertices and faces (attributes are dropped unless both have them).
    pub fn append(&mut self, other: &Mesh) {
        let base = self.positions.len() as u32;
        self.positions.extend_from_slice(&other.positions);
        self.faces.extend(
            other
                .faces
                .iter()
                .map(|f| [f[0] + base, f[1] + base, f[2] + base]),
        );
        self.vertex_colors = None;
        self.uvs = None;
        self.vertex_quality = None;
    }

    /// Applies `p -> rotation * (p * scale) + translation` to every vertex.
    pub fn transformed(mut self, scale: f32, rotation: Quat, translation: Vec3) -> Mesh {
        for p in &mut self.positions {
            *p = rotation * (*p * scale) + translation;
        }
        self
    }
}

/// A square of side `size` in the z = 0 plane, centred at the origin, normal +z, made of
/// `n x n` quads each split into two triangles (row-major, `(a, b, c), (a, c, d)`).
pub fn grid_plane(size: f32, n: usize) -> Mesh {
    let n = n.max(1);
    let mut m = Mesh::default();
    for j in 0..=n {
        for i in 0..=n {
            m.positions.push(Vec3::new(
                size * (i as f32 / n as f32 - 0.5),
                size * (j as f32 / n as f32 - 0.5),
                0.0,
            ));
        }
    }
    let idx = |i: usize, j: usize| (j * (n + 1) + i) as u32;
    for j in 0..n {
        for i in 0..n {
            let (a, b, c, d) = (idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1));
            m.faces.push([a, b, c]);
            m.faces.push([a, c, d]);
        }
    }
    m
}

/// An icosphere of `radius` centred at the origin: an icosahedron subdivided `subdivisions`
/// times (20 * 4^s faces), outward normals.
pub fn icosphere(radius: f32, subdivisions: u32) -> Mesh {
    let t = (1.0 + 5f32.sqrt()) / 2.0;
    let mut positions: Vec<Vec3> = [
        (-1.0, t, 0.0),
        (1.0, t, 0.0),
        (-1.0, -t, 0.0),
        (1.0, -t, 0.0),
        (0.0, -1.0, t),
        (0.0, 1.0, t),
        (0.0, -1.0, -t),
        (0.0, 1.0, -t),
        (t, 0.0, -1.0),
        (t, 0.0, 1.0),
        (-t, 0.0, -1.0),
        (-t, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| Vec3::new(x, y, z).normalize())
    .collect();
    let mut faces: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..subdivisions {
        let mut mid: HashMap<(u32, u32), u32> = HashMap::new();
        let mut midpoint = |a: u32, b: u32, positions: &mut Vec<Vec3>| -> u32 {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                positions.push(((positions[a as usize] + positions[b as usize]) * 0.5).normalize());
                positions.len() as u32 - 1
            })
        };
        let mut next = Vec::with_capacity(faces.len() * 4);
        for &[a, b, c] in &faces {
            let ab = midpoint(a, b, &mut positions);
            let bc = midpoint(b, c, &mut positions);
            let ca = midpoint(c, a, &mut positions);
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        faces = next;
    }
    Mesh {
        positions: positions.into_iter().map(|p| p * radius).collect(),
        faces,
        ..Default::default()
    }
}

/// Two parallel squares of side `size` (`n x n` quads each), the upper at z = 0 and the lower at
/// z = -`gap`, both facing +z: surfaces close in space and unconnected along the mesh. Faces of
/// the upper plate come first.
pub fn parallel_plates(size: f32, n: usize, gap: f32) -> Mesh {
    let mut m = grid_plane(size, n);
    m.append(&grid_plane(size, n).transformed(1.0, Quat::IDENTITY, Vec3::new(0.0, 0.0, -gap)));
    m
}

/// A thin folded strip (a U): two arms of length `arm` and width `width`, `gap` apart in z, joined
/// by a half-cylinder bend. Close in space, far along the surface. `n` = quads per unit length.
pub fn u_strip(arm: f32, width: f32, gap: f32, n: usize) -> Mesh {
    let r = gap / 2.0;
    let bend = std::f32::consts::PI * r;
    let total = 2.0 * arm + bend;
    let segs = ((total * n as f32).ceil() as usize).max(3);
    let wsegs = ((width * n as f32).ceil() as usize).max(1);
    // Arc-length parameter s -> point on the centre curve in the x-z plane.
    let curve = |s: f32| -> Vec3 {
        if s <= arm {
            Vec3::new(arm - s, 0.0, r)
        } else if s <= arm + bend {
            let a = (s - arm) / r;
            Vec3::new(-r * a.sin(), 0.0, r * a.cos())
        } else {
            Vec3::new(s - arm - bend, 0.0, -r)
        }
    };
    let mut m = Mesh::default();
    for i in 0..=segs {
        let c = curve(total * i as f32 / segs as f32);
        for j in 0..=wsegs {
            m.positions
                .push(c + Vec3::new(0.0, width * (j as f32 / wsegs as f32 - 0.5), 0.0));
        }
    }
    let idx = |i: usize, j: usize| (i * (wsegs + 1) + j) as u32;
    for i in 0..segs {
        for j in 0..wsegs {
            let (a, b, c, d) = (idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1));
            m.faces.push([a, b, c]);
            m.faces.push([a, c, d]);
        }
    }
    m
}

/// A closed cylinder of `radius` and `height` along +z from the origin, `segments` around.
pub fn cylinder(radius: f32, height: f32, segments: usize, rings: usize) -> Mesh {
    let segments = segments.max(3);
    let rings = rings.max(1);
    let mut m = Mesh::default();
    for k in 0..=rings {
        let z = height * k as f32 / rings as f32;
        for i in 0..segments {
            let a = std::f32::consts::TAU * i as f32 / segments as f32;
            m.positions
                .push(Vec3::new(radius * a.cos(), radius * a.sin(), z));
        }
    }
    let idx = |i: usize, k: usize| (k * segments + i % segments) as u32;
    for k in 0..rings {
        for i in 0..segments {
            let (a, b, c, d) = (idx(i, k), idx(i + 1, k), idx(i + 1, k + 1), idx(i, k + 1));
            m.faces.push([a, b, c]);
            m.faces.push([a, c, d]);
        }
    }
    let bottom = m.positions.len() as u32;
    m.positions.push(Vec3::ZERO);
    let top = bottom + 1;
    m.positions.push(Vec3::new(0.0, 0.0, height));
    for i in 0..segments {
        m.faces.push([bottom, idx(i + 1, 0), idx(i, 0)]);
        m.faces.push([top, idx(i, rings), idx(i + 1, rings)]);
    }
    m
}

/// The built-in demo scene, z-up, about 1 unit across, ~40k faces: a bumpy sphere (fine
/// detail), thin towers (thin parts), and a pair of stacked plates 0.01 apart joined to nothing
/// (a narrow gap between surfaces that touch only in space), all on a base slab that the towers
/// touch without sharing edges.
pub fn demo_scene() -> Mesh {
    // Fine detail: a sphere with a few thousand bumps.
    let mut ball = icosphere(0.22, 5);
    for p in &mut ball.positions {
        let d = p.normalize();
        let bump = 0.012 * ((17.0 * d.x).sin() * (19.0 * d.y).sin() * (23.0 * d.z).sin());
        *p = d * (0.22 + bump);
    }
    let mut scene = ball.transformed(1.0, Quat::IDENTITY, Vec3::new(-0.2, 0.0, 0.42));
    // Base slab: a thin box made of two plates' worth of faces (top face is what is seen).
    scene.append(&grid_plane(1.0, 60).transformed(1.0, Quat::IDENTITY, Vec3::ZERO));
    // Thin towers standing on the base (touching it in space only).
    for (k, (x, y, h)) in [
        (0.25, -0.25, 0.55),
        (0.32, 0.05, 0.42),
        (0.18, 0.3, 0.65),
        (-0.35, -0.32, 0.35),
    ]
    .into_iter()
    .enumerate()
    {
        let r = 0.018 + 0.004 * k as f32;
        scene.append(&cylinder(r, h, 24, 40).transformed(
            1.0,
            Quat::IDENTITY,
            Vec3::new(x, y, 0.0),
        ));
    }
    // Stacked plates with a narrow gap, raised on nothing (floating shelf in front).
    scene.append(&parallel_plates(0.3, 30, 0.01).transformed(
        1.0,
        Quat::from_rotation_x(0.35),
        Vec3::new(0.05, -0.3, 0.25),
    ));
    scene
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Topology;

    #[test]
    fn icosphere_is_on_the_sphere_with_outward_normals() {
        let s = icosphere(2.0, 3);
        assert_eq!(s.faces.len(), 20 * 64);
        assert!(s.positions.iter().all(|p| (p.length() - 2.0).abs() < 1e-5));
        for (n, c) in s.face_normals().iter().zip(s.face_centroids()) {
            assert!(n.dot(c.normalize()) > 0.95);
        }
    }

    #[test]
    fn u_strip_is_one_open_strip_with_arms_gap_apart() {
        let u = u_strip(1.0, 0.2, 0.02, 50);
        let t = Topology::build(&u);
        assert_eq!(t.stats.components, 1);
        assert_eq!(t.stats.boundary_loops, 1);
        let zs: Vec<f32> = u.positions.iter().map(|p| p.z).collect();
        let (lo, hi) = zs
            .iter()
            .fold((f32::MAX, f32::MIN), |(a, b), &z| (a.min(z), b.max(z)));
        assert!((hi - lo - 0.02).abs() < 1e-5);
    }

    #[test]
    fn demo_scene_has_several_components_and_a_gap() {
        let d = demo_scene();
        let t = Topology::build(&d);
        assert_eq!(t.stats.components, 1 + 1 + 4 + 2);
        assert!(
            d.faces.len() > 30_000 && d.faces.len() < 120_000,
            "{}",
            d.faces.len()
        );
        assert!(d.degenerate_faces().is_empty());
    }

    #[test]
    fn cylinder_is_closed() {
        let c = cylinder(0.1, 1.0, 16, 4);
        let t = Topology::build(&c);
        assert_eq!(t.stats.boundary_edges, 0);
        assert_eq!(t.stats.components, 1);
    }
}
