//! Times each diffusion method on a mesh and a `face_hits.npy`:
//! `cargo run --release -p meshgaze-diffusion --example time_diffusion -- MESH HITS.npy`.
use std::time::Instant;

use meshgaze_diffusion::{diffuse, DiffusionParams, HcdMode, Method};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 3 {
        eprintln!("usage: time_diffusion MESH HITS.npy [euclidean|geodesic|heat]");
        std::process::exit(2);
    }
    let p = match meshgaze_mesh::PreparedMesh::open(args[1].as_ref(), &Default::default()) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(1);
        }
    };
    let bytes = std::fs::read(&args[2]).unwrap_or_default();
    let hits = read_u32_npy(&bytes);
    let raw: Vec<f64> = hits.iter().map(|&h| h as f64).collect();
    println!(
        "{} faces, {} hit faces",
        raw.len(),
        raw.iter().filter(|&&v| v > 0.0).count()
    );
    let only = args.get(3).cloned().unwrap_or_default();
    for (m, mode) in [
        (Method::Euclidean, HcdMode::Geodesic),
        (Method::Hcd, HcdMode::Geodesic),
        (Method::Hcd, HcdMode::Heat),
    ] {
        let name = format!("{m:?}/{mode:?}");
        if !only.is_empty() && !name.to_lowercase().contains(&only) {
            continue;
        }
        let params = DiffusionParams {
            method: m,
            hcd_mode: mode,
            ..Default::default()
        };
        let t = Instant::now();
        let s = diffuse(&p.mesh, &p.topology, &raw, &params);
        println!(
            "{name}: {:.3} s (sum {:.3e})",
            t.elapsed().as_secs_f64(),
            s.iter().sum::<f64>()
        );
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
