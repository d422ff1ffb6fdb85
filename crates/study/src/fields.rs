//! Per-participant fields: steps 3-5 of the GT pipeline (diffusion, Eq. 9; face-to-vertex,
//! Eq. 10; Laplacian smoothing, Eq. 11) are linear in the hits, so the ground truth of any
//! multiset of participants is the min-max normalized sum of their fields. The study builds one
//! field per (participant, sample parity) once and then forms every split, bootstrap replicate
//! and sample-efficiency subset by addition, instead of re-diffusing each.

use meshgaze_diffusion::PreparedDiffusion;
use meshgaze_map::{normalize_min_max, MapParams};
use meshgaze_mesh::PreparedMesh;
use meshgaze_pipeline::ground_truth::unnormalized_field;
use rayon::prelude::*;

/// Which samples of each participant: all, odd-numbered or even-numbered (Eq. 12).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Parity {
    Both,
    Odd,
    Even,
}

/// One pipeline's un-normalized per-vertex fields, one per (participant, sample parity).
pub struct SubjectFields {
    vertices: usize,
    subjects: usize,
    /// Part `2 s + p` (p = sample index parity, 1 = odd) at `[(2 s + p) * vertices ..]`.
    data: Vec<f32>,
}

impl SubjectFields {
    #[cfg(test)]
    /// Diffuses and maps each part's hits. `parts[2 s + p]` are the kept hits per face of
    /// participant `s` from the samples of index parity `p`; parts without hits cost nothing.
    pub fn build(
        prepared: &PreparedMesh,
        parts: &[Vec<u32>],
        diffusion: &meshgaze_diffusion::DiffusionParams,
        map: &MapParams,
    ) -> SubjectFields {
        let kernel = PreparedDiffusion::new(&prepared.mesh, &prepared.topology, diffusion);
        Self::build_with(prepared, &kernel, parts, map)
    }

    /// [`SubjectFields::build`] with a diffusion prepared once for the mesh and parameters, so
    /// that the all-participant map and every pipeline's parts share it.
    pub fn build_with(
        prepared: &PreparedMesh,
        kernel: &PreparedDiffusion,
        parts: &[Vec<u32>],
        map: &MapParams,
    ) -> SubjectFields {
        let vertices = prepared.mesh.positions.len();
        let fields: Vec<Vec<f32>> = parts
            .par_iter()
            .map(|hits| unnormalized_field(prepared, kernel, hits, map))
            .collect();
        let mut data = Vec::with_capacity(vertices * parts.len());
        for f in &fields {
            data.extend_from_slice(f);
        }
        SubjectFields {
            vertices,
            subjects: parts.len() / 2,
            data,
        }
    }

    /// Number of participants.
    pub fn subjects(&self) -> usize {
        self.subjects
    }

    fn part(&self, subject: usize, parity: u32) -> &[f32] {
        let k = 2 * subject + parity as usize;
        &self.data[k * self.vertices..(k + 1) * self.vertices]
    }

    /// The sum of the fields of `subjects` (repeats count again, as in a bootstrap sample).
    pub fn sum(&self, subjects: &[usize], parity: Parity) -> Vec<f64> {
        let mut out = vec![0.0f64; self.vertices];
        let parities: &[u32] = match parity {
            Parity::Both => &[0, 1],
            Parity::Odd => &[1],
            Parity::Even => &[0],
        };
        // Block by block, so that a block of the sum stays in cache while every part is added
        // to it; each vertex still adds its parts in the same order, so the sum is the same.
        const BLOCK: usize = 4096;
        for (b, chunk) in out.chunks_mut(BLOCK).enumerate() {
            let lo = b * BLOCK;
            for &s in subjects {
                for &p in parities {
                    let part = &self.part(s, p)[lo..lo + chunk.len()];
                    for (o, &v) in chunk.iter_mut().zip(part) {
                        *o += v as f64;
                    }
                }
            }
        }
        out
    }

    /// The per-vertex ground truth of `subjects`: the normalized sum of their fields, equal
    /// (up to rounding) to `build_map` on their summed hits.
    pub fn map(&self, subjects: &[usize], parity: Parity) -> Vec<f32> {
        normalize_min_max(&self.sum(subjects, parity))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use meshgaze_diffusion::{diffuse, DiffusionParams, Method};
    use meshgaze_map::{build_map, face_to_vertex, laplacian_smooth};
    use meshgaze_mesh::procedural;

    fn prepared() -> PreparedMesh {
        let mesh = procedural::icosphere(1.0, 3);
        PreparedMesh::procedural(mesh)
    }

    /// Hits of 3 participants x 2 parities on a few faces each.
    fn parts(faces: usize) -> Vec<Vec<u32>> {
        (0..6)
            .map(|k| {
                let mut h = vec![0u32; faces];
                for j in 0..5 {
                    h[(k * 97 + j * 31) % faces] += (1 + j) as u32;
                }
                h
            })
            .collect()
    }

    #[test]
    fn sums_of_fields_equal_the_map_of_summed_hits() {
        let p = prepared();
        let parts = parts(p.mesh.faces.len());
        let map = MapParams::default();
        for method in [Method::Direct, Method::Euclidean, Method::Hcd] {
            let diffusion = DiffusionParams {
                method,
                sigma: 0.1,
                ..Default::default()
            };
            let fields = SubjectFields::build(&p, &parts, &diffusion, &map);
            assert_eq!(fields.subjects(), 3);
            // Participants 0 and 2, all samples; and participant 1's odd samples only.
            let mut hits = vec![0u32; p.mesh.faces.len()];
            for k in [0, 1, 4, 5] {
                for (h, &v) in hits.iter_mut().zip(&parts[k]) {
                    *h += v;
                }
            }
            let raw: Vec<f64> = hits.iter().map(|&h| h as f64).collect();
            let direct = build_map(
                &p.topology,
                &diffuse(&p.mesh, &p.topology, &raw, &diffusion),
                &map,
            );
            let summed = fields.map(&[0, 2], Parity::Both);
            let worst = direct
                .vertex_saliency
                .iter()
                .zip(&summed)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0f32, f32::max);
            // HCD's geodesic mode clusters hit faces by the hit set, so it is linear only up to
            // its stated clustering error; the others are linear up to rounding.
            let tolerance = if method == Method::Hcd { 0.03 } else { 1e-4 };
            assert!(worst < tolerance, "{method:?}: {worst}");
            let odd = fields.map(&[1], Parity::Odd);
            let expected = normalize_min_max(&laplacian_smooth(
                &p.topology,
                &face_to_vertex(
                    &p.topology,
                    &diffuse(
                        &p.mesh,
                        &p.topology,
                        &parts[3].iter().map(|&h| h as f64).collect::<Vec<_>>(),
                        &diffusion,
                    ),
                ),
                map.smoothing_lambda,
                map.smoothing_iterations,
            ));
            // Fields are stored as f32: equal up to single-precision rounding.
            let worst = odd
                .iter()
                .zip(&expected)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0f32, f32::max);
            assert!(worst < 1e-5, "{method:?}: {worst}");
        }
    }

    #[test]
    fn repeated_subjects_count_twice_and_empty_sets_are_zero() {
        let p = prepared();
        let parts = parts(p.mesh.faces.len());
        let diffusion = DiffusionParams {
            method: Method::Direct,
            ..Default::default()
        };
        let fields = SubjectFields::build(&p, &parts, &diffusion, &MapParams::default());
        let once = fields.sum(&[1], Parity::Both);
        let twice = fields.sum(&[1, 1], Parity::Both);
        for (a, b) in once.iter().zip(&twice) {
            assert!((2.0 * a - b).abs() < 1e-9);
        }
        assert!(fields.map(&[], Parity::Both).iter().all(|&v| v == 0.0));
        let both = fields.sum(&[2], Parity::Both);
        let odd = fields.sum(&[2], Parity::Odd);
        let even = fields.sum(&[2], Parity::Even);
        for ((b, o), e) in both.iter().zip(&odd).zip(&even) {
            assert!((b - o - e).abs() < 1e-9);
        }
    }
}
