//! Times each diffusion method on a mesh and a `face_hits.npy`, against the previous
//! implementation of each (kept as `*_reference` in the library) on the same input and in the
//! same run:
//! `cargo run --release -p meshgaze-diffusion --example time_diffusion -- MESH HITS.npy
//! [euclidean|geodesic|heat|all] [REPEATS] [--no-reference]`.
//!
//! Per method and repeat it prints the wall time of the current and of the reference code, the
//! load average before each, and how far apart their results are (largest difference as a
//! fraction of the reference's peak, and Pearson's CC), plus the peak memory of the process.
use std::time::Instant;

use meshgaze_diffusion::bench::{peak_mib, process_cpu_secs};
use meshgaze_diffusion::{reference, DiffusionParams, HcdMode, Method};
use meshgaze_mesh::PreparedMesh;

/// The one-minute load average (Linux).
fn load() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|s| s.split_whitespace().next().map(str::to_owned))
        .unwrap_or_else(|| "?".into())
}

/// Runs `f`: its result, wall time, CPU time and the load average before it.
fn timed(f: impl FnOnce() -> Vec<f64>) -> (Vec<f64>, f64, f64, String) {
    let l = load();
    let (t, c) = (Instant::now(), process_cpu_secs());
    let out = f();
    (out, t.elapsed().as_secs_f64(), process_cpu_secs() - c, l)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 3 {
        eprintln!(
            "usage: time_diffusion MESH HITS.npy [euclidean|geodesic|heat|all] [REPEATS] \
             [--no-reference]"
        );
        std::process::exit(2);
    }
    let p = match PreparedMesh::open(args[1].as_ref(), &Default::default()) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(1);
        }
    };
    let bytes = std::fs::read(&args[2]).unwrap_or_default();
    let raw: Vec<f64> = read_u32_npy(&bytes).iter().map(|&h| h as f64).collect();
    let only = args.get(3).cloned().unwrap_or_else(|| "all".into());
    let repeats: usize = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(1);
    let reference = !args.iter().any(|a| a == "--no-reference");
    println!(
        "{}: {} faces, {} hit faces, {} rayon threads",
        args[1],
        raw.len(),
        raw.iter().filter(|&&v| v > 0.0).count(),
        rayon::current_num_threads()
    );
    let (mesh, topo) = (&p.mesh, &p.topology);
    let params = DiffusionParams::default();
    let sigma = params.sigma * mesh.aabb_diagonal() as f64;
    let cutoff = params.cutoff_sigmas * sigma;
    let merge = params.merge_radius_sigmas * sigma;
    for (name, method, mode) in [
        ("euclidean", Method::Euclidean, HcdMode::Geodesic),
        ("geodesic", Method::Hcd, HcdMode::Geodesic),
        ("heat", Method::Hcd, HcdMode::Heat),
    ] {
        if only != "all" && only != name {
            continue;
        }
        let params = DiffusionParams {
            method,
            hcd_mode: mode,
            ..params.clone()
        };
        for rep in 0..repeats {
            let (new, secs, cpu, l) =
                timed(|| meshgaze_diffusion::diffuse(mesh, topo, &raw, &params));
            print!("{name} #{rep}: {secs:.3} s, cpu {cpu:.2} s (load {l})");
            if reference {
                let (old, old_secs, old_cpu, old_l) = timed(|| match name {
                    "euclidean" => {
                        reference::euclidean_diffuse_reference(mesh, &raw, sigma, cutoff)
                    }
                    "geodesic" => reference::geodesic_diffuse_reference(
                        mesh, topo, &raw, sigma, cutoff, merge,
                    ),
                    _ => reference::heat_diffuse_reference(
                        mesh,
                        topo,
                        &raw,
                        sigma,
                        params.heat_steps,
                    ),
                });
                let peak = old.iter().copied().fold(0.0, f64::max);
                let diff = new
                    .iter()
                    .zip(&old)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                print!(
                    "; reference {old_secs:.3} s, cpu {old_cpu:.2} s (load {old_l}); max \
                     difference {:.2e} of the peak, CC {:.6}",
                    diff / peak,
                    meshgaze_metrics::cc(&new, &old).unwrap_or(f64::NAN)
                );
            }
            println!(", peak memory {:.0} MiB", peak_mib());
        }
    }
}

/// Minimal reader for the uint32 .npy files meshgaze writes (header then raw little-endian).
fn read_u32_npy(bytes: &[u8]) -> Vec<u32> {
    if bytes.len() < 10 {
        return Vec::new();
    }
    let header_len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    bytes[10 + header_len..]
        .chunks_exact(4)
        .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}
