//! The study runners on a tiny procedural set: they finish in seconds, fill every cell, are
//! deterministic, and resume without redoing finished meshes.

use std::path::Path;
use std::sync::Mutex;

use meshgaze_export::{write_mesh_ply, write_npy};
use meshgaze_mesh::{procedural, Mesh};
use meshgaze_simulate::SimulatorParams;
use meshgaze_study::coverage::CoverageMesh;
use meshgaze_study::{run_ablation, run_coverage, AblationParams, CoverageParams, Progress};

fn write_study_mesh(dir: &Path, mesh: &Mesh, seed: u64) {
    std::fs::create_dir_all(dir).unwrap();
    write_mesh_ply(&dir.join("mesh.ply"), mesh, None, None, &[]).unwrap();
    // A sparse field like a real fixation-time map: the procedural hotspots, zero below 0.5.
    let truth: Vec<f32> = meshgaze_simulate::procedural_truth(mesh, seed)
        .into_iter()
        .map(|v| if v > 0.5 { v } else { 0.0 })
        .collect();
    write_npy(&dir.join("fixation_time.npy"), &truth).unwrap();
}

fn small_simulator() -> SimulatorParams {
    SimulatorParams {
        observers: 4,
        duration_s: 2.0,
        ..Default::default()
    }
}

fn tiny_params() -> AblationParams {
    AblationParams {
        truth_widths: vec![0.0, 0.05],
        splits: 3,
        bootstrap: 12,
        efficiency_sizes: vec![1, 2, 4],
        efficiency_draws: 2,
        simulator: small_simulator(),
        ..Default::default()
    }
}

#[derive(Default)]
struct Log(Mutex<Vec<String>>);
impl Progress for Log {
    fn note(&self, m: &str) {
        self.0.lock().unwrap().push(m.to_string());
    }
}

fn grid_params() -> AblationParams {
    AblationParams {
        truth_widths: vec![0.0, 0.05],
        splits: 2,
        bootstrap: 8,
        efficiency_sizes: vec![1, 4],
        efficiency_draws: 2,
        simulator: small_simulator(),
        subdivide: vec![0, 1],
        sigmas: vec![0.05, 0.1],
        noise_deg: vec![0.25, 1.0],
        heat_from_level: Some(1),
        ..Default::default()
    }
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn without_seconds(path: &Path) -> serde_json::Value {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    v.as_object_mut().unwrap().remove("seconds");
    v
}

#[test]
fn ablation_fills_every_cell_is_deterministic_and_resumes() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    write_study_mesh(&data.join("ball"), &procedural::icosphere(1.0, 3), 1);
    write_study_mesh(
        &data.join("can"),
        &procedural::cylinder(0.5, 1.5, 48, 24),
        2,
    );
    let meshes = meshgaze_study::discover(std::slice::from_ref(&data), "fixation_time").unwrap();
    assert_eq!(
        meshes.iter().map(|m| m.name.as_str()).collect::<Vec<_>>(),
        ["ball", "can"]
    );
    let params = tiny_params();
    let out = tmp.path().join("out");
    let log = Log::default();
    let results = run_ablation(&meshes, &out, &params, None, &log).unwrap();
    assert_eq!(results.len(), 2);
    for r in &results {
        assert_eq!(r.negatives.kind, "shuffled", "{}", r.name);
        assert!(r.negatives.count > 0);
        assert_eq!(r.truths.len(), 2);
        for t in &r.truths {
            assert_eq!(t.pipelines.len(), 6);
            for p in &t.pipelines {
                let what = format!("{} {} {}", r.name, t.truth_width, p.pipeline);
                assert!(
                    p.ic_odd_even.is_some() && p.ic_split_half.is_some(),
                    "{what}"
                );
                assert!(p.cc_ci.is_some() && p.kl_ci.is_some(), "{what}");
                assert_eq!(p.replicates.cc.len(), 12, "{what}");
                assert_eq!(p.efficiency.len(), 3, "{what}");
                // All participants agree with themselves.
                let all = p.efficiency.last().unwrap();
                assert!((all.cc_with_all.unwrap() - 1.0).abs() < 1e-9, "{what}");
                let [lo, hi] = p.cc_ci.unwrap();
                assert!(lo <= hi, "{what}");
                // Direct and Euclidean are linear in the hits; HCD within its clustering error.
                let lin = p.linearity_cc.unwrap();
                let floor = if p.pipeline.ends_with("hcd") {
                    0.99
                } else {
                    0.99999
                };
                assert!(lin > floor, "{what}: {lin}");
            }
            // VCS reaches more faces than SRS from the same recording.
            let cov = |name: &str| {
                t.pipelines
                    .iter()
                    .find(|p| p.pipeline == name)
                    .unwrap()
                    .coverage
            };
            assert!(cov("vcs_hcd") > cov("srs_hcd"), "{}", r.name);
        }
    }
    let md = std::fs::read_to_string(out.join("table1.md")).unwrap();
    assert!(!md.contains("n/a"), "empty cells in\n{md}");
    assert!(md.contains("VCS + HCD") && md.contains("SRS + Euclidean"));
    assert!(md.contains("Truth: raw field") && md.contains("sigma = 0.05"));
    assert!(md.contains("Paired differences") && md.contains("| VCS + HCD - SRS + Euclidean |"));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("table1.json")).unwrap()).unwrap();
    assert_eq!(json["tables"].as_array().unwrap().len(), 2);
    for name in ["truth", "srs_euclidean", "vcs_hcd"] {
        assert!(out
            .join(format!("maps/ball/smooth_0.05/{name}.npy"))
            .is_file());
    }

    // Rerun into the same folder: both meshes are reused, nothing is recomputed.
    // Figures missing from the first run are made from the saved maps.
    let drawn = Mutex::new(Vec::new());
    let figure = |m: &meshgaze_study::ablation::LoadedMesh,
                  maps: &meshgaze_study::ablation::MeshMaps,
                  png: &Path| {
        assert_eq!(maps.pipelines.len(), 6);
        assert_eq!(maps.truth.len(), m.prepared.mesh.positions.len());
        std::fs::write(png, b"png").unwrap();
        drawn.lock().unwrap().push(png.to_path_buf());
        Ok(())
    };
    let again = Log::default();
    let results2 = run_ablation(&meshes, &out, &params, Some(&figure), &again).unwrap();
    assert_eq!(drawn.lock().unwrap().len(), 4);
    assert!(out.join("figures/can_smooth_0.05.png").is_file());
    run_ablation(&meshes, &out, &params, Some(&figure), &Log::default()).unwrap();
    assert_eq!(drawn.lock().unwrap().len(), 4, "existing figures are kept");
    assert_eq!(results, results2);
    let notes = again.0.lock().unwrap();
    assert_eq!(notes.iter().filter(|n| n.contains("reused")).count(), 2);
    drop(notes);

    // A fresh run elsewhere gives the same numbers; a changed parameter recomputes.
    let out2 = tmp.path().join("out2");
    run_ablation(&meshes[..1], &out2, &params, None, &Log::default()).unwrap();
    let mut changed = params.clone();
    changed.bootstrap = 11;
    let log3 = Log::default();
    run_ablation(&meshes, &out, &changed, None, &log3).unwrap();
    // The figures of the earlier parameters are gone with the maps they showed.
    assert!(!out.join("figures/can_smooth_0.05.png").exists());
    assert_eq!(
        log3.0
            .lock()
            .unwrap()
            .iter()
            .filter(|n| n.contains("reused"))
            .count(),
        0
    );
    // A changed truth on one mesh changes the other's negatives: both are recomputed.
    let can_truth = data.join("can/fixation_time.npy");
    let mut t = meshgaze_export::read_npy_f32(&can_truth).unwrap();
    t[0] += 1.0;
    write_npy(&can_truth, &t).unwrap();
    let log4 = Log::default();
    run_ablation(&meshes, &out, &changed, None, &log4).unwrap();
    assert!(!log4.0.lock().unwrap().iter().any(|n| n.contains("reused")));

    // Same mesh, but with one mesh the negatives are Borji's, so only the acquisition and the
    // maps (not the scores using negatives) must match the two-mesh run.
    let a = without_seconds(&out2.join("meshes/ball.json"));
    assert_eq!(a["negatives"]["kind"], "borji");
    let b: serde_json::Value = serde_json::to_value(&results[0]).unwrap();
    for (ta, tb) in a["truths"]
        .as_array()
        .unwrap()
        .iter()
        .zip(b["truths"].as_array().unwrap())
    {
        for (pa, pb) in ta["pipelines"]
            .as_array()
            .unwrap()
            .iter()
            .zip(tb["pipelines"].as_array().unwrap())
        {
            for key in ["coverage", "ic_odd_even", "ic_split_half", "efficiency"] {
                assert_eq!(pa[key], pb[key], "{key}");
            }
            assert_eq!(pa["scores"]["cc"], pb["scores"]["cc"]);
        }
    }
}

#[test]
fn bad_study_inputs_are_clear_errors() {
    let tmp = tempfile::tempdir().unwrap();
    assert!(meshgaze_study::discover(&[tmp.path().to_path_buf()], "fixation_time").is_err());
    let dir = tmp.path().join("m");
    let mesh = procedural::icosphere(1.0, 2);
    write_study_mesh(&dir, &mesh, 1);
    // A truth of the wrong length names the file.
    write_npy(&dir.join("fixation_time.npy"), &[1.0f32, 2.0]).unwrap();
    let meshes = meshgaze_study::discover(std::slice::from_ref(&dir), "fixation_time").unwrap();
    let err = run_ablation(
        &meshes,
        &tmp.path().join("out"),
        &tiny_params(),
        None,
        &meshgaze_study::Quiet,
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("fixation_time.npy") && err.contains("vertices"),
        "{err}"
    );
    write_npy(
        &dir.join("fixation_time.npy"),
        &vec![f32::NAN; mesh.positions.len()],
    )
    .unwrap();
    let err = run_ablation(
        &meshes,
        &tmp.path().join("out"),
        &tiny_params(),
        None,
        &meshgaze_study::Quiet,
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("NaN"), "{err}");
    let mut bad = tiny_params();
    bad.truth_widths = vec![-1.0];
    assert!(run_ablation(
        &meshes,
        &tmp.path().join("o"),
        &bad,
        None,
        &meshgaze_study::Quiet
    )
    .is_err());
}

#[test]
fn coverage_study_by_bucket_resumes() {
    let tmp = tempfile::tempdir().unwrap();
    let params = CoverageParams {
        procedural_subdivisions: vec![2, 4],
        simulator: small_simulator(),
        ..Default::default()
    };
    let meshes: Vec<CoverageMesh> = params
        .procedural_subdivisions
        .iter()
        .map(|&subdivisions| CoverageMesh::Icosphere { subdivisions })
        .collect();
    let rows = run_coverage(&meshes, tmp.path(), &params, &Log::default()).unwrap();
    assert_eq!(rows.len(), 2);
    for r in &rows {
        assert!(r.vcs_coverage > r.srs_coverage, "{r:?}");
        assert_eq!(r.bucket, "<100k");
    }
    // The finer mesh: SRS covers a smaller fraction, so the ratio grows with resolution.
    assert!(rows[1].ratio.unwrap() > rows[0].ratio.unwrap(), "{rows:?}");
    let md = std::fs::read_to_string(tmp.path().join("table2.md")).unwrap();
    assert!(md.contains("| <100k | 2 |") && !md.contains("n/a"), "{md}");
    let log = Log::default();
    let again = run_coverage(&meshes, tmp.path(), &params, &log).unwrap();
    assert_eq!(rows, again);
    assert_eq!(
        log.0
            .lock()
            .unwrap()
            .iter()
            .filter(|n| n.contains("reused"))
            .count(),
        2
    );
}

#[test]
fn coverage_study_leaves_out_a_mesh_no_observer_can_see() {
    let tmp = tempfile::tempdir().unwrap();
    // A horizontal plane whose faces point down, below the observers' eyes: only its back is
    // ever in view, so the simulator cannot place a fixation.
    let plane = procedural::grid_plane(1.0, 20).transformed(
        1.0,
        glam::Quat::from_rotation_x(std::f32::consts::FRAC_PI_2),
        glam::Vec3::ZERO,
    );
    let path = tmp.path().join("floor.ply");
    write_mesh_ply(&path, &plane, None, None, &[]).unwrap();
    let params = CoverageParams {
        procedural_subdivisions: vec![2],
        simulator: small_simulator(),
        ..Default::default()
    };
    let mut meshes = meshgaze_study::coverage::discover(&[path]).unwrap();
    meshes.push(CoverageMesh::Icosphere { subdivisions: 2 });
    let log = Log::default();
    let rows = run_coverage(&meshes, tmp.path(), &params, &log).unwrap();
    assert_eq!(rows.len(), 1, "{rows:?}");
    assert_eq!(rows[0].name, "icosphere_2");
    let md = std::fs::read_to_string(tmp.path().join("table2.md")).unwrap();
    assert!(md.contains("Left out") && md.contains("- floor:"), "{md}");
    assert!(log
        .0
        .lock()
        .unwrap()
        .iter()
        .any(|n| n.starts_with("floor: skipped")));
}

#[test]
fn grid_cells_are_paired_across_levels_skip_blind_meshes_and_resume() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    write_study_mesh(&data.join("ball"), &procedural::icosphere(1.0, 2), 1);
    write_study_mesh(
        &data.join("can"),
        &procedural::cylinder(0.5, 1.5, 24, 12),
        2,
    );
    // A plane facing down below the eyes: the simulator cannot place a fixation on it.
    let floor = procedural::grid_plane(1.0, 10).transformed(
        1.0,
        glam::Quat::from_rotation_x(std::f32::consts::FRAC_PI_2),
        glam::Vec3::ZERO,
    );
    write_study_mesh(&data.join("floor"), &floor, 3);
    let meshes = meshgaze_study::discover(std::slice::from_ref(&data), "fixation_time").unwrap();
    let params = grid_params();
    let out = tmp.path().join("out");
    let log = Log::default();
    let results = run_ablation(&meshes, &out, &params, None, &log).unwrap();
    // The floor is left out and reported; the others have all 2 x 2 x 2 x 2 cells.
    assert_eq!(results.len(), 2);
    assert!(log
        .0
        .lock()
        .unwrap()
        .iter()
        .any(|n| n.starts_with("floor: skipped")));
    let md = std::fs::read_to_string(out.join("table1.md")).unwrap();
    assert!(md.contains("Left out") && md.contains("- floor:"), "{md}");
    for name in ["ball", "can"] {
        let cells = std::fs::read_dir(out.join("cells").join(name))
            .unwrap()
            .count();
        assert_eq!(cells, 16, "{name}");
    }
    let c0 = json(&out.join("cells/ball/L0_sigma0.05_noise0.25_raw.json"));
    let c1 = json(&out.join("cells/ball/L1_sigma0.05_noise0.25_raw.json"));
    assert_eq!(
        c1["faces"].as_u64().unwrap(),
        4 * c0["faces"].as_u64().unwrap()
    );
    // The same recording at both levels: same samples; and the level-1 truth is the level-0
    // truth carried, so its top is still 1.
    assert_eq!(c0["truth"]["samples_valid"], c1["truth"]["samples_valid"]);
    assert_eq!(c0["hcd_mode"], "geodesic");
    assert_eq!(c1["hcd_mode"], "heat");
    // Heat HCD where it stands in for geodesic HCD, with their agreement.
    let agreement = c1["hcd_agreement"].as_array().unwrap();
    assert_eq!(agreement.len(), 2);
    for a in agreement {
        let cc = a[1].as_f64().unwrap();
        assert!(cc > 0.8 && cc <= 1.0 + 1e-9, "{a}");
    }
    // Different noise, different recording; a finer mesh reaches more faces with SRS's rays
    // than a quarter of them.
    let n1 = json(&out.join("cells/ball/L0_sigma0.05_noise1_raw.json"));
    assert_ne!(
        c0["truth"]["pipelines"][0]["rays_kept"],
        n1["truth"]["pipelines"][0]["rays_kept"]
    );
    let summary = json(&out.join("summary.json"));
    let rows = summary["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 16);
    for r in rows {
        for by in ["by_cc", "by_kl"] {
            let b = &r[by];
            assert_ne!(b["pipeline"], b["runner_up"]);
            let lead = b["lead"].as_f64().unwrap();
            assert!(lead >= 0.0, "{r}");
            let ci = b["lead_ci"].as_array().unwrap();
            assert!(ci[0].as_f64().unwrap() <= ci[1].as_f64().unwrap(), "{r}");
        }
    }
    assert!(summary["vcs_hcd_best"]["of"].as_u64() == Some(16));
    let levels = json(&out.join("levels.json"));
    // Level 1 - level 0 for 6 pipelines at 2 sigmas x 2 noises x 2 truths.
    assert_eq!(levels["differences"].as_array().unwrap().len(), 48);
    for name in ["L0_sigma0.05_noise0.25", "L1_sigma0.1_noise1"] {
        assert!(out.join(format!("tables/{name}.md")).is_file(), "{name}");
    }

    // Rerun: every cell is reused, nothing recomputed, the same results.
    let again = Log::default();
    let results2 = run_ablation(&meshes, &out, &params, None, &again).unwrap();
    assert_eq!(results, results2);
    let notes = again.0.lock().unwrap().clone();
    assert_eq!(
        notes
            .iter()
            .filter(|n| n.ends_with("finished earlier, reused"))
            .count(),
        2,
        "{notes:?}"
    );
    // One more sigma: only its cells are computed (2 levels x 2 noises x 2 truths per mesh).
    let mut more = params.clone();
    more.sigmas.push(0.02);
    let log3 = Log::default();
    run_ablation(&meshes, &out, &more, None, &log3).unwrap();
    let notes = log3.0.lock().unwrap().clone();
    assert_eq!(
        notes
            .iter()
            .filter(|n| n.contains("8 cells done") && n.contains("(16 finished earlier)"))
            .count(),
        2,
        "{notes:?}"
    );
}
