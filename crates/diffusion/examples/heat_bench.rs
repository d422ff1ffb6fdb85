//! Times `heat::heat_diffuse` on a mesh file with random hits, for peak-memory measurements
//! (`/usr/bin/time -v`): `cargo run --release -p meshgaze-diffusion --example heat_bench --
//! MESH [HITS] [STEPS]`.

use std::time::Instant;

use meshgaze_diffusion::heat::heat_diffuse;
use meshgaze_mesh::PreparedMesh;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let path = args.next().ok_or("usage: heat_bench MESH [HITS] [STEPS]")?;
    let hits: usize = args.next().map(|s| s.parse()).transpose()?.unwrap_or(3000);
    let steps: u32 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(4);
    let start = Instant::now();
    let prepared = PreparedMesh::open(path.as_ref(), &Default::default())?;
    let (mesh, topology) = (&prepared.mesh, &prepared.topology);
    println!("loaded {} faces in {:.2} s", mesh.faces.len(), start.elapsed().as_secs_f64());
    let nf = mesh.faces.len().max(1);
    let mut raw = vec![0.0; mesh.faces.len()];
    let mut state = 0x2545_f491_4f6c_dd1du64;
    for _ in 0..hits {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        if let Some(v) = raw.get_mut((state % nf as u64) as usize) {
            *v += 1.0;
        }
    }
    let sigma = 0.02 * mesh.aabb_diagonal() as f64;
    let start = Instant::now();
    let out = heat_diffuse(mesh, topology, &raw, sigma, steps);
    println!(
        "heat_diffuse: {} faces, {hits} hits, {steps} steps: {:.3} s (max {:.3})",
        mesh.faces.len(),
        start.elapsed().as_secs_f64(),
        out.iter().copied().fold(0.0, f64::max)
    );
    Ok(())
}
