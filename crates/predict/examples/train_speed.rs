//! Time per training epoch (one step on one ~40k-face mesh, 4096 points) and peak memory, for
//! one architecture and width per run, since peak memory (VmHWM) only grows within a process.
//!
//! `cargo run --release -p meshgaze-predict --example train_speed -- [pointnet|dgcnn] [width] [epochs] [points]`

use meshgaze_mesh::procedural;
use meshgaze_predict::learned::{train, Architecture, Provenance, TrainParams, TrainingMesh};

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let architecture = match args.first().map(String::as_str) {
        None | Some("pointnet") => Architecture::PointNet,
        Some("dgcnn") => Architecture::Dgcnn,
        Some(other) => return Err(format!("unknown architecture {other}")),
    };
    let parse = |i: usize, default: f32| -> Result<f32, String> {
        args.get(i).map_or(Ok(default), |s| {
            s.parse().map_err(|e| format!("argument {i} {s:?}: {e}"))
        })
    };
    let width = parse(1, 1.0)?;
    let epochs = parse(2, 4.0)? as usize;
    let points = parse(3, 4096.0)? as usize;
    // A 142 x 142 grid (40328 faces) with a bump and a blob of saliency.
    let mut mesh = procedural::grid_plane(1.0, 142);
    for p in &mut mesh.positions {
        p.z = 0.1 * (-((p.x + 0.2).powi(2) + p.y.powi(2)) / 0.02).exp();
    }
    let target: Vec<f32> = mesh
        .positions
        .iter()
        .map(|p| (-((p.x - 0.2).powi(2) + p.y.powi(2)) / 0.05).exp())
        .collect();
    let params = TrainParams {
        architecture,
        width,
        epochs,
        points,
        ..Default::default()
    };
    let set = [TrainingMesh {
        mesh: &mesh,
        target: &target,
    }];
    let (_, records) = train(&set, &params, Provenance::default(), &mut |r| {
        eprintln!("epoch {} loss {:.4} {:.3} s", r.epoch, r.loss, r.seconds);
    })
    .map_err(|e| e.to_string())?;
    // The first epoch includes allocation warm-up; report the mean of the rest.
    let rest = &records[1.min(records.len() - 1)..];
    let mean = rest.iter().map(|r| r.seconds).sum::<f64>() / rest.len() as f64;
    let hwm = meshgaze_core::process::peak_mib();
    println!(
        "{architecture:?} width {width} faces {} points {}: {mean:.3} s/epoch, peak {hwm:.0} MiB",
        mesh.faces.len(),
        params.points
    );
    Ok(())
}
