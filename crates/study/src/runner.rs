//! Running the studies over many meshes: per-mesh results are written as each mesh finishes,
//! and a rerun with the same inputs and parameters reuses them, so an interrupted study resumes
//! where it stopped. Tables are rebuilt from all per-mesh results at the end.

use std::path::{Path, PathBuf};

use meshgaze_export::{write_atomic, write_json};
use serde_json::json;

use crate::ablation::{
    inputs_id, read_maps, width_dir, write_maps, write_result, LoadedMesh, MeshMaps, MeshResult,
    Negatives, StudyMesh,
};
use crate::cell::{CellResult, Progress};
use crate::coverage::{measure, table2, CoverageMesh, CoverageRow};
use crate::grid;
use crate::report::{left_out, table1, table1_markdown, table2_markdown};
use crate::{score, summary, AblationParams, CoverageParams, StudyError};

/// Renders a figure of one mesh's maps (truth and the pipelines) into a PNG.
pub type FigureFn<'a> =
    &'a (dyn Fn(&LoadedMesh, &MeshMaps, &Path) -> Result<(), StudyError> + Sync);

/// Runs the ablation on `meshes` into `out`: every cell of the grid (mesh x subdivision level x
/// sigma x noise x truth) into `cells/<name>/`, `tables/<point>.md|json` (Table 1 per grid
/// point), `levels.md|json` (paired differences between levels), `summary.md|json` (the best
/// pipeline per point); and, for the grid's first point as before the grid existed,
/// `meshes/<name>.json`, `maps/<name>/<truth>/*.npy`, optional figures
/// `figures/<name>_<truth>.png`, `table1.json`, `table1.md`; `params.json`. A mesh the
/// simulator cannot show is left out and reported. Returns the first point's per-mesh results.
pub fn run_ablation(
    meshes: &[StudyMesh],
    out: &Path,
    params: &AblationParams,
    figure: Option<FigureFn>,
    progress: &dyn Progress,
) -> Result<Vec<MeshResult>, StudyError> {
    params.check().map_err(StudyError::Input)?;
    for sub in ["meshes", "maps", "figures", "cells", "tables"] {
        mkdir(&out.join(sub))?;
    }
    write_json(&out.join("params.json"), params)?;
    let loaded: Vec<LoadedMesh> = meshes
        .iter()
        .map(LoadedMesh::load)
        .collect::<Result<_, _>>()?;
    let points: Vec<Vec<glam::Vec3>> = loaded.iter().map(LoadedMesh::fixated_points).collect();
    let grid_points = grid::points(params);
    progress.start(
        "ablation",
        (loaded.len() * grid::cells_per_mesh(params)) as u64,
    );
    let mut done: Vec<(&LoadedMesh, Negatives, Vec<CellResult>)> = Vec::new();
    let mut skipped = Vec::new();
    for (i, mesh) in loaded.iter().enumerate() {
        let other_meshes: Vec<&LoadedMesh> = loaded
            .iter()
            .enumerate()
            .filter(|&(j, _)| j != i)
            .map(|(_, m)| m)
            .collect();
        let other_points: Vec<glam::Vec3> = points
            .iter()
            .enumerate()
            .filter(|&(j, _)| j != i)
            .flat_map(|(_, p)| p.iter().copied())
            .collect();
        let (negatives, info) = negatives_of(mesh, &other_meshes, &other_points)?;
        let inputs = grid::MeshInputs {
            mesh,
            negatives: negatives.as_deref(),
            negatives_info: &info,
            inputs: inputs_id(mesh, &other_meshes),
        };
        let g = match grid::run_mesh_grid(&inputs, params, out, progress)? {
            grid::Outcome::Done(g) => g,
            grid::Outcome::Skipped(e) => {
                // One mesh the observers cannot look at must not stop the study.
                progress.note(&format!("{}: skipped: {e}", mesh.spec.name));
                let e = format!("{}: {e}", mesh.spec.name);
                skipped.push(json!({ "name": mesh.spec.name, "mesh": mesh.spec.mesh, "error": e }));
                for _ in 0..grid::cells_per_mesh(params) {
                    progress.step(&mesh.spec.name);
                }
                continue;
            }
        };
        if g.computed == 0 {
            progress.note(&format!("{}: finished earlier, reused", mesh.spec.name));
        } else {
            let seconds: f64 = g
                .cells
                .iter()
                .rev()
                .take(g.computed)
                .map(|c| c.seconds)
                .sum();
            progress.note(&format!(
                "{}: {} cells done in {seconds:.1} s ({} finished earlier)",
                mesh.spec.name, g.computed, g.reused
            ));
        }
        if !g.first_maps.is_empty() {
            write_maps(&out.join("maps").join(&mesh.spec.name), &g.first_maps)?;
            // Figures of an earlier run with other parameters no longer match these maps.
            for m in &g.first_maps {
                let png = figure_path(out, &mesh.spec.name, m.truth_width);
                if png.is_file() {
                    std::fs::remove_file(&png)
                        .map_err(|e| StudyError::Output(format!("{}: {e}", png.display())))?;
                }
            }
        }
        if let Some(r) = grid_points
            .first()
            .and_then(|&p| grid::mesh_result(mesh, &info, &g.cells, p))
        {
            write_result(
                &out.join("meshes").join(format!("{}.json", mesh.spec.name)),
                &r,
            )?;
        }
        drop(g.first_maps);
        figures(figure, mesh, &params.truth_widths, out)?;
        done.push((mesh, info, g.cells));
    }
    let mut first = Vec::new();
    for (k, &point) in grid_points.iter().enumerate() {
        let results: Vec<MeshResult> = done
            .iter()
            .filter_map(|(m, info, cells)| grid::mesh_result(m, info, cells, point))
            .collect();
        let name = summary::point_name(point);
        write_table1(&out.join("tables"), &name, &results, params, &skipped)?;
        if k == 0 {
            write_table1(out, "table1", &results, params, &skipped)?;
            first = results;
        }
    }
    let cells: Vec<&CellResult> = done.iter().flat_map(|(_, _, c)| c).collect();
    summary::write(out, &cells, params, &skipped)?;
    progress.finish();
    Ok(first)
}

/// `dir/<stem>.json` and `dir/<stem>.md`: Table 1 of `results`, with the meshes left out.
fn write_table1(
    dir: &Path,
    stem: &str,
    results: &[MeshResult],
    params: &AblationParams,
    skipped: &[serde_json::Value],
) -> Result<(), StudyError> {
    let tables = table1(results, params.confidence);
    let negatives = negatives_description(results);
    write_json(
        &dir.join(format!("{stem}.json")),
        &json!({
            "negatives": negatives,
            "confidence": params.confidence,
            "params": params,
            "tables": tables,
            "meshes": results.iter().map(|r| json!({
                "name": r.name, "faces": r.faces, "vertices": r.vertices,
                "fixated_vertices": r.fixated_vertices, "fixations_rule": r.fixations_rule,
                "negatives": r.negatives, "seconds": r.seconds,
            })).collect::<Vec<_>>(),
            "skipped": skipped,
        }),
    )?;
    let mut md = table1_markdown(&tables, results, &negatives, params.confidence);
    md += &left_out(skipped);
    write_atomic(&dir.join(format!("{stem}.md")), md.as_bytes())?;
    Ok(())
}

/// The sAUC negatives of `mesh`: the other meshes' fixated points snapped to its vertices, or
/// AUC-Borji's when it is the only mesh.
fn negatives_of(
    mesh: &LoadedMesh,
    other_meshes: &[&LoadedMesh],
    other_points: &[glam::Vec3],
) -> Result<(Option<Vec<u32>>, Negatives), StudyError> {
    if other_points.is_empty() {
        return Ok((
            None,
            Negatives {
                kind: "borji".into(),
                count: 0,
                share_of_vertices: 0.0,
                points: 0,
                snap_distance_mean: 0.0,
                snap_distance_max: 0.0,
                from_meshes: Vec::new(),
            },
        ));
    }
    let normalized: Vec<glam::Vec3> = mesh
        .prepared
        .mesh
        .positions
        .iter()
        .map(|&p| mesh.prepared.normalization.apply(p))
        .collect();
    let n = score::snap(&normalized, other_points)?;
    let info = Negatives {
        kind: "shuffled".into(),
        count: n.indices.len(),
        share_of_vertices: n.indices.len() as f64 / normalized.len().max(1) as f64,
        points: n.points,
        snap_distance_mean: n.mean_distance,
        snap_distance_max: n.max_distance,
        from_meshes: other_meshes.iter().map(|m| m.spec.name.clone()).collect(),
    };
    Ok((Some(n.indices), info))
}

fn negatives_description(results: &[MeshResult]) -> String {
    if results.iter().all(|r| r.negatives.kind == "shuffled") {
        "fixated vertices of the other meshes, in the normalized frame (unit AABB diagonal, centred), snapped to this mesh's nearest vertex (shuffled AUC)".into()
    } else if results.iter().all(|r| r.negatives.kind == "borji") {
        "uniform over this mesh's vertices (AUC-Borji: no other mesh to shuffle from)".into()
    } else {
        "mixed: see each mesh's negatives in table1.json".into()
    }
}

/// Runs the coverage study on `meshes` into `out`: `coverage/<name>.json`, `table2.json`,
/// `table2.md`, `params.json`.
pub fn run_coverage(
    meshes: &[CoverageMesh],
    out: &Path,
    params: &CoverageParams,
    progress: &dyn Progress,
) -> Result<Vec<CoverageRow>, StudyError> {
    params.check().map_err(StudyError::Input)?;
    mkdir(&out.join("coverage"))?;
    write_json(&out.join("params.json"), params)?;
    progress.start("coverage", meshes.len() as u64);
    let mut rows = Vec::new();
    let mut skipped = Vec::new();
    for mesh in meshes {
        let prepared = match mesh.prepare() {
            Ok(p) => p,
            Err(e) => {
                progress.note(&format!("{}: skipped: {e}", mesh.name()));
                skipped.push(
                    json!({ "name": mesh.name(), "source": mesh.source(), "error": e.to_string() }),
                );
                progress.step(&mesh.name());
                continue;
            }
        };
        let fp = format!(
            "{:016x}",
            crate::ablation::stable_hash(
                &json!({ "mesh_hash": prepared.report.hash, "name": mesh.name(), "params": params, "version": env!("CARGO_PKG_VERSION") })
                    .to_string()
            )
        );
        let path = out.join("coverage").join(format!("{}.json", mesh.name()));
        let reused = std::fs::read_to_string(&path)
            .ok()
            .and_then(|t| serde_json::from_str::<CoverageRow>(&t).ok())
            .filter(|r| r.fingerprint == fp);
        let row = match reused {
            Some(r) => {
                progress.note(&format!("{}: finished earlier, reused", r.name));
                r
            }
            None => {
                let r = match measure(mesh, &prepared, fp, params) {
                    Ok(r) => r,
                    Err(e) => {
                        // One mesh the observers cannot look at (e.g. an open surface facing
                        // away) must not stop the study: it is reported and left out.
                        progress.note(&format!("{}: skipped: {e}", mesh.name()));
                        skipped.push(json!({ "name": mesh.name(), "source": mesh.source(), "error": e.to_string() }));
                        progress.step(&mesh.name());
                        continue;
                    }
                };
                write_json(&path, &r)?;
                progress.note(&format!(
                    "{}: {} faces, VCS {:.2}%, SRS {:.2}% ({:.1} s)",
                    r.name,
                    r.faces,
                    100.0 * r.vcs_coverage,
                    100.0 * r.srs_coverage,
                    r.seconds
                ));
                r
            }
        };
        progress.step(&row.name);
        rows.push(row);
    }
    write_json(
        &out.join("table2.json"),
        &json!({ "params": params, "buckets": table2(&rows), "meshes": rows, "skipped": skipped }),
    )?;
    let mut md = table2_markdown(&rows);
    if !skipped.is_empty() {
        md += "\nLeft out:\n\n";
        for s in &skipped {
            md += &format!("- {}\n", s["error"].as_str().unwrap_or(""));
        }
    }
    write_atomic(&out.join("table2.md"), md.as_bytes())?;
    progress.finish();
    Ok(rows)
}

/// Renders each missing figure of `mesh` from its saved maps, so that a study first run
/// without figures gets them on a rerun.
fn figures(
    figure: Option<FigureFn>,
    mesh: &LoadedMesh,
    widths: &[f64],
    out: &Path,
) -> Result<(), StudyError> {
    let Some(figure) = figure else {
        return Ok(());
    };
    for &w in widths {
        let png = figure_path(out, &mesh.spec.name, w);
        if png.is_file() {
            continue;
        }
        let dir = out.join("maps").join(&mesh.spec.name).join(width_dir(w));
        let maps = read_maps(&dir, w)?;
        figure(mesh, &maps, &png)?;
    }
    Ok(())
}

/// Where the figure of one mesh and truth definition goes.
fn figure_path(out: &Path, mesh: &str, width: f64) -> PathBuf {
    out.join("figures")
        .join(format!("{mesh}_{}.png", width_dir(width)))
}

fn mkdir(p: &PathBuf) -> Result<(), StudyError> {
    std::fs::create_dir_all(p).map_err(|e| StudyError::Output(format!("{}: {e}", p.display())))
}
