//! Times the stages of loading and preparing meshes: parse (read and validate), weld,
//! topology and orientation, and the whole of `PreparedMesh::open` (load, topology,
//! orientation, normalization, hash), each the median of `--repeat` runs; then the vertex rows
//! of the topology that are built on first use (vertex faces and 1-ring, not part of `open`).
//!
//! `cargo run --release -p meshgaze-mesh --example load_stages -- [--repeat N] MESH...`
//!
//! `--no-weld` skips the weld stage (reported as 0). `--write-obj OUT MESH` instead writes MESH as a plain OBJ (`v` and `f` lines, coordinates
//! in the shortest form that reads back to the same `f32`), to time the OBJ reader on a mesh of
//! the same size.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use meshgaze_mesh::io::{self, LoadOptions};
use meshgaze_mesh::{PreparedMesh, Topology};

/// Weld tolerance for the weld stage: a fraction of the AABB diagonal, as `--weld` takes.
const WELD_TOLERANCE: f32 = 1e-6;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn write_obj(out: &Path, mesh: &Path) -> Result<(), Box<dyn std::error::Error>> {
    let (mesh, _) = io::load(mesh, &LoadOptions::default())?;
    let mut w = std::io::BufWriter::new(std::fs::File::create(out)?);
    for p in &mesh.positions {
        writeln!(w, "v {} {} {}", p.x, p.y, p.z)?;
    }
    for [a, b, c] in &mesh.faces {
        writeln!(w, "f {} {} {}", a + 1, b + 1, c + 1)?;
    }
    w.flush()?;
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1).peekable();
    let mut repeat = 5usize;
    let mut no_weld = false;
    let mut paths: Vec<PathBuf> = Vec::new();
    while let Some(a) = args.next() {
        if a == "--repeat" {
            repeat = args.next().ok_or("--repeat needs a number")?.parse()?;
        } else if a == "--no-weld" {
            no_weld = true;
        } else if a == "--write-obj" {
            let out = args.next().ok_or("--write-obj needs an output")?;
            let mesh = args.next().ok_or("--write-obj needs a mesh")?;
            return write_obj(Path::new(&out), Path::new(&mesh));
        } else {
            paths.push(a.into());
        }
    }
    let weld = LoadOptions {
        weld_tolerance: Some(WELD_TOLERANCE),
        ..LoadOptions::default()
    };
    println!("mesh\tparse_s\tweld_s\ttopology_s\torient_s\topen_s\tvertex_rows_s");
    for path in &paths {
        let mut stages: [Vec<f64>; 6] = Default::default();
        for _ in 0..repeat.max(1) {
            let t0 = Instant::now();
            let (mesh, report) = io::load(path, &LoadOptions::default())?;
            let t1 = Instant::now();
            if !no_weld {
                io::load(path, &weld)?;
            }
            let t2 = Instant::now();
            Topology::build(&mesh);
            let t3 = Instant::now();
            let copy = (mesh.clone(), report.clone());
            let copied = Instant::now();
            // Preparing builds the topology again, then orients (unless told to keep the
            // winding): orientation is the difference between the two.
            PreparedMesh::new(copy.0, copy.1, true);
            let t4 = Instant::now();
            let prepared = PreparedMesh::new(mesh, report, false);
            let t5 = Instant::now();
            let rows =
                prepared.topology.vertex_faces.rows() + prepared.topology.vertex_neighbors.rows();
            let t6 = Instant::now();
            std::hint::black_box(rows);
            stages[0].push((t1 - t0).as_secs_f64());
            // Welding is the difference between loading with and without it.
            stages[1].push(((t2 - t1).as_secs_f64() - (t1 - t0).as_secs_f64()).max(0.0));
            stages[2].push((t3 - t2).as_secs_f64());
            stages[3].push(((t5 - t4).as_secs_f64() - (t4 - copied).as_secs_f64()).max(0.0));
            // What `PreparedMesh::open` costs: loading, then preparing with orientation.
            stages[4].push((t1 - t0).as_secs_f64() + (t5 - t4).as_secs_f64());
            stages[5].push((t6 - t5).as_secs_f64());
        }
        let [parse, weld, topology, orient, open, rows] = stages.map(median);
        println!(
            "{}\t{parse:.3}\t{weld:.3}\t{topology:.3}\t{orient:.3}\t{open:.3}\t{rows:.3}",
            path.display()
        );
    }
    Ok(())
}
