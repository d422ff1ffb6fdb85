//! The ablation over a grid of subdivision levels, kernel widths and noise levels on a tiny
//! procedural set: every cell is filled and paired across levels, a mesh no observer can see is
//! left out, and a rerun reuses finished cells.

use std::path::Path;
use std::sync::Mutex;

use meshgaze_export::{write_mesh_ply, write_npy};
use meshgaze_mesh::{procedural, Mesh};
use meshgaze_simulate::SimulatorParams;
use meshgaze_study::{run_ablation, AblationParams, Progress};

fn write_study_mesh(dir: &Path, mesh: &Mesh, seed: u64) {
    std::fs::create_dir_all(dir).unwrap();
    write_mesh_ply(&dir.join("mesh.ply"), mesh, None, None, &[]).unwrap();
    let truth: Vec<f32> = meshgaze_simulate::procedural_truth(mesh, seed)
        .into_iter()
        .map(|v| if v > 0.5 { v } else { 0.0 })
        .collect();
    write_npy(&dir.join("fixation_time.npy"), &truth).unwrap();
}

fn grid_params() -> AblationParams {
    AblationParams {
        truth_widths: vec![0.0, 0.05],
        splits: 2,
        bootstrap: 8,
        efficiency_sizes: vec![1, 4],
        efficiency_draws: 2,
        simulator: SimulatorParams {
            observers: 4,
            duration_s: 2.0,
            ..Default::default()
        },
        subdivide: vec![0, 1],
        sigmas: vec![0.05, 0.1],
        noise_deg: vec![0.25, 1.0],
        heat_from_level: Some(1),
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

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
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
