//! Time of one `Evaluator::evaluate` on a map the size of a typical mesh (40k vertices, 10% of
//! them fixated, 2000 shuffled negatives, default parameters):
//! `cargo run --release -p meshgaze-metrics --example evaluate_speed`.

use std::time::Instant;

use meshgaze_metrics::{derive_fixations, Evaluator, MetricsParams};
use rand::{Rng, SeedableRng};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let n = 40_000;
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(1);
    let truth: Vec<f32> = (0..n)
        .map(|i| {
            let x = i as f32 / n as f32;
            (-(x - 0.4) * (x - 0.4) / 0.002).exp() + 0.5 * (-(x - 0.8) * (x - 0.8) / 0.001).exp()
        })
        .collect();
    let pred: Vec<f32> = truth
        .iter()
        .map(|&t| t + 0.2 * rng.random::<f32>())
        .collect();
    let fixations = derive_fixations(&truth, None)?.indices;
    let negatives: Vec<u32> = (0..2000).map(|_| rng.random_range(0..n as u32)).collect();
    let mask: Vec<bool> = (0..n).map(|i| i % 10 != 0).collect();
    let mut ev = Evaluator::new(MetricsParams::default())?;
    for (name, mask) in [("no mask", None), ("mask", Some(&mask[..]))] {
        let runs = 200;
        let t0 = Instant::now();
        let mut last = None;
        for _ in 0..runs {
            last = Some(ev.evaluate(&pred, &truth, &fixations, Some(&negatives), mask)?);
        }
        let per = t0.elapsed().as_secs_f64() / runs as f64;
        println!(
            "{name}: {:.3} ms per evaluation ({} locations, {} fixations); {:?}",
            per * 1e3,
            n,
            fixations.len(),
            last
        );
    }
    Ok(())
}
