//! Vertex welding: merging vertices that a file stores several times (per-face vertices of STL
//! exports, seams of UV-split meshes) so that faces share edges again.

use glam::Vec3;
use rustc_hash::FxHashMap;

use crate::Mesh;

/// Merges every vertex that lies within `tolerance * AABB diagonal` of an earlier kept vertex
/// into that vertex, remaps the faces and returns the number of vertices removed.
///
/// Vertices are visited in file order, so the kept vertices keep their relative order and a
/// merged vertex takes the position, colour, UV and quality of the first one. A tolerance of 0
/// (or a zero diagonal) merges only bit-identical positions. Faces are never removed; a face
/// whose corners merge becomes degenerate and is counted as such by
/// [`Mesh::degenerate_faces`]. Expects a [validated](Mesh::validate) mesh (indices in range).
pub(crate) fn weld(mesh: &mut Mesh, tolerance: f32) -> usize {
    let n = mesh.positions.len();
    if n == 0 || tolerance.is_nan() {
        return 0;
    }
    let eps = tolerance.max(0.0) * mesh.aabb_diagonal();
    let (remap, kept) = if eps > 0.0 && eps.is_finite() {
        grid_merge(&mesh.positions, eps)
    } else {
        exact_merge(&mesh.positions)
    };
    if kept.len() == n {
        return 0;
    }
    for f in &mut mesh.faces {
        for i in f.iter_mut() {
            if let Some(&r) = remap.get(*i as usize) {
                *i = r;
            }
        }
    }
    mesh.positions = gather(&mesh.positions, &kept);
    if let Some(c) = &mut mesh.vertex_colors {
        *c = gather(c, &kept);
    }
    if let Some(uv) = &mut mesh.uvs {
        *uv = gather(uv, &kept);
    }
    if let Some(q) = &mut mesh.vertex_quality {
        *q = gather(q, &kept);
    }
    n - kept.len()
}

/// `values[kept[i]]` for every `i` (attribute arrays shorter than the positions are padded
/// with their last value; the readers never produce those).
fn gather<T: Copy + Default>(values: &[T], kept: &[u32]) -> Vec<T> {
    kept.iter()
        .map(|&k| {
            values
                .get(k as usize)
                .or(values.last())
                .copied()
                .unwrap_or_default()
        })
        .collect()
}

/// Greedy merge on a hash grid with cells of size `eps`: a vertex joins the first kept vertex
/// within `eps` found in the 27 cells around it. Returns (old -> new index, kept old indices).
fn grid_merge(positions: &[Vec3], eps: f32) -> (Vec<u32>, Vec<u32>) {
    const END: u32 = u32::MAX;
    let inv = 1.0 / eps;
    let eps2 = eps * eps;
    let cell = |p: Vec3| -> [i64; 3] {
        // `as` saturates (and maps NaN to 0), so no coordinate can make this panic.
        let c = (p * inv).floor();
        [c.x as i64, c.y as i64, c.z as i64]
    };
    // FxHash: the keys are a few integers, need no protection against adversarial collisions,
    // and SipHash would dominate welding time.
    let mut heads: FxHashMap<[i64; 3], u32> =
        FxHashMap::with_capacity_and_hasher(positions.len(), Default::default());
    // `next[k]`: the kept vertex after kept vertex `k` in the same cell.
    let mut next: Vec<u32> = Vec::with_capacity(positions.len());
    let mut kept: Vec<u32> = Vec::with_capacity(positions.len());
    let mut remap: Vec<u32> = Vec::with_capacity(positions.len());
    for (i, &p) in positions.iter().enumerate() {
        let c = cell(p);
        let mut found = END;
        'search: for dx in -1..=1i64 {
            for dy in -1..=1i64 {
                for dz in -1..=1i64 {
                    let key = [
                        c[0].saturating_add(dx),
                        c[1].saturating_add(dy),
                        c[2].saturating_add(dz),
                    ];
                    let mut k = heads.get(&key).copied().unwrap_or(END);
                    while k != END {
                        let q = positions[kept[k as usize] as usize];
                        if (q - p).length_squared() <= eps2 {
                            found = k;
                            break 'search;
                        }
                        k = next[k as usize];
                    }
                }
            }
        }
        if found == END {
            let k = kept.len() as u32;
            kept.push(i as u32);
            let head = heads.entry(c).or_insert(END);
            next.push(*head);
            *head = k;
            found = k;
        }
        remap.push(found);
    }
    (remap, kept)
}

/// Merges bit-identical positions (with -0 and +0 treated as equal).
fn exact_merge(positions: &[Vec3]) -> (Vec<u32>, Vec<u32>) {
    let mut seen: FxHashMap<[u32; 3], u32> =
        FxHashMap::with_capacity_and_hasher(positions.len(), Default::default());
    let mut kept = Vec::with_capacity(positions.len());
    let remap = positions
        .iter()
        .enumerate()
        .map(|(i, &p)| {
            let key = (p + Vec3::ZERO).to_array().map(f32::to_bits);
            *seen.entry(key).or_insert_with(|| {
                kept.push(i as u32);
                kept.len() as u32 - 1
            })
        })
        .collect();
    (remap, kept)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two triangles sharing an edge, each with its own copy of the edge's vertices, plus
    /// colours to check that the first copy's attributes survive.
    fn split_quad(offset: f32) -> Mesh {
        Mesh {
            positions: vec![
                Vec3::new(0.0, 0.0, 0.0),
                Vec3::new(1.0, 0.0, 0.0),
                Vec3::new(0.0, 1.0, 0.0),
                Vec3::new(1.0, offset, 0.0),
                Vec3::new(1.0, 1.0, 0.0),
                Vec3::new(0.0, 1.0, offset),
            ],
            faces: vec![[0, 1, 2], [3, 4, 5]],
            vertex_colors: Some(vec![
                [0.0, 0.0, 0.0],
                [0.1, 0.1, 0.1],
                [0.2, 0.2, 0.2],
                [0.3, 0.3, 0.3],
                [0.4, 0.4, 0.4],
                [0.5, 0.5, 0.5],
            ]),
            uvs: None,
            vertex_quality: Some(vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0]),
        }
    }

    #[test]
    fn welds_shared_edge_within_tolerance() {
        let mut m = split_quad(1e-5);
        assert_eq!(weld(&mut m, 1e-4), 2);
        assert_eq!(m.positions.len(), 4);
        assert_eq!(m.faces, vec![[0, 1, 2], [1, 3, 2]]);
        assert_eq!(m.positions[1], Vec3::X);
        assert_eq!(m.positions[3], Vec3::new(1.0, 1.0, 0.0));
        assert_eq!(m.vertex_colors.as_ref().unwrap()[1], [0.1, 0.1, 0.1]);
        assert_eq!(m.vertex_colors.as_ref().unwrap()[3], [0.4, 0.4, 0.4]);
        assert_eq!(m.vertex_quality, Some(vec![0.0, 1.0, 2.0, 4.0]));
    }

    #[test]
    fn keeps_vertices_beyond_tolerance() {
        let mut m = split_quad(1e-3);
        assert_eq!(weld(&mut m, 1e-4), 0);
        assert_eq!(m.positions.len(), 6);
        assert_eq!(m.faces, vec![[0, 1, 2], [3, 4, 5]]);
    }

    #[test]
    fn zero_tolerance_merges_exact_duplicates_only() {
        let mut m = split_quad(0.0);
        m.positions[5].z = -0.0;
        assert_eq!(weld(&mut m, 0.0), 2);
        assert_eq!(m.faces, vec![[0, 1, 2], [1, 3, 2]]);
        let mut m = split_quad(1e-7);
        assert_eq!(weld(&mut m, 0.0), 0);
    }

    #[test]
    fn merging_corners_makes_faces_degenerate_not_removed() {
        let mut m = Mesh {
            positions: vec![Vec3::ZERO, Vec3::splat(1e-9), Vec3::X, Vec3::Y],
            faces: vec![[0, 1, 2], [0, 2, 3]],
            ..Mesh::default()
        };
        assert_eq!(weld(&mut m, 1e-6), 1);
        assert_eq!(m.faces, vec![[0, 0, 1], [0, 1, 2]]);
        assert_eq!(m.degenerate_faces(), vec![0]);
    }
}
