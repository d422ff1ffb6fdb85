//! The linear finite-element operators on a triangle mesh: the cotangent Laplacian `L`
//! (stiffness; Pinkall and Polthier 1993) and the lumped (barycentric) mass `M`, as in Meyer et
//! al. 2003 and the heat method of Crane et al. 2013.

use glam::DVec3;
use meshgaze_mesh::Mesh;
use rayon::prelude::*;
use rustc_hash::FxHashMap;

use crate::sparse::LowerCsc;

/// Largest |cot| a face may contribute to `L`. A sliver with a larger one has its whole 3x3
/// stiffness scaled down to this bound: the sum stays positive semi-definite and the matrix
/// stays well conditioned.
const COT_CAP: f64 = 1e4;

/// Faces whose doubled area is at most this fraction of their longest edge squared (angles of
/// about 1e-12 rad), or that repeat a vertex, are degenerate: they get neither stiffness nor
/// mass.
const DEGENERATE_RATIO: f64 = 1e-12;

/// Lumped mass and cotangent stiffness on the vertices of the faces solved for, renumbered
/// `0..n` in order of first use. A vertex shared by faces of several components (connected
/// through no edge: a bow-tie or a part touching another at a point) gets one copy per
/// component, so that heat, like the face adjacency, never passes there.
pub(crate) struct CotanLaplacian {
    /// Local index -> mesh vertex.
    pub(crate) vertex: Vec<u32>,
    /// Local indices of each face's corners (`u32::MAX` for faces not solved for).
    pub(crate) corners: Vec<[u32; 3]>,
    /// Barycentric vertex areas (1/3 of each incident non-degenerate face).
    pub(crate) lumped_mass: Vec<f64>,
    /// Off-diagonal stiffness as (lo, hi, w) with lo < hi (local indices), sorted, one entry
    /// per edge: `L[lo][hi] = -w`, `w = (cot alpha + cot beta) / 2`.
    pub(crate) edges: Vec<(u32, u32, f64)>,
    /// `L`'s diagonal: the sum of `w` over each vertex's edges.
    pub(crate) diag: Vec<f64>,
}

impl CotanLaplacian {
    /// Over the faces with `region[f]` (all faces without a region); `component[f]` is each
    /// face's connected component (missing entries count as component 0). Faces with an index
    /// out of range are skipped.
    pub(crate) fn assemble(mesh: &Mesh, component: &[u32], region: Option<&[bool]>) -> Self {
        let nv = mesh.positions.len();
        let used = |f: usize, face: &[u32; 3]| {
            region.is_none_or(|r| r.get(f).copied().unwrap_or(false))
                && face.iter().all(|&i| (i as usize) < nv)
        };
        // === Local vertices, one copy per component
        let (vertex, corners) = local_vertices(mesh, component, used);
        // === Per face: area and the weight of each edge (opposite corner i: edge (i+1, i+2))
        let per_face: Vec<Option<(f64, [f64; 3])>> = mesh
            .faces
            .par_iter()
            .enumerate()
            .map(|(f, face)| {
                if used(f, face) {
                    cotan_weights(mesh, face)
                } else {
                    None
                }
            })
            .collect();
        // === Lumped mass and the stiffness's edges and diagonal
        let (lumped_mass, edges) = mass_and_edges(&corners, &per_face, vertex.len());
        drop(per_face);
        let mut diag = vec![0.0; vertex.len()];
        for &(lo, hi, w) in &edges {
            diag[lo as usize] += w;
            diag[hi as usize] += w;
        }
        CotanLaplacian {
            vertex,
            corners,
            lumped_mass,
            edges,
            diag,
        }
    }

    /// The resolvent's matrix `M + tau L`; a vertex without area (isolated, or only on
    /// degenerate faces) has no stiffness either and gets a unit diagonal, so the matrix stays
    /// SPD.
    pub(crate) fn shifted(&self, tau: f64) -> LowerCsc {
        let nv = self.lumped_mass.len();
        let mut col_ptr = vec![0u32; nv + 1];
        for &(lo, _, _) in &self.edges {
            col_ptr[lo as usize + 1] += 1;
        }
        for j in 0..nv {
            col_ptr[j + 1] += col_ptr[j] + 1; // + the diagonal
        }
        let nnz = self.edges.len() + nv;
        let mut row_idx = Vec::with_capacity(nnz);
        let mut val = Vec::with_capacity(nnz);
        let mut e = 0;
        for j in 0..nv {
            let m = self.lumped_mass[j];
            row_idx.push(j as u32);
            val.push(if m > 0.0 { m + tau * self.diag[j] } else { 1.0 });
            while let Some(&(lo, hi, w)) = self.edges.get(e) {
                if lo as usize != j {
                    break;
                }
                row_idx.push(hi);
                val.push(-tau * w);
                e += 1;
            }
        }
        LowerCsc {
            col_ptr,
            row_idx,
            val,
        }
    }
}

/// The local vertices of the faces with `used(f, face)`, numbered in order of first use (local
/// index -> mesh vertex), and each face's corners as local indices (`u32::MAX` for faces not
/// used). A mesh vertex gets one copy per component (`component[f]`) of the faces around it.
fn local_vertices(
    mesh: &Mesh,
    component: &[u32],
    used: impl Fn(usize, &[u32; 3]) -> bool,
) -> (Vec<u32>, Vec<[u32; 3]>) {
    // (local index, component) of each vertex's first copy; further components' copies.
    let mut first = vec![(u32::MAX, 0u32); mesh.positions.len()];
    let mut more: FxHashMap<(u32, u32), u32> = FxHashMap::default();
    let mut vertex = Vec::new();
    let mut corners = vec![[u32::MAX; 3]; mesh.faces.len()];
    for (f, face) in mesh.faces.iter().enumerate() {
        if !used(f, face) {
            continue;
        }
        let c = component.get(f).copied().unwrap_or(0);
        for (k, &i) in face.iter().enumerate() {
            let slot = &mut first[i as usize];
            let l = if slot.0 == u32::MAX {
                *slot = (vertex.len() as u32, c);
                vertex.push(i);
                slot.0
            } else if slot.1 == c {
                slot.0
            } else {
                *more.entry((i, c)).or_insert_with(|| {
                    vertex.push(i);
                    vertex.len() as u32 - 1
                })
            };
            corners[f][k] = l;
        }
    }
    (vertex, corners)
}

/// The lumped mass of `n` vertices (a third of each incident face's area) and the stiffness's
/// off-diagonal entries (lo, hi, w), sorted, summed over each edge's faces in a fixed order.
fn mass_and_edges(
    corners: &[[u32; 3]],
    per_face: &[Option<(f64, [f64; 3])>],
    n: usize,
) -> (Vec<f64>, Vec<(u32, u32, f64)>) {
    let mut mass = vec![0.0; n];
    // Edge weights bucketed by their lower vertex (a counting sort), then merged per row.
    let mut start = vec![0u32; n + 1];
    for (&l, fs) in corners.iter().zip(per_face) {
        let Some((area, _)) = fs else { continue };
        for i in 0..3 {
            mass[l[i] as usize] += area / 3.0;
            let (j, k) = (l[(i + 1) % 3], l[(i + 2) % 3]);
            start[j.min(k) as usize + 1] += 1;
        }
    }
    for v in 0..n {
        start[v + 1] += start[v];
    }
    let mut next = start.clone();
    let mut bucket = vec![(0u32, 0.0f64); start[n] as usize];
    for (&l, fs) in corners.iter().zip(per_face) {
        let Some((_, w)) = fs else { continue };
        for (i, &wi) in w.iter().enumerate() {
            let (j, k) = (l[(i + 1) % 3], l[(i + 2) % 3]);
            let slot = &mut next[j.min(k) as usize];
            bucket[*slot as usize] = (j.max(k), wi);
            *slot += 1;
        }
    }
    drop(next);
    let mut edges: Vec<(u32, u32, f64)> = Vec::with_capacity(bucket.len() / 2 + 1);
    for lo in 0..n {
        let row = &mut bucket[start[lo] as usize..start[lo + 1] as usize];
        // Ties broken by value, so that sums over an edge's faces are in a fixed order.
        row.sort_unstable_by(|x, y| x.0.cmp(&y.0).then(x.1.total_cmp(&y.1)));
        for &(hi, w) in row.iter() {
            match edges.last_mut() {
                Some(last) if last.0 == lo as u32 && last.1 == hi => last.2 += w,
                _ => edges.push((lo as u32, hi, w)),
            }
        }
    }
    (mass, edges)
}

/// Area and half-cotangent edge weights of one face, `None` when degenerate.
fn cotan_weights(mesh: &Mesh, face: &[u32; 3]) -> Option<(f64, [f64; 3])> {
    let [a, b, c] = *face;
    if a == b || b == c || a == c {
        return None;
    }
    let p = face.map(|i| mesh.positions.get(i as usize).map(|v| v.as_dvec3()));
    let [Some(pa), Some(pb), Some(pc)] = p else {
        return None;
    };
    let corners = [pa, pb, pc];
    let double_area = (pb - pa).cross(pc - pa).length();
    let longest = (0..3)
        .map(|i| (corners[(i + 1) % 3] - corners[i]).length_squared())
        .fold(0.0, f64::max);
    if !(double_area.is_finite() && double_area > DEGENERATE_RATIO * longest) {
        return None;
    }
    let cot = |i: usize| -> f64 {
        let o: DVec3 = corners[i];
        (corners[(i + 1) % 3] - o).dot(corners[(i + 2) % 3] - o) / double_area
    };
    let cots = [cot(0), cot(1), cot(2)];
    let largest = cots.iter().fold(0.0f64, |m, c| m.max(c.abs()));
    let shrink = if largest > COT_CAP {
        COT_CAP / largest
    } else {
        1.0
    };
    Some((0.5 * double_area, cots.map(|c| 0.5 * c * shrink)))
}
