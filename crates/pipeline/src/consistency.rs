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
