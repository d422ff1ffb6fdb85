//! Times `simulate` on the built-in demo scene with the paper's protocol (22 observers x 25 s at
//! 90 Hz) and prints a summary. Run with `cargo run --release -p meshgaze-simulate --example
//! demo_timing [SUBDIVISIONS]`; with a number, an icosphere of 20 x 4^SUBDIVISIONS faces (y up) is
//! timed instead.

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use meshgaze_gaze::UpAxis;
use meshgaze_mesh::procedural;
use meshgaze_simulate::{simulate, SimulatorParams, TargetSource};

fn main() {
    let subdivisions = std::env::args().nth(1).and_then(|a| a.parse::<u32>().ok());
    let (mesh, up_axis) = match subdivisions {
        Some(s) => (procedural::icosphere(1.0, s.min(8)), UpAxis::Y),
        None => (procedural::demo_scene(), UpAxis::Z),
    };
    let params = SimulatorParams {
        up_axis,
        ..Default::default()
    };
    let done = AtomicU64::new(0);
    let start = Instant::now();
    let sim = match simulate(&mesh, None, &params, &|n| {
        done.fetch_add(n, Ordering::Relaxed);
    }) {
        Ok(sim) => sim,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    };
    let elapsed = start.elapsed();
    let invalid = sim.recording.samples.iter().filter(|s| !s.valid).count();
    let fallback = sim
        .fixations
        .iter()
        .filter(|f| f.source != TargetSource::Truth)
        .count();
    println!(
        "{} faces, {} observers, {} samples ({} reported), {} invalid, {} fixations ({} fallback) in {:.3} s on {} threads",
        mesh.faces.len(),
        sim.recording.subjects.len(),
        sim.recording.samples.len(),
        done.load(Ordering::Relaxed),
        invalid,
        sim.fixations.len(),
        fallback,
        elapsed.as_secs_f64(),
        rayon::current_num_threads()
    );
}
