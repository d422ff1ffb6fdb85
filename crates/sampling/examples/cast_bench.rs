//! Ray casting throughput on a real mesh and recording: BVH build time, and rays per second of
//! the sampling stage (`sample_recording`, View Cone Sampling with default parameters).
//!
//! ```text
//! cargo run --release -p meshgaze-sampling --example cast_bench -- \
//!     MESH RECORDING.csv SCENE.toml [--reps N] [--compare] [--builds] [--visibility] [--orders]
//!     [--dump DIR]
//! ```
//!
//! The thread count is rayon's (`RAYON_NUM_THREADS`). `--builds` alternates the default BVH
//! build ([`Caster::BUILD`]) with obvhs' `fast_build` preset (the build before it), `--reps`
//! rounds of a build and a cast each, so that a faster build is seen not to cost casting
//! speed. `--visibility` times the visibility masks of the recording (`recording_visibility`,
//! with the hit faces known visible, as `meshgaze sample` computes them), `--reps` times.
//! `--orders` times casting alone on the calling thread with the samples in three orders
//! (spatial, as `sample_recording` casts them; the recording's; and arrival order, tick by
//! tick, as a live server receives many participants), checking that every order gives the
//! same hits.
//! `--compare` also times the previous
//! caster (one ray at a time through an obvhs CWBVH, samples in recording order, as the
//! sampling stage used to run) and checks that both give every ray the same face. `--dump`
//! writes every VCS ray and its closest hit as `.npy` files into DIR, for casting the same rays
//! with another ray tracer (`scripts/embree_reference.py`): `vertices.npy` (f32, 3 per vertex),
//! `triangles.npy` (u32, 3 per face), `rays.npy` (f32, origin and direction per ray),
//! `hit_faces.npy` (u32, the face hit, `u32::MAX` for a miss), `hit_t.npy` (f32, the distance
//! in units of the direction, infinity for a miss) and `ray_order.npy` (u32, the rays in the
//! spatial order of `sample_recording`, for casting them in that order); it also times
//! `cast_bundle` alone over all rays in the recording's order and in the spatial order.

use std::error::Error;
use std::time::Instant;

use meshgaze_core::process::process_cpu_secs;
use meshgaze_export::write_npy;
use meshgaze_gaze::{Recording, Scene};
use meshgaze_mesh::PreparedMesh;
use meshgaze_sampling::{
    grazing::keep_hit, recording_visibility, reference::CwbvhCaster, sample_recording,
    view_cone::sample_bundle, Caster, SampleRay, SamplingParams,
};
use rayon::prelude::*;

struct Args {
    mesh: String,
    recording: String,
    scene: String,
    reps: usize,
    compare: bool,
    builds: bool,
    visibility: bool,
    orders: bool,
    dump: Option<std::path::PathBuf>,
}

fn parse_args() -> Result<Args, Box<dyn Error>> {
    let usage =
        "usage: cast_bench MESH RECORDING.csv SCENE.toml [--reps N] [--compare] [--builds] [--visibility] [--orders] [--dump DIR]";
    let mut positional = Vec::new();
    let (mut reps, mut compare, mut builds, mut visibility, mut orders, mut dump) =
        (5, false, false, false, false, None);
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        match a.as_str() {
            "--reps" => {
                reps = it
                    .next()
                    .ok_or(usage)?
                    .parse()
                    .map_err(|e| format!("--reps: {e}"))?;
            }
            "--compare" => compare = true,
            "--builds" => builds = true,
            "--visibility" => visibility = true,
            "--orders" => orders = true,
            "--dump" => dump = Some(it.next().ok_or(usage)?.into()),
            _ => positional.push(a),
        }
    }
    let [mesh, recording, scene]: [String; 3] = positional.try_into().map_err(|_| usage)?;
    Ok(Args {
        mesh,
        recording,
        scene,
        reps: reps.max(1),
        compare,
        builds,
        visibility,
        orders,
        dump,
    })
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The previous sampling loop: samples in recording order, one ray at a time. Returns the
/// kept hits, to check that the counts agree.
fn old_sampling(
    prepared: &PreparedMesh,
    old: &CwbvhCaster,
    rays: &[SampleRay],
    params: &SamplingParams,
) -> u64 {
    let normals = prepared.mesh.face_normals();
    rays.par_chunks(512)
        .map(|chunk| {
            let mut kept = 0u64;
            let mut dirs = Vec::new();
            for s in chunk {
                sample_bundle(s, params, &mut dirs);
                for &d in &dirs {
                    if let Some(h) = old.closest_hit(s.ray.origin, d) {
                        let n = normals[h.face as usize].as_dvec3();
                        kept +=
                            u64::from(keep_hit(n, d, params.grazing_threshold, params.two_sided));
                    }
                }
            }
            kept
        })
        .sum()
}

/// Alternates the default build and obvhs' `fast_build` preset, `reps` rounds of a build and a
/// cast each; prints each round and checks that both give the same hits.
fn compare_builds(
    prepared: &PreparedMesh,
    rays: &[SampleRay],
    params: &SamplingParams,
    subjects: usize,
    reps: usize,
) {
    let builds = [
        ("default", Caster::BUILD),
        ("obvhs fast_build", obvhs::BvhBuildParams::fast_build()),
    ];
    let mut first = None;
    for round in 1..=reps {
        for (name, build) in builds {
            let t = Instant::now();
            let caster = Caster::with_build_params(&prepared.mesh, build);
            let build_s = t.elapsed().as_secs_f64();
            let (t, cpu) = (Instant::now(), process_cpu_secs());
            let (hits, counts) =
                sample_recording(&prepared.mesh, &caster, subjects, rays, params, &|_| {});
            let (wall, cpu) = (t.elapsed().as_secs_f64(), process_cpu_secs() - cpu);
            println!(
                "round {round}, {name}: build {build_s:.3} s, cast {:.2} M rays/s ({:.2} per CPU second)",
                counts.rays_cast as f64 / wall / 1e6,
                counts.rays_cast as f64 / cpu / 1e6,
            );
            match &first {
                None => first = Some(hits),
                Some(f) => assert!(*f == hits, "{name}: the hits differ"),
            }
        }
    }
}

fn main() -> Result<(), Box<dyn Error>> {
    let args = parse_args()?;
    let prepared = PreparedMesh::open(args.mesh.as_ref(), &Default::default())?;
    let recording = Recording::load(args.recording.as_ref())?;
    let scene = Scene::load(args.scene.as_ref())?;
    let rays = recording.mesh_rays(&scene, prepared.mesh.aabb_diagonal() as f64);
    let params = SamplingParams::default();
    let subjects = recording.subjects.len();
    println!(
        "{}: {} faces; {} samples, {} rays per sample; {} threads",
        args.mesh,
        prepared.mesh.faces.len(),
        rays.len(),
        params.rays(),
        rayon::current_num_threads()
    );

    let t = Instant::now();
    let caster = Caster::new(&prepared.mesh);
    println!("BVH build: {:.3} s", t.elapsed().as_secs_f64());
    let mut rates = Vec::new();
    let mut cpu_rates = Vec::new();
    let mut kept = 0;
    let mut hit_faces = Vec::new();
    for _ in 0..args.reps {
        let (t, cpu) = (Instant::now(), process_cpu_secs());
        let (hits, counts) =
            sample_recording(&prepared.mesh, &caster, subjects, &rays, &params, &|_| {});
        let s = t.elapsed().as_secs_f64();
        rates.push(counts.rays_cast as f64 / s);
        let cpu = process_cpu_secs() - cpu;
        if cpu > 0.0 {
            cpu_rates.push(counts.rays_cast as f64 / cpu);
        }
        kept = hits.face_hits.iter().map(|&h| u64::from(h)).sum::<u64>();
        hit_faces = hits.face_hits.iter().map(|&h| h > 0).collect();
    }
    let new_rate = median(rates.clone());
    println!(
        "sample_recording: median {:.2} M rays/s over {} runs (min {:.2}, max {:.2}); {kept} hits kept",
        new_rate / 1e6,
        args.reps,
        rates.iter().copied().fold(f64::INFINITY, f64::min) / 1e6,
        rates.iter().copied().fold(0.0, f64::max) / 1e6,
    );
    if !cpu_rates.is_empty() {
        println!(
            "  per CPU second: median {:.2} M rays/s (min {:.2}, max {:.2})",
            median(cpu_rates.clone()) / 1e6,
            cpu_rates.iter().copied().fold(f64::INFINITY, f64::min) / 1e6,
            cpu_rates.iter().copied().fold(0.0, f64::max) / 1e6,
        );
    }

    if args.builds {
        compare_builds(&prepared, &rays, &params, subjects, args.reps);
    }

    if args.visibility {
        for _ in 0..args.reps {
            let (t, cpu) = (Instant::now(), process_cpu_secs());
            let (v, eyes) = recording_visibility(
                &prepared.mesh,
                &caster,
                &recording,
                &scene,
                &params,
                hit_faces.clone(),
            );
            println!(
                "visibility masks: {:.3} s wall, {:.2} s CPU; {eyes} eyes, {} faces visible",
                t.elapsed().as_secs_f64(),
                process_cpu_secs() - cpu,
                v.faces.iter().filter(|&&f| f).count()
            );
        }
    }

    if args.orders {
        cast_orders(&caster, &prepared, &rays, &params, args.reps);
    }

    if let Some(dir) = &args.dump {
        dump(dir, &prepared, &caster, &rays, &params)?;
    }

    if args.compare {
        let t = Instant::now();
        let old = CwbvhCaster::new(&prepared.mesh);
        println!(
            "previous caster, CWBVH build: {:.3} s",
            t.elapsed().as_secs_f64()
        );
        let total = rays.len() as f64 * params.rays() as f64;
        let mut rates = Vec::new();
        let mut old_kept = 0;
        for _ in 0..args.reps {
            let t = Instant::now();
            old_kept = old_sampling(&prepared, &old, &rays, &params);
            rates.push(total / t.elapsed().as_secs_f64());
        }
        let old_rate = median(rates);
        println!(
            "previous caster: median {:.2} M rays/s; {old_kept} hits kept; new / previous = {:.2}",
            old_rate / 1e6,
            new_rate / old_rate
        );
        // Every ray, both casters.
        let (differ, ties) = rays
            .par_iter()
            .map(|s| {
                let mut dirs = Vec::new();
                sample_bundle(s, &params, &mut dirs);
                let mut hits = vec![None; dirs.len()];
                caster.cast_bundle(s.ray.origin, &dirs, &mut hits);
                let (mut differ, mut ties) = (0u64, 0u64);
                for (&d, h) in dirs.iter().zip(&hits) {
                    let o = old.closest_hit(s.ray.origin, d);
                    if o.map(|h| h.face) != h.map(|h| h.face) {
                        differ += 1;
                        ties += u64::from(o.map(|h| h.t) == h.map(|h| h.t));
                    }
                }
                (differ, ties)
            })
            .reduce(|| (0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
        println!(
            "faces differing from the previous caster: {differ} of {total} rays ({ties} of them \
             at the same distance)"
        );
    }
    Ok(())
}

/// The ray directions of every sample, made beforehand so that casting can be timed alone.
fn vcs_bundles(rays: &[SampleRay], params: &SamplingParams) -> Vec<Vec<glam::DVec3>> {
    rays.par_iter()
        .map(|s| {
            let mut dirs = Vec::new();
            sample_bundle(s, params, &mut dirs);
            dirs
        })
        .collect()
}

/// Casting alone (`cast_bundle`, bundles made beforehand), in three sample orders: the
/// spatial order of `sample_recording`, the recording's (subject by subject), and arrival
/// order (tick by tick, the subjects of a tick one after the other, as a live server gets
/// them). Prints nanoseconds of CPU per ray, `reps` alternating rounds.
fn cast_orders(
    caster: &Caster,
    prepared: &PreparedMesh,
    rays: &[SampleRay],
    params: &SamplingParams,
    reps: usize,
) {
    let spatial = meshgaze_sampling::SpatialOrder::new(&prepared.mesh).order(caster, rays);
    let recording: Vec<u32> = (0..rays.len() as u32).collect();
    let mut arrival = recording.clone();
    arrival.sort_by_key(|&i| (rays[i as usize].index, rays[i as usize].subject));
    let bundles = vcs_bundles(rays, params);
    let total: usize = bundles.iter().map(Vec::len).sum();
    let mut hits = vec![None; params.rays() as usize];
    let mut reference: Option<Vec<u64>> = None;
    for round in 1..=reps {
        for (name, order) in [
            ("spatial", &spatial),
            ("recording", &recording),
            ("arrival", &arrival),
        ] {
            let cpu = process_cpu_secs();
            let mut digest = vec![0u64; rays.len()];
            for &i in order {
                let (s, dirs) = (&rays[i as usize], &bundles[i as usize]);
                hits.resize(dirs.len(), None);
                caster.cast_bundle(s.ray.origin, dirs, &mut hits);
                digest[i as usize] = hits.iter().fold(0u64, |a, h| {
                    a.rotate_left(7)
                        ^ h.map_or(u64::MAX, |h| {
                            u64::from(h.face) << 32 | u64::from(h.t.to_bits())
                        })
                });
            }
            let cpu = process_cpu_secs() - cpu;
            println!(
                "round {round}, {name} order: {:.0} ns of CPU per ray (one thread)",
                cpu / total as f64 * 1e9
            );
            match &reference {
                None => reference = Some(digest),
                Some(r) => assert!(*r == digest, "{name}: the hits differ"),
            }
        }
    }
}

/// The closest hits of one sample's rays.
type SampleHits = Vec<Option<meshgaze_sampling::Hit>>;

/// Writes the mesh, every VCS ray of the recording and its closest hit into `dir` (see the
/// module docs).
fn dump(
    dir: &std::path::Path,
    prepared: &PreparedMesh,
    caster: &Caster,
    rays: &[SampleRay],
    params: &SamplingParams,
) -> Result<(), Box<dyn Error>> {
    std::fs::create_dir_all(dir)?;
    let mesh = &prepared.mesh;
    let vertices: Vec<f32> = mesh.positions.iter().flat_map(|p| p.to_array()).collect();
    let triangles: Vec<u32> = mesh.faces.iter().flatten().copied().collect();
    let bundles = vcs_bundles(rays, params);
    // Casting alone, bundles in recording order, as another ray tracer gets them, then in the
    // spatial order `sample_recording` casts them in.
    let cast_all = |order: &[u32]| -> (f64, Vec<(u32, SampleHits)>) {
        let t = Instant::now();
        let hits = order
            .par_iter()
            .map(|&i| {
                let (s, dirs) = (&rays[i as usize], &bundles[i as usize]);
                let mut hits = vec![None; dirs.len()];
                caster.cast_bundle(s.ray.origin, dirs, &mut hits);
                (i, hits)
            })
            .collect();
        (t.elapsed().as_secs_f64(), hits)
    };
    let total: usize = bundles.iter().map(Vec::len).sum();
    let recording: Vec<u32> = (0..rays.len() as u32).collect();
    let spatial = meshgaze_sampling::SpatialOrder::new(mesh).order(caster, rays);
    let (secs, in_order) = cast_all(&recording);
    let (spatial_secs, in_space) = cast_all(&spatial);
    println!(
        "cast_bundle alone: recording order {secs:.3} s, {:.2} M rays/s; spatial order \
         {spatial_secs:.3} s, {:.2} M rays/s",
        total as f64 / secs / 1e6,
        total as f64 / spatial_secs / 1e6
    );
    let mut all_hits = vec![Vec::new(); rays.len()];
    for (i, h) in in_order {
        all_hits[i as usize] = h;
    }
    for (i, h) in in_space {
        assert!(all_hits[i as usize] == h, "the orders give different hits");
    }
    // The rays of each sample in the spatial order: positions into `rays.npy`.
    let mut first = Vec::with_capacity(rays.len());
    let mut at = 0u32;
    for dirs in &bundles {
        first.push(at);
        at += dirs.len() as u32;
    }
    let ray_order: Vec<u32> = spatial
        .iter()
        .flat_map(|&i| first[i as usize]..first[i as usize] + bundles[i as usize].len() as u32)
        .collect();
    let mut ray_data = Vec::with_capacity(6 * total);
    let (mut faces, mut t) = (Vec::with_capacity(total), Vec::with_capacity(total));
    for ((s, dirs), hits) in rays.iter().zip(&bundles).zip(&all_hits) {
        let o = s.ray.origin.as_vec3();
        for (d, h) in dirs.iter().zip(hits) {
            let d = d.as_vec3();
            ray_data.extend([o.x, o.y, o.z, d.x, d.y, d.z]);
            faces.push(h.map_or(u32::MAX, |h| h.face));
            t.push(h.map_or(f32::INFINITY, |h| h.t));
        }
    }
    write_npy(&dir.join("vertices.npy"), &vertices)?;
    write_npy(&dir.join("triangles.npy"), &triangles)?;
    write_npy(&dir.join("rays.npy"), &ray_data)?;
    write_npy(&dir.join("hit_faces.npy"), &faces)?;
    write_npy(&dir.join("hit_t.npy"), &t)?;
    write_npy(&dir.join("ray_order.npy"), &ray_order)?;
    println!("wrote {} rays to {}", faces.len(), dir.display());
    Ok(())
}
