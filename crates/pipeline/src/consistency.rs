//! Internal consistency of one pipeline (Eq. 12): the CC of the maps of the odd and the even
//! samples, and of random halves of the subjects (seeded).

use meshgaze_core::seed::{resample_stream, ShuffleRng};
use meshgaze_diffusion::PreparedDiffusion;
use meshgaze_map::MapParams;
use meshgaze_mesh::PreparedMesh;
use rand::seq::SliceRandom;

use crate::ground_truth::saliency_map;
use crate::hits::Hits;
use crate::records::Consistency;

/// Two disjoint halves of `0..n` (sizes `n / 2` and `n - n / 2`).
pub fn random_halves(n: usize, rng: &mut ShuffleRng) -> (Vec<usize>, Vec<usize>) {
    let mut order: Vec<usize> = (0..n).collect();
    order.shuffle(rng);
    let b = order.split_off(n / 2);
    (order, b)
}

/// IC odd/even (Eq. 12) and the mean split-half CC over `splits` random halves of the
/// subjects, every map built on `kernel`.
pub fn consistency(
    prepared: &PreparedMesh,
    kernel: &PreparedDiffusion,
    hits: &Hits,
    map: &MapParams,
    splits: usize,
    seed: u64,
) -> Consistency {
    let psi = |h: &[f64]| saliency_map(prepared, kernel, h, map).vertex_saliency;
    let ic_odd_even = meshgaze_metrics::cc(&psi(&hits.odd()), &psi(&hits.even()));
    let n = hits.subjects();
    let mut values = Vec::new();
    if n >= 2 {
        for k in 0..splits {
            // The same seeded halves as `meshgaze study` (stream 1).
            let (a, b) = random_halves(n, &mut resample_stream(seed, 1, k as u64));
            if let Some(c) =
                meshgaze_metrics::cc(&psi(&hits.sum_subjects(&a)), &psi(&hits.sum_subjects(&b)))
            {
                values.push(c);
            }
        }
    }
    Consistency {
        ic_odd_even,
        ic_split_half: (!values.is_empty())
            .then(|| values.iter().sum::<f64>() / values.len() as f64),
        split_half_values: values,
    }
}

#[cfg(test)]
mod tests {
    use meshgaze_diffusion::DiffusionParams;
    use meshgaze_mesh::procedural;
    use meshgaze_sampling::FaceHits;

    use super::*;

    fn hits(odd: Vec<u32>, even: Vec<u32>, subjects: Vec<Vec<u32>>) -> Hits {
        let face_hits = odd.iter().zip(&even).map(|(a, b)| a + b).collect();
        Hits::Counts(FaceHits {
            face_hits,
            face_hits_odd: odd,
            face_hits_even: even,
            face_hits_by_subject: subjects,
        })
    }

    /// Identical odd and even hits agree perfectly; disjoint spots on opposite sides of a
    /// sphere do not; one subject has no split halves.
    #[test]
    fn odd_even_consistency_follows_the_hits() {
        let p = PreparedMesh::procedural(procedural::icosphere(1.0, 3));
        let n = p.mesh.faces.len();
        let kernel = PreparedDiffusion::new(&p.mesh, &p.topology, &DiffusionParams::default());
        let map = MapParams::default();
        let spot = |f0: usize| (0..n).map(|f| u32::from(f == f0)).collect::<Vec<u32>>();
        let same = hits(spot(0), spot(0), vec![spot(0)]);
        let c = consistency(&p, &kernel, &same, &map, 5, 0);
        assert!((c.ic_odd_even.unwrap() - 1.0).abs() < 1e-9, "{c:?}");
        assert!(c.ic_split_half.is_none() && c.split_half_values.is_empty());
        let far = (0..n)
            .max_by(|&a, &b| {
                let d = |f: usize| -> f32 {
                    let c = |g: usize| {
                        p.mesh.faces[g]
                            .iter()
                            .map(|&v| p.mesh.positions[v as usize])
                            .sum::<glam::Vec3>()
                    };
                    c(f).distance(c(0))
                };
                d(a).total_cmp(&d(b))
            })
            .unwrap();
        let apart = hits(spot(0), spot(far), vec![spot(0), spot(far)]);
        let c = consistency(&p, &kernel, &apart, &map, 3, 7);
        assert!(c.ic_odd_even.unwrap() < 0.2, "{c:?}");
        assert_eq!(c.split_half_values.len(), 3);
    }

    /// The halves are a partition of the subjects, and the same seed gives the same halves.
    #[test]
    fn random_halves_partition_the_subjects() {
        for n in [2, 5, 22] {
            let (a, b) = random_halves(n, &mut resample_stream(3, 1, 0));
            assert_eq!((a.len(), b.len()), (n / 2, n - n / 2));
            let mut all: Vec<usize> = a.iter().chain(&b).copied().collect();
            all.sort_unstable();
            assert_eq!(all, (0..n).collect::<Vec<_>>());
            assert_eq!((a, b), random_halves(n, &mut resample_stream(3, 1, 0)));
        }
    }
}
