use meshgaze_sampling::*;
use rayon::prelude::*;
use std::time::Instant;
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let p = meshgaze_mesh::PreparedMesh::open(a[1].as_ref(), &Default::default()).unwrap();
    let rec = meshgaze_gaze::Recording::load(a[2].as_ref()).unwrap();
    let scene = meshgaze_gaze::Scene::load(a[3].as_ref()).unwrap();
    let mode = a.get(4).map(String::as_str).unwrap_or("all");
    let mut rays = rec.mesh_rays(&scene, p.mesh.aabb_diagonal() as f64);
    if let Ok(v) = std::env::var("STRIDE") {
        let k: usize = v.parse().unwrap();
        rays = rays.iter().step_by(k).cloned().collect();
    }
    if let Ok(v) = std::env::var("SUB") {
        let n: usize = v.parse().unwrap();
        let step = rays.len() / n;
        rays = rays
            .chunks(step)
            .take(n / 100)
            .flat_map(|c| c[..100.min(c.len())].to_vec())
            .collect();
    }
    let params = SamplingParams::default();
    let t = Instant::now();
    let preset = match std::env::var("PRESET").as_deref() {
        Ok("vf") => obvhs::BvhBuildParams::very_fast_build(),
        Ok("m") => obvhs::BvhBuildParams::medium_build(),
        Ok("s") => obvhs::BvhBuildParams::slow_build(),
        _ => obvhs::BvhBuildParams::fast_build(),
    };
    let mut preset = preset;
    if let Ok(v) = std::env::var("LEAF") {
        preset.max_prims_per_leaf = v.parse().unwrap();
    }
    if let Ok(v) = std::env::var("COST") {
        preset.collapse_traversal_cost = v.parse().unwrap();
    }
    let mut c = Caster::with_build_params(&p.mesh, preset);
    if let Ok(v) = std::env::var("MODE") {
        meshgaze_sampling::caster::MODE
            .store(v.parse().unwrap(), std::sync::atomic::Ordering::Relaxed);
    }
    if std::env::var("NOAVX").is_ok() {
        c.set_avx(false);
    }
    if let Ok(v) = std::env::var("PMIN") {
        c.set_packet_min(v.parse().unwrap());
    }
    println!("new build {:.3}s", t.elapsed().as_secs_f64());
    if let Ok(s) = std::fs::read_to_string("/proc/self/smaps_rollup") {
        for l in s.lines().filter(|l| l.contains("AnonHuge")) {
            println!("{l}");
        }
    }
    if mode == "all" || mode == "cmp" {
        let t = Instant::now();
        let old = CwbvhCaster::new(&p.mesh);
        println!("old build {:.3}s", t.elapsed().as_secs_f64());
        let t = Instant::now();
        let (_, s) = sample_recording(&p.mesh, &c, rec.subjects.len(), &rays, &params, &|_| {});
        let ct = t.elapsed().as_secs_f64();
        println!(
            "new cast {ct:.3}s {:.3} Mrays/s",
            s.rays_cast as f64 / ct / 1e6
        );
        let t = Instant::now();
        let nh: usize = rays
            .par_iter()
            .map(|s| {
                let mut rng = rng::sample_rng(params.seed, s.subject, s.index);
                let mut dirs = Vec::new();
                view_cone::bundle(s.ray.direction, &params, &mut rng, &mut dirs);
                dirs.iter()
                    .filter(|&&d| old.closest_hit(s.ray.origin, d).is_some())
                    .count()
            })
            .sum();
        let ct = t.elapsed().as_secs_f64();
        println!(
            "old cast {ct:.3}s {:.3} Mrays/s (hits {nh})",
            s.rays_cast as f64 / ct / 1e6
        );
        // Compare.
        let (diff, total, tdiff) = rays
            .par_iter()
            .map(|s| {
                let mut rng = rng::sample_rng(params.seed, s.subject, s.index);
                let mut dirs = Vec::new();
                view_cone::bundle(s.ray.direction, &params, &mut rng, &mut dirs);
                let mut hits = vec![None; dirs.len()];
                c.cast_bundle(s.ray.origin, &dirs, &mut hits);
                let mut diff = 0usize;
                let mut tdiff = 0usize;
                for (d, h) in dirs.iter().zip(&hits) {
                    let o = old.closest_hit(s.ray.origin, *d);
                    if o.map(|h| h.face) != h.map(|h| h.face) {
                        diff += 1;
                        if diff <= 3 {
                            eprintln!("diff {:?} vs {:?}", o, h);
                        }
                    } else if o.map(|h| h.t.to_bits()) != h.map(|h| h.t.to_bits()) {
                        tdiff += 1;
                    }
                }
                (diff, dirs.len(), tdiff)
            })
            .reduce(|| (0, 0, 0), |a, b| (a.0 + b.0, a.1 + b.1, a.2 + b.2));
        println!("compare: {diff} face mismatches, {tdiff} t mismatches of {total} rays");
        // FaceHits as the original sample_recording computed them, with the old caster.
        let normals: Vec<glam::DVec3> =
            p.mesh.face_normals().iter().map(|n| n.as_dvec3()).collect();
        let nf = p.mesh.faces.len();
        let mut fh = vec![0u32; nf];
        let mut odd = vec![0u32; nf];
        let mut bys = vec![vec![0u32; nf]; rec.subjects.len()];
        let per: Vec<Vec<(usize, u32)>> = rays
            .par_iter()
            .enumerate()
            .map(|(i, s)| {
                let mut rng = rng::sample_rng(params.seed, s.subject, s.index);
                let mut dirs = Vec::new();
                view_cone::bundle(s.ray.direction, &params, &mut rng, &mut dirs);
                dirs.iter()
                    .filter_map(|&d| {
                        old.closest_hit(s.ray.origin, d)
                            .filter(|h| {
                                grazing::keep_hit(
                                    normals[h.face as usize],
                                    d,
                                    params.grazing_threshold,
                                    params.two_sided,
                                )
                            })
                            .map(|h| (i, h.face))
                    })
                    .collect()
            })
            .collect();
        for v in per {
            for (i, f) in v {
                fh[f as usize] += 1;
                if rays[i].index % 2 == 1 {
                    odd[f as usize] += 1;
                }
                bys[rays[i].subject as usize][f as usize] += 1;
            }
        }
        let (h, _) = sample_recording(&p.mesh, &c, rec.subjects.len(), &rays, &params, &|_| {});
        let d1 = fh.iter().zip(&h.face_hits).filter(|(a, b)| a != b).count();
        let d2 = odd
            .iter()
            .zip(&h.face_hits_odd)
            .filter(|(a, b)| a != b)
            .count();
        let d3: usize = bys
            .iter()
            .zip(&h.face_hits_by_subject)
            .map(|(x, y)| x.iter().zip(y).filter(|(a, b)| a != b).count())
            .sum();
        let l1: u64 = fh
            .iter()
            .zip(&h.face_hits)
            .map(|(a, b)| (*a as i64 - *b as i64).unsigned_abs())
            .sum();
        println!("FaceHits vs original algorithm: faces differing: total {d1} (sum |diff| {l1}), odd {d2}, by subject {d3}; total kept old {} new {}", fh.iter().map(|&x| x as u64).sum::<u64>(), h.face_hits.iter().map(|&x| x as u64).sum::<u64>());
    }
    if mode == "stats" {
        sample_recording(&p.mesh, &c, rec.subjects.len(), &rays, &params, &|_| {});
    }
    if mode == "castonly" {
        for _ in 0..2 {
            castonly(&c, &rays, &params);
        }
    }
    if mode == "ab" {
        // MODES=0,1,2 ROUNDS=5: alternate modes in-process, print median cast ns/ray per mode.
        let modes: Vec<u32> = std::env::var("MODES")
            .unwrap_or("0,1".into())
            .split(',')
            .map(|m| m.parse().unwrap())
            .collect();
        let rounds: usize = std::env::var("ROUNDS")
            .ok()
            .and_then(|r| r.parse().ok())
            .unwrap_or(5);
        let mut res = vec![Vec::new(); modes.len()];
        std::env::set_var("QUIET", "1");
        for _ in 0..rounds {
            for (i, &m) in modes.iter().enumerate() {
                meshgaze_sampling::caster::MODE.store(m, std::sync::atomic::Ordering::Relaxed);
                if std::env::var("FULL").is_ok() {
                    let c0 = cpu();
                    let (_, st) =
                        sample_recording(&p.mesh, &c, rec.subjects.len(), &rays, &params, &|_| {});
                    res[i].push((cpu() - c0) / st.rays_cast as f64 * 1e9);
                } else {
                    res[i].push(castonly(&c, &rays, &params));
                }
            }
        }
        for (i, &m) in modes.iter().enumerate() {
            let mut r = res[i].clone();
            r.sort_by(f64::total_cmp);
            println!(
                "mode {m}: median {:.1} ns/ray, min {:.1}  ({:?})",
                r[r.len() / 2],
                r[0],
                r.iter().map(|x| *x as i64).collect::<Vec<_>>()
            );
        }
    }
    if mode == "rep" {
        repeat(&c, &rays, &params, 1);
        repeat(&c, &rays, &params, 4);
        repeat(&c, &rays, &params, 1);
        repeat(&c, &rays, &params, 4);
    }
    if mode == "repold" {
        let old = CwbvhCaster::new(&p.mesh);
        repeat_old(&old, &rays, &params, 1);
        repeat_old(&old, &rays, &params, 4);
        repeat_old(&old, &rays, &params, 1);
        repeat_old(&old, &rays, &params, 4);
    }
    if mode == "all" || mode == "time" {
        let reps: usize = std::env::var("REPS")
            .ok()
            .and_then(|r| r.parse().ok())
            .unwrap_or(3);
        for _ in 0..reps {
            let t = Instant::now();
            let c0 = cpu();
            let (_, s) = sample_recording(&p.mesh, &c, rec.subjects.len(), &rays, &params, &|_| {});
            let ct = t.elapsed().as_secs_f64();
            let cc = cpu() - c0;
            println!(
                "cast {ct:.3}s {:.3} Mrays/s wall, {:.3} Mrays/s per cpu-second, hit {:.4}",
                s.rays_cast as f64 / ct / 1e6,
                s.rays_cast as f64 / cc / 1e6,
                s.rays_hit as f64 / s.rays_cast as f64
            );
        }
    }
}
pub fn cpu() -> f64 {
    let s = std::fs::read_to_string("/proc/self/stat").unwrap();
    let f: Vec<&str> = s[s.rfind(')').unwrap() + 2..].split(' ').collect();
    (f[11].parse::<f64>().unwrap() + f[12].parse::<f64>().unwrap()) / 100.0
}
pub fn castonly(c: &Caster, rays: &[SampleRay], params: &SamplingParams) -> f64 {
    let mut dirs = Vec::new();
    let mut hits = vec![None; 100];
    let mut n = 0usize;
    let mut gen = 0.0;
    let mut cast = 0.0;
    let c0 = cpu();
    for s in rays.iter() {
        let t = Instant::now();
        let mut rng = rng::sample_rng(params.seed, s.subject, s.index);
        dirs.clear();
        view_cone::bundle(s.ray.direction, params, &mut rng, &mut dirs);
        let t1 = Instant::now();
        c.cast_bundle(s.ray.origin, &dirs, &mut hits);
        n += dirs.len();
        let t2 = Instant::now();
        gen += (t1 - t).as_secs_f64();
        cast += (t2 - t1).as_secs_f64();
    }
    let cc = cpu() - c0;
    if std::env::var("QUIET").is_err() {
        println!(
            "gen {:.1} ns/ray, cast {:.1} ns/ray ({:.3} Mrays/s), cpu {:.1} ns/ray",
            gen / n as f64 * 1e9,
            cast / n as f64 * 1e9,
            n as f64 / cast / 1e6,
            cc / n as f64 * 1e9
        );
    }
    cast / n as f64 * 1e9
}
pub fn repeat(c: &Caster, rays: &[SampleRay], params: &SamplingParams, reps: usize) {
    let t = Instant::now();
    let c0 = cpu();
    let mut dirs = Vec::new();
    let mut hits = vec![None; 100];
    let mut n = 0usize;
    for s in rays.iter().take(10000) {
        let mut rng = rng::sample_rng(params.seed, s.subject, s.index);
        dirs.clear();
        view_cone::bundle(s.ray.direction, params, &mut rng, &mut dirs);
        for _ in 0..reps {
            c.cast_bundle(s.ray.origin, &dirs, &mut hits);
            n += dirs.len();
        }
    }
    let ct = t.elapsed().as_secs_f64();
    let cc = cpu() - c0;
    println!(
        "reps {reps}: {:.3} Mrays/s wall, {:.3} Mrays/s cpu",
        n as f64 / ct / 1e6,
        n as f64 / cc / 1e6
    );
}
pub fn repeat_old(c: &CwbvhCaster, rays: &[SampleRay], params: &SamplingParams, reps: usize) {
    let t = Instant::now();
    let mut dirs = Vec::new();
    let mut n = 0usize;
    let mut h = 0usize;
    for s in rays.iter().take(10000) {
        let mut rng = rng::sample_rng(params.seed, s.subject, s.index);
        dirs.clear();
        view_cone::bundle(s.ray.direction, params, &mut rng, &mut dirs);
        for _ in 0..reps {
            for d in &dirs {
                h += c.closest_hit(s.ray.origin, *d).is_some() as usize;
                n += 1;
            }
        }
    }
    let ct = t.elapsed().as_secs_f64();
    println!("old reps {reps}: {:.3} Mrays/s {h}", n as f64 / ct / 1e6);
}
