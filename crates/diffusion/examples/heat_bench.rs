//! Times the heat mode phase by phase (wall and CPU time of each) on a mesh file:
//!
//! `cargo run --release -p meshgaze-diffusion --example heat_bench -- MESH [OPTIONS]`
//!
//! - `--hits FILE.npy`: the hits of a recording (`face_hits.npy` from `meshgaze sample`);
//! - `--random N` (default 3000) and `--cluster R`: N random hits, uniformly over the faces or,
//!   with R (a fraction of the AABB diagonal), on the faces within R of one random face;
//! - `--nested`: the nested-surface case built from MESH (a cortical surface in mm): MESH plus
//!   a copy moved 2 mm inward along the vertex normals, 0 mm on the 10% of vertices with the
//!   largest x (where the copies coincide, as pial and white surfaces do at the medial wall),
//!   and 30,000 random faces of the outer copy hit 1 + Poisson(3) times (seeded); heat on it is
//!   compared with geodesic and with heat on the outer surface alone;
//! - `--write DIR` (with `--nested`): also write the case as `DIR/nested.ply` and
//!   `DIR/face_hits.npy`, for `meshgaze diffuse` and `time_diffusion`;
//! - `--geodesic`: also time the geodesic mode on the same hits;
//! - `--steps S` (default 4), `--repeat K` (default 1).
//!
//! The last line is a one-line summary. Run it with `RAYON_NUM_THREADS=1` and `=2` to compare
//! thread counts: the output hash must not change.

use std::time::Instant;

use meshgaze_diffusion::bench::{heat_diffuse_phases, peak_mib, process_cpu_secs};
use meshgaze_diffusion::{diffuse, DiffusionParams, HcdMode, Method};
use meshgaze_mesh::{Mesh, PreparedMesh, Topology};
use rand::seq::index::sample;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Poisson};
use rand_pcg::Pcg64Mcg;

/// The nested case: inward offset of the inner copy (mm), the share of vertices (largest x)
/// left in place, the number of hit faces, the mean of the Poisson extra hits and the seed.
const NESTED_OFFSET_MM: f32 = 2.0;
const NESTED_COINCIDENT_SHARE: f64 = 0.1;
const NESTED_HIT_FACES: usize = 30_000;
const NESTED_EXTRA_HITS_MEAN: f64 = 3.0;
const NESTED_SEED: u64 = 1;

/// FNV-1a over the bits of `out`: equal hashes, equal results.
fn hash(out: &[f64]) -> u64 {
    out.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, v| {
        (h ^ v.to_bits()).wrapping_mul(0x100_0000_01b3)
    })
}

/// Minimal reader for the uint32 .npy files meshgaze writes (header then raw little-endian).
fn read_u32_npy(bytes: &[u8]) -> Result<Vec<u32>, String> {
    let header_len = bytes
        .get(8..10)
        .map(|b| u16::from_le_bytes([b[0], b[1]]) as usize)
        .ok_or("not a .npy file")?;
    let data = bytes.get(10 + header_len..).ok_or("truncated .npy file")?;
    Ok(data
        .chunks_exact(4)
        .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect())
}

/// Writes `mesh` as binary PLY and `hits` as a uint32 .npy into `dir`.
fn write_case(dir: &std::path::Path, mesh: &Mesh, hits: &[f64]) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    let mut ply = format!(
        "ply\nformat binary_little_endian 1.0\nelement vertex {}\nproperty float x\n\
         property float y\nproperty float z\nelement face {}\n\
         property list uchar int vertex_indices\nend_header\n",
        mesh.positions.len(),
        mesh.faces.len()
    )
    .into_bytes();
    for p in &mesh.positions {
        for c in p.to_array() {
            ply.extend_from_slice(&c.to_le_bytes());
        }
    }
    for f in &mesh.faces {
        ply.push(3);
        for &i in f {
            ply.extend_from_slice(&(i as i32).to_le_bytes());
        }
    }
    std::fs::write(dir.join("nested.ply"), ply)?;
    let mut header = format!(
        "{{'descr': '<u4', 'fortran_order': False, 'shape': ({},), }}",
        hits.len()
    );
    // The header (with the 10-byte preamble) is padded to a multiple of 64 bytes.
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut npy = b"\x93NUMPY\x01\x00".to_vec();
    npy.extend_from_slice(&(header.len() as u16).to_le_bytes());
    npy.extend_from_slice(header.as_bytes());
    for &h in hits {
        npy.extend_from_slice(&(h as u32).to_le_bytes());
    }
    std::fs::write(dir.join("face_hits.npy"), npy)
}

/// Heat on `mesh` with per-phase timings printed; returns (wall, CPU, hash, result).
fn time_heat(
    label: &str,
    mesh: &Mesh,
    topology: &Topology,
    raw: &[f64],
    steps: u32,
) -> (f64, f64, u64, Vec<f64>) {
    let params = DiffusionParams {
        heat_steps: steps,
        ..Default::default()
    };
    let (wall, cpu) = (Instant::now(), process_cpu_secs());
    let (out, phases) = heat_diffuse_phases(mesh, topology, raw, &params);
    let (wall, cpu) = (wall.elapsed().as_secs_f64(), process_cpu_secs() - cpu);
    for p in &phases {
        println!(
            "  {label} {:<45} {:7.3} s wall {:7.2} s cpu",
            p.name, p.wall_s, p.cpu_s
        );
    }
    let h = hash(&out);
    println!(
        "  {label} heat total: {} faces, {steps} steps: {wall:.3} s wall, {cpu:.2} s cpu, max \
         {:.4}, peak memory {:.0} MiB, output hash {h:016x}",
        mesh.faces.len(),
        out.iter().copied().fold(0.0, f64::max),
        peak_mib()
    );
    (wall, cpu, h, out)
}

/// The geodesic mode with the default parameters: (wall, CPU, result).
fn time_geodesic(mesh: &Mesh, topology: &Topology, raw: &[f64]) -> (f64, f64, Vec<f64>) {
    let params = DiffusionParams {
        method: Method::Hcd,
        hcd_mode: HcdMode::Geodesic,
        ..Default::default()
    };
    let (wall, cpu) = (Instant::now(), process_cpu_secs());
    let out = diffuse(mesh, topology, raw, &params);
    let (wall, cpu) = (wall.elapsed().as_secs_f64(), process_cpu_secs() - cpu);
    println!("  geodesic total: {wall:.3} s wall, {cpu:.2} s cpu");
    (wall, cpu, out)
}

/// `mesh` plus its copy moved `NESTED_OFFSET_MM` inward along the (area-weighted) vertex
/// normals, except the `NESTED_COINCIDENT_SHARE` of vertices with the largest x.
fn nested(mesh: &Mesh) -> Mesh {
    let nv = mesh.positions.len();
    let mut normals = vec![glam::Vec3::ZERO; nv];
    for face in &mesh.faces {
        let [a, b, c] = face.map(|i| mesh.positions[i as usize]);
        let n = (b - a).cross(c - a);
        for &i in face {
            normals[i as usize] += n;
        }
    }
    let mut by_x: Vec<u32> = (0..nv as u32).collect();
    by_x.sort_by(|&u, &v| {
        mesh.positions[u as usize]
            .x
            .total_cmp(&mesh.positions[v as usize].x)
    });
    let kept = (NESTED_COINCIDENT_SHARE * nv as f64).round() as usize;
    let mut offset = vec![NESTED_OFFSET_MM; nv];
    for &v in &by_x[nv - kept..] {
        offset[v as usize] = 0.0;
    }
    let inner = (0..nv).map(|v| mesh.positions[v] - normals[v].normalize_or_zero() * offset[v]);
    let mut out = Mesh {
        positions: mesh.positions.iter().copied().chain(inner).collect(),
        faces: mesh.faces.clone(),
        vertex_colors: None,
        uvs: None,
        vertex_quality: None,
    };
    out.faces
        .extend(mesh.faces.iter().map(|f| f.map(|i| i + nv as u32)));
    out
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let path = args.first().ok_or(
        "usage: heat_bench MESH [--hits FILE.npy | --random N [--cluster R] | --nested] \
         [--geodesic] [--steps S] [--repeat K]",
    )?;
    let option = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1))
    };
    let flag = |name: &str| args.iter().any(|a| a == name);
    let steps: u32 = option("--steps")
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(4);
    let repeat: usize = option("--repeat")
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(1);
    let threads = rayon::current_num_threads();
    let start = Instant::now();
    let prepared = PreparedMesh::open(path.as_ref(), &Default::default())?;
    println!(
        "loaded {} faces in {:.2} s; {threads} threads; load {}",
        prepared.mesh.faces.len(),
        start.elapsed().as_secs_f64(),
        std::fs::read_to_string("/proc/loadavg")
            .unwrap_or_default()
            .trim()
    );
    if flag("--nested") {
        let outer = &prepared.mesh;
        let nf = outer.faces.len();
        let mesh = nested(outer);
        let topology = Topology::build(&mesh);
        let mut rng = Pcg64Mcg::seed_from_u64(NESTED_SEED);
        let poisson = Poisson::new(NESTED_EXTRA_HITS_MEAN)?;
        let mut raw = vec![0.0; mesh.faces.len()];
        for f in sample(&mut rng, nf, NESTED_HIT_FACES.min(nf)) {
            raw[f] = 1.0 + poisson.sample(&mut rng);
        }
        if let Some(dir) = option("--write") {
            write_case(dir.as_ref(), &mesh, &raw)?;
        }
        println!(
            "nested: {} faces, {} components, {} hit faces, {} hits",
            mesh.faces.len(),
            topology.stats.components,
            raw.iter().filter(|&&v| v > 0.0).count(),
            raw.iter().sum::<f64>()
        );
        for rep in 0..repeat {
            let (hw, hc, h, heat) = time_heat("nested", &mesh, &topology, &raw, steps);
            let (gw, gc, geo) = time_geodesic(&mesh, &topology, &raw);
            let (ow, oc, _, _) = time_heat("outer", outer, &prepared.topology, &raw[..nf], steps);
            let inner_mass: f64 = heat[nf..].iter().sum();
            let cc = meshgaze_metrics::cc(&heat, &geo).unwrap_or(f64::NAN);
            println!(
                "summary #{rep}: nested, {threads} threads: heat {hw:.3} s ({hc:.2} s cpu), \
                 geodesic {gw:.3} s ({gc:.2} s cpu), outer alone heat {ow:.3} s ({oc:.2} s \
                 cpu); CC(heat, geodesic) {cc:.4}, heat on the inner copy {inner_mass:.3e}; \
                 hash {h:016x}"
            );
        }
        return Ok(());
    }
    let (mesh, topology) = (&prepared.mesh, &prepared.topology);
    let nf = mesh.faces.len();
    let raw: Vec<f64> = if let Some(file) = option("--hits") {
        let hits = read_u32_npy(&std::fs::read(file)?)?;
        if hits.len() != nf {
            return Err(format!("{file}: {} entries for {nf} faces", hits.len()).into());
        }
        hits.iter().map(|&h| h as f64).collect()
    } else {
        let n: usize = option("--random")
            .map(|s| s.parse())
            .transpose()?
            .unwrap_or(3000);
        let cluster: Option<f32> = option("--cluster").map(|s| s.parse()).transpose()?;
        let mut rng = Pcg64Mcg::seed_from_u64(NESTED_SEED);
        let candidates: Vec<usize> = match cluster {
            Some(radius) => {
                let centroids = mesh.face_centroids();
                let centre = centroids[rng.random_range(0..nf.max(1))];
                let r = radius * mesh.aabb_diagonal();
                (0..nf)
                    .filter(|&f| centroids[f].distance(centre) < r)
                    .collect()
            }
            None => (0..nf).collect(),
        };
        let mut raw = vec![0.0; nf];
        if !candidates.is_empty() {
            for _ in 0..n {
                raw[candidates[rng.random_range(0..candidates.len())]] += 1.0;
            }
        }
        raw
    };
    println!(
        "{} hit faces, {} hits",
        raw.iter().filter(|&&v| v > 0.0).count(),
        raw.iter().sum::<f64>()
    );
    for rep in 0..repeat {
        let (hw, hc, h, _) = time_heat("", mesh, topology, &raw, steps);
        let geodesic = flag("--geodesic").then(|| time_geodesic(mesh, topology, &raw));
        let geo = geodesic.map_or(String::new(), |(w, c, _)| {
            format!(", geodesic {w:.3} s ({c:.2} s cpu)")
        });
        println!(
            "summary #{rep}: {nf} faces, {threads} threads: heat {hw:.3} s ({hc:.2} s cpu){geo}; \
             hash {h:016x}"
        );
    }
    Ok(())
}
