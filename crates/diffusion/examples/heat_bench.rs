//! Times `heat::heat_diffuse` on a mesh file with random hits, and reports the peak memory:
//! `cargo run --release -p meshgaze-diffusion --example heat_bench -- MESH [HITS] [STEPS]
//! [CLUSTER]`. With CLUSTER (a fraction of the AABB diagonal) the hits fall on faces within that
//! distance of one random face, as from a few fixations; without it, uniformly over the faces.

use std::time::Instant;

use meshgaze_diffusion::heat::heat_diffuse;
use meshgaze_mesh::PreparedMesh;

/// Peak resident memory so far (Linux), in MiB.
fn peak_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .ok_or("usage: heat_bench MESH [HITS] [STEPS] [CLUSTER]")?;
    let hits: usize = args.next().map(|s| s.parse()).transpose()?.unwrap_or(3000);
    let steps: u32 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(4);
    let cluster: Option<f32> = args.next().map(|s| s.parse()).transpose()?;
    let start = Instant::now();
    let prepared = PreparedMesh::open(path.as_ref(), &Default::default())?;
    let (mesh, topology) = (&prepared.mesh, &prepared.topology);
    let nf = mesh.faces.len();
    println!(
        "loaded {nf} faces in {:.2} s, peak memory {:.0} MiB",
        start.elapsed().as_secs_f64(),
        peak_mib().unwrap_or(f64::NAN)
    );
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    let candidates: Vec<usize> = match cluster {
        Some(radius) => {
            let centroids = mesh.face_centroids();
            let centre = centroids[(next() % nf.max(1) as u64) as usize];
            let r = radius * mesh.aabb_diagonal();
            (0..nf)
                .filter(|&f| centroids[f].distance(centre) < r)
                .collect()
        }
        None => (0..nf).collect(),
    };
    let mut raw = vec![0.0; nf];
    for _ in 0..hits {
        if candidates.is_empty() {
            break;
        }
        let f = candidates[(next() % candidates.len() as u64) as usize];
        raw[f] += 1.0;
    }
    let sigma = 0.02 * mesh.aabb_diagonal() as f64;
    let start = Instant::now();
    let out = heat_diffuse(mesh, topology, &raw, sigma, steps);
    println!(
        "heat_diffuse: {nf} faces, {hits} hits on {} candidate faces, {steps} steps: {:.3} s, \
         max {:.3}, peak memory {:.0} MiB",
        candidates.len(),
        start.elapsed().as_secs_f64(),
        out.iter().copied().fold(0.0, f64::max),
        peak_mib().unwrap_or(f64::NAN)
    );
    let hash = out.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, v| {
        (h ^ v.to_bits()).wrapping_mul(0x100_0000_01b3)
    });
    println!("output hash {hash:016x}");
    Ok(())
}
