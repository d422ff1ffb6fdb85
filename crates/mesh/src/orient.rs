//! Consistent face orientation per connected component.
//!
//! The grazing filter (Eq. 5) tests `n_f . (-d) > 0.1`, so a face wound against its
//! neighbours would be treated as a back face. On load every component is made consistent by a
//! breadth-first walk across manifold edges, and closed components are turned outward (positive
//! signed volume).

use std::collections::VecDeque;

use rayon::prelude::*;
use serde::Serialize;

use crate::topology::split_rows;
use crate::{Mesh, Topology};

/// What orientation changed.
#[derive(Debug, Clone, Default, Serialize, PartialEq, Eq)]
pub struct OrientReport {
    /// Faces whose winding was reversed.
    pub faces_flipped: usize,
    /// Closed components turned inside out as a whole so their normals point outward.
    pub components_turned_outward: usize,
    /// Manifold edges whose two faces could not be made consistent (non-orientable surfaces
    /// such as a Moebius strip).
    pub orientation_conflicts: usize,
}

/// `true` if face `f` traverses the directed edge `a -> b`.
fn has_directed_edge(f: [u32; 3], a: u32, b: u32) -> bool {
    (f[0] == a && f[1] == b) || (f[1] == a && f[2] == b) || (f[2] == a && f[0] == b)
}

/// How face `f` and a neighbour across one edge are wound in the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
enum Across {
    /// The edge is not manifold (it has other faces, or a face uses it twice): no constraint.
    #[default]
    NonManifold,
    /// The two faces traverse the edge in opposite directions (consistent).
    Consistent,
    /// The same direction: one of them must be flipped.
    Inconsistent,
}

/// [`Across`] for every entry of `topology.face_neighbors`, from the file's windings.
fn across(mesh: &Mesh, topology: &Topology) -> Vec<Across> {
    let neighbors = &topology.face_neighbors;
    let mut out = vec![Across::NonManifold; neighbors.items.len()];
    split_rows(&neighbors.offsets, &mut out)
        .into_par_iter()
        .enumerate()
        .for_each(|(f, out)| {
            let row = neighbors.row(f);
            for (n, o) in row.iter().zip(out.iter_mut()) {
                // Only manifold edges define a unique "other side".
                if row.iter().filter(|m| m.edge == n.edge).count() != 1 {
                    continue;
                }
                let [a, b] = n.edge;
                let f_ab = has_directed_edge(mesh.faces[f], a, b);
                let g_ab = has_directed_edge(mesh.faces[n.face as usize], a, b);
                *o = if f_ab != g_ab {
                    Across::Consistent
                } else {
                    Across::Inconsistent
                };
            }
        });
    out
}

/// The breadth-first walk over manifold edges: which faces it flips, and how many manifold
/// edges stay inconsistent (each counted once).
fn breadth_first_flips(topology: &Topology, across: &[Across]) -> (Vec<bool>, usize) {
    let offsets = &topology.face_neighbors.offsets;
    let items = &topology.face_neighbors.items;
    let nf = topology.face_neighbors.rows();
    let mut visited = vec![false; nf];
    let mut flipped = vec![false; nf];
    let mut conflicts = 0;
    let mut queue = VecDeque::new();
    for seed in 0..nf {
        if visited[seed] {
            continue;
        }
        visited[seed] = true;
        queue.push_back(seed);
        while let Some(f) = queue.pop_front() {
            for k in offsets[f] as usize..offsets[f + 1] as usize {
                let agree = match across[k] {
                    Across::NonManifold => continue,
                    Across::Consistent => true,
                    Across::Inconsistent => false,
                };
                let g = items[k].face as usize;
                let consistent = agree ^ flipped[f] ^ flipped[g];
                if !visited[g] {
                    visited[g] = true;
                    flipped[g] = !consistent;
                    queue.push_back(g);
                } else if !consistent && f < g {
                    conflicts += 1;
                }
            }
        }
    }
    (flipped, conflicts)
}

/// Orients every component of `mesh` consistently, then outward for closed components.
/// Topology stays valid: only the winding of faces changes.
///
/// The breadth-first walk keeps the winding of each part's first face and flips a face when
/// it is reached across a manifold edge wound the same way as the face it is reached from.
/// Flipping a face with three distinct corners reverses all its edges, so whether two faces
/// agree is their agreement in the file toggled by each one's flip (faces with a repeated
/// corner have no manifold edge).
pub(crate) fn orient_consistently(mesh: &mut Mesh, topology: &Topology) -> OrientReport {
    let nf = mesh.faces.len();
    let across = across(mesh, topology);
    let mut report = OrientReport::default();
    // A file whose faces all agree across their manifold edges is left as it is by the walk:
    // no face is reached across an edge wound the same way as the face it is reached from.
    let flipped = if across.par_iter().any(|&a| a == Across::Inconsistent) {
        let (flipped, conflicts) = breadth_first_flips(topology, &across);
        report.orientation_conflicts = conflicts;
        flipped
    } else {
        vec![false; nf]
    };
    if report.orientation_conflicts > 0 || flipped.contains(&true) {
        mesh.faces
            .par_iter_mut()
            .zip(flipped.par_iter())
            .filter(|(_, &flip)| flip)
            .for_each(|(face, _)| face.swap(1, 2));
    }

    // Closed components: negative signed volume means inward normals. A component is open if
    // one of its faces has an edge (of distinct corners) without a neighbour across it.
    let open_face: Vec<bool> = (0..nf)
        .into_par_iter()
        .map(|f| {
            let [a, b, c] = mesh.faces[f];
            let distinct = a != b && b != c && a != c;
            distinct
                && [(a, b), (b, c), (c, a)].into_iter().any(|(u, v)| {
                    let e = [u.min(v), u.max(v)];
                    !topology.face_neighbors.row(f).iter().any(|n| n.edge == e)
                })
        })
        .collect();
    // Signed volume terms (divergence theorem, six times the tetrahedron volume per face),
    // computed in parallel and summed per component in face order.
    let volume_terms: Vec<f64> = (0..nf)
        .into_par_iter()
        .map(|f| {
            let [p, q, r] = mesh.triangle(f);
            p.as_dvec3().dot(q.as_dvec3().cross(r.as_dvec3()))
        })
        .collect();
    let components = topology.stats.components;
    let mut boundary = vec![false; components];
    let mut volume = vec![0.0f64; components];
    for f in 0..nf {
        let c = topology.face_component[f] as usize;
        boundary[c] |= open_face[f];
        volume[c] += volume_terms[f];
    }
    let inward: Vec<bool> = (0..components)
        .map(|c| !boundary[c] && volume[c] < 0.0)
        .collect();
    report.components_turned_outward = inward.iter().filter(|&&i| i).count();
    // A face ends up reversed if one of the two flips turned it but not both; reversing
    // `[a, b, b]` leaves it as it was.
    report.faces_flipped = mesh
        .faces
        .par_iter_mut()
        .zip(flipped.par_iter())
        .zip(topology.face_component.par_iter())
        .map(|((face, &flip), &c)| {
            let turn = inward[c as usize];
            if turn {
                face.swap(1, 2);
            }
            (flip != turn && face[1] != face[2]) as usize
        })
        .sum();
    report
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::procedural;

    #[test]
    fn flipped_faces_are_restored_and_sphere_points_outward() {
        let reference = procedural::icosphere(1.0, 2);
        let mut m = reference.clone();
        // Flip every third face, then the whole sphere inside out.
        for f in (0..m.faces.len()).step_by(3) {
            m.flip_face(f);
        }
        let t = Topology::build(&m);
        let r = orient_consistently(&mut m, &t);
        assert_eq!(r.orientation_conflicts, 0);
        assert_eq!(m.faces, reference.faces);
        assert_eq!(r.faces_flipped, m.faces.len().div_ceil(3));
        for (n, c) in m.face_normals().iter().zip(m.face_centroids()) {
            assert!(n.dot(c.normalize()) > 0.9);
        }
    }

    #[test]
    fn open_plane_is_made_consistent() {
        let mut m = procedural::grid_plane(1.0, 6);
        m.flip_face(7);
        m.flip_face(20);
        let t = Topology::build(&m);
        let r = orient_consistently(&mut m, &t);
        let n0 = m.face_normals()[0];
        assert!(m.face_normals().iter().all(|n| n.dot(n0) > 0.999));
        assert_eq!(r.faces_flipped, 2);
    }

    proptest::proptest! {
        /// Any faces over a few vertices: where no manifold edge is wound the same way by its
        /// two faces, the walk flips nothing and finds no conflict (what lets orientation skip
        /// it); the reported flips are the faces that changed.
        #[test]
        fn the_walk_flips_nothing_in_an_agreeing_file(
            faces in proptest::collection::vec(proptest::array::uniform3(0u32..9), 1..30),
            corners in proptest::collection::vec(proptest::array::uniform3(-4i8..5), 9),
        ) {
            let mut m = Mesh {
                positions: corners.iter().map(|c| glam::Vec3::from(c.map(f32::from))).collect(),
                faces,
                ..Default::default()
            };
            let t = Topology::build(&m);
            let across = across(&m, &t);
            if !across.contains(&Across::Inconsistent) {
                let (flipped, conflicts) = breadth_first_flips(&t, &across);
                proptest::prop_assert!(!flipped.contains(&true));
                proptest::prop_assert_eq!(conflicts, 0);
            }
            let original = m.faces.clone();
            let r = orient_consistently(&mut m, &t);
            let changed = m.faces.iter().zip(&original).filter(|(a, b)| a != b).count();
            proptest::prop_assert_eq!(r.faces_flipped, changed);
        }

        /// Any set of faces of a closed sphere flipped, and the sphere perhaps turned inside
        /// out: orientation restores every face.
        #[test]
        fn any_flipped_faces_of_a_sphere_are_restored(
            flips in proptest::collection::vec(proptest::bool::ANY, 320),
            inside_out in proptest::bool::ANY,
        ) {
            let reference = procedural::icosphere(1.0, 2);
            let mut m = reference.clone();
            for (f, &flip) in flips.iter().enumerate() {
                if flip != inside_out {
                    m.flip_face(f);
                }
            }
            let t = Topology::build(&m);
            let r = orient_consistently(&mut m, &t);
            proptest::prop_assert_eq!(&m.faces, &reference.faces);
            proptest::prop_assert_eq!(r.orientation_conflicts, 0);
            let changed = flips.iter().filter(|&&f| f != inside_out).count();
            proptest::prop_assert_eq!(r.faces_flipped, changed);
        }
    }
}
