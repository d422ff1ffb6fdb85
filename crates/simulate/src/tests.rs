//! Tests of the whole simulator against the contract of docs/simulator.md.

use std::sync::atomic::{AtomicU64, Ordering};

use glam::DVec3;
use meshgaze_gaze::SampleGaze;
use meshgaze_gaze::UpAxis;
use meshgaze_mesh::{procedural, Mesh};
use meshgaze_sampling::Caster;

use super::*;

fn no_progress(_: u64) {}

/// Bit-exact identity of two recordings (blinks hold NaN, which `==` never equals).
fn same(a: &Recording, b: &Recording) -> bool {
    format!("{a:?}") == format!("{b:?}")
}

fn small(observers: usize, duration_s: f64) -> SimulatorParams {
    SimulatorParams {
        observers,
        duration_s,
        seed: 11,
        ..Default::default()
    }
}

fn sphere() -> Mesh {
    procedural::icosphere(1.0, 4)
}

/// The mesh-frame ray of a sample, through the public Scene API only.
fn replay(
    sim: &Simulation,
    mesh: &Mesh,
    s: &meshgaze_gaze::GazeSample,
) -> Option<meshgaze_gaze::Ray> {
    let ray = s.usable_ray()?;
    let name = &sim.recording.subjects[s.subject as usize];
    let pose = sim.scene.pose(
        sim.scene.yaw_deg(name, s.t, None),
        mesh.aabb_diagonal() as f64,
    );
    Some(sim.scene.ray_in_mesh_frame(ray, &pose))
}

/// The fixation of `subject` active at `t`, if `t` is inside one (not in a saccade).
fn fixation_at(sim: &Simulation, subject: u32, t: f64) -> Option<&Fixation> {
    sim.fixations
        .iter()
        .find(|f| f.subject == subject && t >= f.start_t && t < f.start_t + f.duration_s)
}

#[test]
fn same_seed_same_output_different_seed_different_any_thread_count() {
    let mesh = procedural::icosphere(1.0, 3);
    let params = small(4, 5.0);
    let a = simulate(&mesh, None, &params, &no_progress).unwrap();
    let b = simulate(&mesh, None, &params, &no_progress).unwrap();
    assert!(
        a.recording.samples.iter().any(|s| !s.valid),
        "blinks are part of the comparison"
    );
    assert!(same(&a.recording, &b.recording));
    assert_eq!(a.fixations, b.fixations);
    assert_eq!(a.scene, b.scene);
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let c = one.install(|| simulate(&mesh, None, &params, &no_progress).unwrap());
    assert!(same(&a.recording, &c.recording));
    assert_eq!(a.fixations, c.fixations);
    let three = rayon::ThreadPoolBuilder::new()
        .num_threads(3)
        .build()
        .unwrap();
    let d = three.install(|| simulate(&mesh, None, &params, &no_progress).unwrap());
    assert!(same(&a.recording, &d.recording));
    let other = SimulatorParams { seed: 12, ..params };
    let e = simulate(&mesh, None, &other, &no_progress).unwrap();
    assert!(!same(&a.recording, &e.recording));
    assert_ne!(a.truth, e.truth, "procedural truth follows the seed");
    assert_ne!(
        a.scene.turntable.start_yaw_deg_by_subject,
        e.scene.turntable.start_yaw_deg_by_subject
    );
}

#[test]
fn sample_count_order_times_and_progress() {
    let mesh = sphere();
    let params = SimulatorParams {
        observers: 3,
        ..Default::default()
    };
    let total = AtomicU64::new(0);
    let calls = AtomicU64::new(0);
    let progress = |n: u64| {
        total.fetch_add(n, Ordering::Relaxed);
        calls.fetch_add(1, Ordering::Relaxed);
    };
    let sim = simulate(&mesh, None, &params, &progress).unwrap();
    let per = (25.0 * 90.0) as usize;
    assert_eq!(params.samples_per_observer(), per);
    assert_eq!(sim.recording.samples.len(), 3 * per);
    assert_eq!(total.load(Ordering::Relaxed), 3 * per as u64);
    assert!(calls.load(Ordering::Relaxed) >= 3 * (per as u64 / 256));
    assert_eq!(sim.recording.subjects, vec!["P01", "P02", "P03"]);
    for (j, s) in sim.recording.samples.iter().enumerate() {
        assert_eq!(s.subject as usize, j / per);
        assert_eq!(s.index as usize, j % per);
        assert!((s.t - (j % per) as f64 / 90.0).abs() < 1e-12);
        assert_eq!(s.model_yaw_deg, None);
    }
    // Scene: protocol values, one start yaw per subject in [0, 360).
    assert_eq!(sim.scene.turntable.speed_deg_s, 15.0);
    assert_eq!(sim.scene.mesh_size, Some(0.8));
    let yaws = &sim.scene.turntable.start_yaw_deg_by_subject;
    assert_eq!(yaws.len(), 3);
    assert!(yaws.values().all(|y| (0.0..360.0).contains(y)));
    // The mesh centre is at (0, 1.2, 0) and the mesh is 0.8 m across.
    let pose = sim.scene.pose(37.0, mesh.aabb_diagonal() as f64);
    let c = pose.mesh_to_world(DVec3::ZERO);
    assert!((c - DVec3::new(0.0, 1.2, 0.0)).length() < 1e-9, "{c}");
    assert!((pose.scale * mesh.aabb_diagonal() as f64 - 0.8).abs() < 1e-9);
    // The CSV writer takes it and writes one row per sample.
    let mut csv = Vec::new();
    sim.recording.write_csv(&mut csv).unwrap();
    let text = String::from_utf8(csv).unwrap();
    assert_eq!(text.lines().count(), 1 + 3 * per);
    assert!(text.starts_with("subject,t,head_x"));
}

#[test]
fn blinks_make_the_invalid_fraction_with_nan_gaze() {
    let mesh = procedural::icosphere(1.0, 3);
    let params = SimulatorParams {
        invalid_fraction: 0.05,
        ..small(10, 25.0)
    };
    let sim = simulate(&mesh, None, &params, &no_progress).unwrap();
    let samples = &sim.recording.samples;
    let invalid = samples.iter().filter(|s| !s.valid).count();
    let fraction = invalid as f64 / samples.len() as f64;
    assert!((0.025..=0.1).contains(&fraction), "{fraction}");
    for s in samples {
        let SampleGaze::Head {
            gaze,
            head_position,
            ..
        } = s.gaze
        else {
            panic!("head form expected");
        };
        assert_eq!(s.valid, gaze.is_finite());
        assert_eq!(s.valid, s.usable_ray().is_some());
        if !s.valid {
            assert!(gaze.x.is_nan() && gaze.y.is_nan() && gaze.z.is_nan());
        }
        assert!(
            head_position.is_finite(),
            "head pose stays tracked in a blink"
        );
    }
    // Invalid samples come in runs of 100-300 ms (9 to 28 samples at 90 Hz; a run may be cut
    // by the trial's start or end).
    let per = params.samples_per_observer();
    let mut runs = Vec::new();
    for subject in samples.chunks(per) {
        let mut run = 0;
        for (i, s) in subject.iter().enumerate() {
            if !s.valid {
                run += 1;
            }
            if (s.valid || i + 1 == per) && run > 0 {
                if i + 1 < per {
                    runs.push(run);
                }
                run = 0;
            }
        }
    }
    assert!(runs.len() >= 20, "{}", runs.len());
    assert!(runs.iter().all(|&r| (8..=28).contains(&r)), "{runs:?}");
    // No blinks when asked for none.
    let clean = SimulatorParams {
        invalid_fraction: 0.0,
        ..small(2, 5.0)
    };
    let sim = simulate(&mesh, None, &clean, &no_progress).unwrap();
    assert!(sim.recording.samples.iter().all(|s| s.valid));
}

#[test]
fn observers_stand_in_the_annulus_and_the_area_at_eye_height() {
    let mesh = sphere();
    let params = small(22, 4.0);
    let sim = simulate(&mesh, None, &params, &no_progress).unwrap();
    // Sway reaches head_sway_m on each horizontal axis.
    let margin = std::f64::consts::SQRT_2 * params.head_sway_m + 1e-9;
    let mut heights = Vec::new();
    let mut previous: Option<(DVec3, glam::DQuat)> = None;
    for s in &sim.recording.samples {
        let SampleGaze::Head {
            head_position: h,
            head_rotation: q,
            eye_offset,
            ..
        } = s.gaze
        else {
            panic!("head form expected");
        };
        let r = (h.x * h.x + h.z * h.z).sqrt();
        assert!(r >= 1.0 - margin && r <= 2.0 + margin, "distance {r}");
        assert!(
            h.x.abs() <= 1.5 + margin && h.z.abs() <= 1.5 + margin,
            "{h}"
        );
        assert!((q.length() - 1.0).abs() < 1e-9);
        if let Some(p) = previous.filter(|_| s.index > 0) {
            // Smooth head motion: under 1 deg and 1 cm between samples, no quaternion sign flip.
            assert!(q.dot(p.1) > (0.5f64.to_radians()).cos(), "{}", q.dot(p.1));
            assert!((h - p.0).length() < 0.01);
        }
        previous = Some((h, q));
        assert_eq!(eye_offset, DVec3::new(0.0, 0.0, -0.08));
        // The head looks roughly at the mesh: forward (-z) within 20 deg of the mesh centre.
        let to_mesh = (DVec3::new(0.0, 1.2, 0.0) - h).normalize();
        let forward = q * DVec3::NEG_Z;
        assert!(
            forward.dot(to_mesh) > 20f64.to_radians().cos(),
            "{}",
            forward.dot(to_mesh)
        );
        if s.index == 0 {
            heights.push(h.y);
        }
    }
    let mean = heights.iter().sum::<f64>() / heights.len() as f64;
    assert!((mean - 1.65).abs() < 0.05, "{mean}");
    assert!(
        heights.iter().any(|&y| (y - 1.65).abs() > 0.01),
        "heights vary"
    );
}

#[test]
fn replayed_rays_hit_the_sphere_near_the_fixation_target() {
    let mesh = sphere();
    let params = small(6, 25.0);
    let sim = simulate(&mesh, None, &params, &no_progress).unwrap();
    let caster = Caster::new(&mesh);
    let centroids = mesh.face_centroids();
    let diag = mesh.aabb_diagonal() as f64;
    let (mut valid, mut hits, mut in_fixation, mut near) = (0, 0, 0, 0);
    for s in &sim.recording.samples {
        let Some(ray) = replay(&sim, &mesh, s) else {
            continue;
        };
        valid += 1;
        let Some(hit) = caster.closest_hit(ray.origin, ray.direction) else {
            continue;
        };
        hits += 1;
        if let Some(f) = fixation_at(&sim, s.subject, s.t) {
            in_fixation += 1;
            let p = ray.origin + ray.direction * hit.t as f64;
            // Within 0.1 of the diagonal (~2.3 cm at 0.8 m): about 1.5 deg at 1.5 m.
            if (p - f.target).length() < 0.1 * diag
                && (centroids[hit.face as usize].as_dvec3() - f.target).length() < 0.12 * diag
            {
                near += 1;
            }
        }
    }
    let hit_rate = hits as f64 / valid as f64;
    let near_rate = near as f64 / in_fixation as f64;
    eprintln!(
        "hit rate {hit_rate:.3}, near-target rate {near_rate:.3} ({in_fixation} fixation samples)"
    );
    assert!(hit_rate > 0.85, "{hit_rate}");
    assert!(near_rate > 0.8, "{near_rate}");
    // The observers do not stare at one spot: many distinct faces are fixated.
    let mut faces: Vec<u32> = sim.fixations.iter().map(|f| f.face).collect();
    faces.sort_unstable();
    faces.dedup();
    assert!(faces.len() > 100, "{}", faces.len());
}

#[test]
fn without_noise_rays_go_exactly_through_the_turning_target() {
    let mesh = sphere();
    let params = SimulatorParams {
        tracker_noise_deg: 0.0,
        calibration_error_deg: 0.0,
        invalid_fraction: 0.0,
        ..small(2, 10.0)
    };
    let sim = simulate(&mesh, None, &params, &no_progress).unwrap();
    let mut checked = 0;
    for s in &sim.recording.samples {
        let Some(f) = fixation_at(&sim, s.subject, s.t) else {
            continue;
        };
        let ray = replay(&sim, &mesh, s).unwrap();
        // Distance of the (fixed, mesh-frame) target from the mesh-frame ray: pursuit is exact.
        let v = f.target - ray.origin;
        let off = (v - ray.direction * v.dot(ray.direction)).length();
        assert!(off < 1e-6, "t = {}: target {off} off the ray", s.t);
        checked += 1;
    }
    assert!(checked > 1000, "{checked}");
}

/// Mean x of the replayed hit points and the fraction with x > 0.
fn hit_x(sim: &Simulation, mesh: &Mesh) -> (f64, f64) {
    let caster = Caster::new(mesh);
    let xs: Vec<f64> = sim
        .recording
        .samples
        .iter()
        .filter_map(|s| replay(sim, mesh, s))
        .filter_map(|r| {
            caster
                .closest_hit(r.origin, r.direction)
                .map(|h| r.origin + r.direction * h.t as f64)
        })
        .map(|p| p.x)
        .collect();
    let mean = xs.iter().sum::<f64>() / xs.len() as f64;
    let positive = xs.iter().filter(|&&x| x > 0.0).count() as f64 / xs.len() as f64;
    (mean, positive)
}

#[test]
fn gaze_follows_the_truth_field() {
    let mesh = sphere();
    let truth: Vec<f32> = mesh.positions.iter().map(|p| p.x.max(0.0)).collect();
    let params = small(8, 25.0);
    let sim = simulate(&mesh, Some(&truth), &params, &no_progress).unwrap();
    assert_eq!(sim.truth, truth);
    let (mean, positive) = hit_x(&sim, &mesh);
    eprintln!("truth max(0, x): mean hit x {mean:.3}, {positive:.3} on the x > 0 side");
    // While the x > 0 side is turned away, targets fall back to visible points anywhere, so the
    // mean is below the ideal 2/3 of the radius.
    assert!(mean > 0.2, "{mean}");
    assert!(positive > 0.7, "{positive}");
    // Fixation targets drawn from the truth have truth > 0 (x > 0, up to the face's extent).
    for f in &sim.fixations {
        if f.source == TargetSource::Truth {
            assert!(f.target.x > -0.1, "{:?}", f.target);
        }
    }
    // Control: a uniform truth gives no side preference.
    let flat = vec![1.0f32; mesh.positions.len()];
    let sim = simulate(&mesh, Some(&flat), &params, &no_progress).unwrap();
    let (mean, positive) = hit_x(&sim, &mesh);
    eprintln!("uniform truth: mean hit x {mean:.3}, {positive:.3} on the x > 0 side");
    assert!(mean.abs() < 0.1, "{mean}");
}

#[test]
fn fixation_and_saccade_durations() {
    let mesh = procedural::icosphere(1.0, 3);
    let params = small(22, 25.0);
    let sim = simulate(&mesh, None, &params, &no_progress).unwrap();
    let end = 25.0 - 1e-9;
    let mut durations: Vec<f64> = sim
        .fixations
        .iter()
        .filter(|f| f.start_t + f.duration_s < end)
        .map(|f| f.duration_s)
        .collect();
    assert!(durations.len() > 1000, "{}", durations.len());
    durations.sort_by(f64::total_cmp);
    let median = durations[durations.len() / 2];
    eprintln!(
        "{} fixations, median {:.1} ms",
        durations.len(),
        median * 1e3
    );
    assert!((median - 0.25).abs() < 0.05, "{median}");
    assert!(durations
        .iter()
        .all(|&d| (0.08 - 1e-12..=2.0 + 1e-12).contains(&d)));
    // Spread: the log-normal's sigma, from the quartiles (IQR = 2 * 0.674 * sigma in log space).
    let q1 = durations[durations.len() / 4].ln();
    let q3 = durations[3 * durations.len() / 4].ln();
    let sigma = (q3 - q1) / (2.0 * 0.6745);
    assert!((sigma - 0.45).abs() < 0.1, "{sigma}");
    let mut previous: Option<&Fixation> = None;
    for f in &sim.fixations {
        match previous {
            Some(p) if p.subject == f.subject => {
                assert!(
                    (0.02 - 1e-12..=0.06 + 1e-12).contains(&f.saccade_s),
                    "{}",
                    f.saccade_s
                );
                // The saccade fills the gap between fixations exactly.
                assert!((p.start_t + p.duration_s + f.saccade_s - f.start_t).abs() < 1e-9);
            }
            _ => {
                assert_eq!(f.start_t, 0.0);
                assert_eq!(f.saccade_s, 0.0);
            }
        }
        previous = Some(f);
    }
    assert!(sim
        .fixations
        .iter()
        .all(|f| f.source == TargetSource::Truth || f.source == TargetSource::Area));
}

#[test]
fn saccade_samples_move_between_targets() {
    let mesh = sphere();
    let params = SimulatorParams {
        tracker_noise_deg: 0.0,
        calibration_error_deg: 0.0,
        invalid_fraction: 0.0,
        ..small(2, 10.0)
    };
    let sim = simulate(&mesh, None, &params, &no_progress).unwrap();
    let mut in_saccade = 0;
    for s in &sim.recording.samples {
        if fixation_at(&sim, s.subject, s.t).is_some() {
            continue;
        }
        let next = sim
            .fixations
            .iter()
            .find(|f| f.subject == s.subject && f.start_t > s.t)
            .unwrap();
        let prev = sim
            .fixations
            .iter()
            .rev()
            .find(|f| f.subject == s.subject && f.start_t < s.t)
            .unwrap();
        let ray = replay(&sim, &mesh, s).unwrap();
        let angle = |p: DVec3| {
            (p - ray.origin)
                .normalize()
                .dot(ray.direction)
                .clamp(-1.0, 1.0)
                .acos()
        };
        let between = (prev.target - ray.origin)
            .normalize()
            .dot((next.target - ray.origin).normalize());
        // The direction lies between the two targets' directions (on the great circle).
        let total = between.clamp(-1.0, 1.0).acos();
        assert!(angle(prev.target) + angle(next.target) - total < 1e-6);
        in_saccade += 1;
    }
    assert!(in_saccade > 20, "{in_saccade}");
}

#[test]
fn demo_scene_z_up_and_default_protocol() {
    let mesh = procedural::demo_scene();
    let params = SimulatorParams {
        up_axis: UpAxis::Z,
        ..small(3, 3.0)
    };
    let sim = simulate(&mesh, None, &params, &no_progress).unwrap();
    let caster = Caster::new(&mesh);
    let valid: Vec<_> = sim
        .recording
        .samples
        .iter()
        .filter_map(|s| replay(&sim, &mesh, s))
        .collect();
    let hits = valid
        .iter()
        .filter(|r| caster.closest_hit(r.origin, r.direction).is_some())
        .count();
    assert!(
        hits as f64 > 0.8 * valid.len() as f64,
        "{hits} of {}",
        valid.len()
    );
    let d = SimulatorParams::default();
    assert_eq!(
        (d.observers, d.samples_per_observer(), d.turntable_deg_s),
        (22, 2250, 15.0)
    );
}

#[test]
fn params_round_trip_and_reject_bad_values() {
    let d = SimulatorParams::default();
    let text = toml::to_string(&d).unwrap();
    assert_eq!(toml::from_str::<SimulatorParams>(&text).unwrap(), d);
    let partial: SimulatorParams = toml::from_str("observers = 3\nseed = 9\n").unwrap();
    assert_eq!(
        (partial.observers, partial.seed, partial.rate_hz),
        (3, 9, 90.0)
    );
    assert!(toml::from_str::<SimulatorParams>("obsevers = 3\n").is_err());
    let mesh = procedural::icosphere(1.0, 2);
    let cases: Vec<(SimulatorParams, &str)> = vec![
        (
            SimulatorParams {
                rate_hz: 0.0,
                ..d.clone()
            },
            "rate_hz",
        ),
        (
            SimulatorParams {
                rate_hz: f64::NAN,
                ..d.clone()
            },
            "rate_hz",
        ),
        (
            SimulatorParams {
                duration_s: -1.0,
                ..d.clone()
            },
            "duration_s",
        ),
        (
            SimulatorParams {
                observers: 0,
                ..d.clone()
            },
            "observers",
        ),
        (
            SimulatorParams {
                distance_m: [2.0, 1.0],
                ..d.clone()
            },
            "distance_m",
        ),
        (
            SimulatorParams {
                distance_m: [2.2, 3.0],
                ..d.clone()
            },
            "distance_m",
        ),
        (
            SimulatorParams {
                distance_m: [0.3, 1.0],
                ..d.clone()
            },
            "distance_m",
        ),
        (
            SimulatorParams {
                invalid_fraction: 1.0,
                ..d.clone()
            },
            "invalid_fraction",
        ),
        (
            SimulatorParams {
                saccade_ms: [60.0, 20.0],
                ..d.clone()
            },
            "saccade_ms",
        ),
        (
            SimulatorParams {
                mesh_size_m: 0.0,
                ..d.clone()
            },
            "mesh_size_m",
        ),
        (
            SimulatorParams {
                head_follow: 1.5,
                ..d.clone()
            },
            "head_follow",
        ),
        (
            SimulatorParams {
                tracker_noise_deg: -0.1,
                ..d.clone()
            },
            "tracker_noise_deg",
        ),
        (
            SimulatorParams {
                target_tries: 0,
                ..d.clone()
            },
            "target_tries",
        ),
    ];
    for (p, name) in cases {
        let e = simulate(&mesh, None, &p, &no_progress).unwrap_err();
        assert!(matches!(e, SimulateError::BadParam { .. }), "{e}");
        assert!(e.to_string().contains(name), "{e}");
    }
}

#[test]
fn bad_truth_and_bad_meshes_are_errors() {
    let mesh = procedural::icosphere(1.0, 2);
    let p = small(1, 1.0);
    let n = mesh.positions.len();
    let short = vec![1.0f32; n - 1];
    let e = simulate(&mesh, Some(&short), &p, &no_progress).unwrap_err();
    assert!(
        matches!(e, SimulateError::TruthLength { got, expected } if got == n - 1 && expected == n)
    );
    assert!(e.to_string().contains("vertices"), "{e}");
    let mut nan = vec![1.0f32; n];
    nan[5] = f32::NAN;
    let e = simulate(&mesh, Some(&nan), &p, &no_progress).unwrap_err();
    assert!(
        matches!(e, SimulateError::TruthValue { index: 5, .. }),
        "{e}"
    );
    let mut negative = vec![1.0f32; n];
    negative[7] = -0.5;
    let e = simulate(&mesh, Some(&negative), &p, &no_progress).unwrap_err();
    assert!(
        matches!(e, SimulateError::TruthValue { index: 7, .. }),
        "{e}"
    );
    let zero = vec![0.0f32; n];
    let e = simulate(&mesh, Some(&zero), &p, &no_progress).unwrap_err();
    assert!(matches!(e, SimulateError::TruthAllZero), "{e}");
    // Truth on an unreferenced vertex only: zero on every face.
    let mut lonely = mesh.clone();
    lonely.positions.push(glam::Vec3::new(5.0, 0.0, 0.0));
    let mut t = vec![0.0f32; n + 1];
    t[n] = 1.0;
    let e = simulate(&lonely, Some(&t), &p, &no_progress).unwrap_err();
    assert!(matches!(e, SimulateError::TruthZeroOnFaces), "{e}");
    // Meshes.
    let e = simulate(&Mesh::default(), None, &p, &no_progress).unwrap_err();
    assert!(matches!(e, SimulateError::EmptyMesh { .. }), "{e}");
    let mut bad = mesh.clone();
    bad.faces.push([0, 1, n as u32 + 3]);
    let e = simulate(&bad, None, &p, &no_progress).unwrap_err();
    assert!(matches!(e, SimulateError::FaceIndex { .. }), "{e}");
    let mut flat = mesh.clone();
    for q in &mut flat.positions {
        *q = glam::Vec3::ONE;
    }
    let e = simulate(&flat, None, &p, &no_progress).unwrap_err();
    assert!(matches!(e, SimulateError::ZeroSize { .. }), "{e}");
    // Every face turned inwards: nothing faces the eye, unless double-sided.
    let mut inward = mesh.clone();
    for f in 0..inward.faces.len() {
        inward.flip_face(f);
    }
    let e = simulate(&inward, None, &p, &no_progress).unwrap_err();
    assert!(matches!(e, SimulateError::NoVisibleFace { .. }), "{e}");
    assert!(e.to_string().contains("double_sided"), "{e}");
    let two = SimulatorParams {
        double_sided: true,
        ..p
    };
    assert!(simulate(&inward, None, &two, &no_progress).is_ok());
}

#[test]
fn hidden_salient_side_falls_back_to_visible_points() {
    // A hemisphere-like truth at the bottom pole (y < -0.9) of a y-up sphere, seen from eye
    // height above its centre: barely visible. Targets must still be visible points.
    let mesh = sphere();
    let truth: Vec<f32> = mesh
        .positions
        .iter()
        .map(|p| if p.y < -0.95 { 1.0 } else { 0.0 })
        .collect();
    let params = SimulatorParams {
        tracker_noise_deg: 0.0,
        calibration_error_deg: 0.0,
        ..small(2, 10.0)
    };
    let sim = simulate(&mesh, Some(&truth), &params, &no_progress).unwrap();
    assert!(sim
        .fixations
        .iter()
        .any(|f| f.source != TargetSource::Truth));
    let caster = Caster::new(&mesh);
    let normals = mesh.face_normals();
    for f in &sim.fixations {
        let s = sim
            .recording
            .samples
            .iter()
            .find(|s| s.subject == f.subject && s.t >= f.start_t)
            .unwrap();
        if let Some(ray) = replay(&sim, &mesh, s) {
            let hit = caster.closest_hit(ray.origin, ray.direction).unwrap();
            assert!(normals[hit.face as usize].as_dvec3().dot(ray.direction) < 0.0);
        }
    }
}
