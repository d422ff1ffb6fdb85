//! `meshgaze eval` as a library step: a predicted map against the ground truth on the same
//! mesh with every metric of the field, read from files, checked, and recorded with every
//! parameter, input and rule used in `metrics.json`.

use std::path::Path;

use anyhow::{bail, Context, Result};
use meshgaze_export::{read_array, write_json, Array, ExportError, Values};
use meshgaze_mesh::PreparedMesh;
use meshgaze_metrics::{
    derive_fixations, evaluate, shuffled_negatives, FixationRule, MetricsParams, SaucVariant,
    Scores,
};

use crate::records::{
    ArrayRecord, EvalMeshRecord, FixationsRecord, MaskRecord, MetricsRecord, NegativesRecord,
    Provenance, TruthMassWarning,
};

/// The inputs of one evaluation: the mesh file, the maps and what goes with them.
pub struct EvalFiles<'a> {
    pub mesh: &'a Path,
    pub pred: &'a Path,
    pub truth: &'a Path,
    pub fixations: Option<&'a Path>,
    pub negatives: Option<&'a Path>,
    pub mask: Option<&'a Path>,
    /// The maps are per face, not per vertex.
    pub per_face: bool,
}

/// Evaluates `files` on `prepared` with `params` and writes `metrics.json` to `out`
/// atomically. Returns the scores and the warnings about truth mass no ray can reach.
pub fn evaluate_files(
    prepared: &PreparedMesh,
    files: &EvalFiles,
    params: &MetricsParams,
    out: &Path,
) -> Result<(Scores, Vec<TruthMassWarning>)> {
    let params = params.clone();
    // === Parse
    let mesh = &prepared.mesh;
    let domain = Domain::of(mesh, files.per_face);
    let (n, unit) = (domain.n, domain.unit);
    let (pred, truth, mask) = read_maps(files, &domain)?;
    let warnings = crate::reach::unreachable_truth(mesh, files.per_face, &truth, mask.as_deref());
    let (fixations, fixations_info) = match &files.fixations {
        Some(path) => read_fixations(path, n, unit)?,
        None => fixations_of_truth(files.truth, &truth, mask.as_deref())?,
    };

    let negatives = match &files.negatives {
        Some(path) => Some(read_negatives(path, prepared, files.per_face, n, unit)?),
        None => None,
    };

    // === Evaluate
    let scores = evaluate(
        &pred,
        &truth,
        &fixations,
        negatives.as_ref().map(|(v, _)| v.as_slice()),
        mask.as_deref(),
        &params,
    )
    .with_context(|| {
        format!(
            "cannot evaluate {} against {}",
            files.pred.display(),
            files.truth.display()
        )
    })?;

    // === Write
    let record = MetricsRecord {
        provenance: Provenance::now(),
        mesh: EvalMeshRecord {
            path: files.mesh,
            vertices: mesh.vertex_count(),
            faces: mesh.face_count(),
            hash: &prepared.report.hash,
        },
        domain: domain.name,
        length: n,
        pred: ArrayRecord {
            path: files.pred,
            length: pred.len(),
        },
        truth: ArrayRecord {
            path: files.truth,
            length: truth.len(),
        },
        mask: match (&files.mask, &mask) {
            (Some(path), Some(k)) => Some(MaskRecord {
                path,
                length: k.len(),
                selected: k.iter().filter(|&&b| b).count(),
            }),
            _ => None,
        },
        fixations: fixations_info,
        negatives: negatives.map(|(_, info)| info),
        sauc_negatives: describe_negatives(&scores, &params, unit),
        params: &params,
        metrics: &scores,
        warnings: &warnings,
    };
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create the folder of {}", out.display()))?;
    }
    write_json(out, &record)?;
    Ok((scores, warnings))
}

/// What the maps of `meshgaze eval` are laid over: the vertices, or the faces (`--per-face`).
struct Domain {
    n: usize,
    name: &'static str,
    unit: &'static str,
    /// The other domain's length and how to choose it: `or 1280 faces with --per-face`.
    hint: String,
}

impl Domain {
    fn of(mesh: &meshgaze_mesh::Mesh, per_face: bool) -> Domain {
        if per_face {
            Domain {
                n: mesh.face_count(),
                name: "face",
                unit: "faces",
                hint: format!("or {} vertices without --per-face", mesh.vertex_count()),
            }
        } else {
            Domain {
                n: mesh.vertex_count(),
                name: "vertex",
                unit: "vertices",
                hint: format!("or {} faces with --per-face", mesh.face_count()),
            }
        }
    }

    /// Errors unless an input of `len` values has one per location.
    fn check_len(&self, path: &Path, what: &str, len: usize) -> Result<()> {
        if len != self.n {
            bail!(
                "{}: {what} has {len} values, but the mesh has {} {} ({})",
                path.display(),
                self.n,
                self.unit,
                self.hint
            );
        }
        Ok(())
    }
}

/// The prediction, the truth and the mask, of the domain's length and finite where evaluated.
type Maps = (Vec<f64>, Vec<f64>, Option<Vec<bool>>);

fn read_maps(files: &EvalFiles, domain: &Domain) -> Result<Maps> {
    let pred = read_map(files.pred, "pred")?;
    domain.check_len(files.pred, "pred", pred.len())?;
    let truth = read_map(files.truth, "truth")?;
    domain.check_len(files.truth, "truth", truth.len())?;
    let mask = match &files.mask {
        Some(path) => {
            let m = read_mask(path)?;
            domain.check_len(path, "mask", m.len())?;
            Some(m)
        }
        None => None,
    };
    check_finite(files.pred, "pred", &pred, mask.as_deref())?;
    check_finite(files.truth, "truth", &truth, mask.as_deref())?;
    Ok((pred, truth, mask))
}

/// The fixations derived from the truth at `path` when none are given, and how.
fn fixations_of_truth<'a>(
    path: &Path,
    truth: &[f64],
    mask: Option<&[bool]>,
) -> Result<(Vec<u32>, FixationsRecord<'a>)> {
    let d = derive_fixations(truth, mask).with_context(|| {
        format!(
            "{}: cannot derive fixations from the truth (give --fixations)",
            path.display()
        )
    })?;
    let described = match d.rule {
        FixationRule::NonZero => {
            "the non-zero locations of the truth (fewer than half are non-zero)".to_string()
        }
        FixationRule::TopFraction { fraction } => format!(
            "the top {}% of the truth by value (at least half are non-zero, or none)",
            fraction * 100.0
        ),
    };
    let info = FixationsRecord::Derived {
        described,
        count: d.indices.len(),
        rule: d.rule,
    };
    Ok((d.indices, info))
}

/// One sentence on how the negatives of the sAUC were drawn.
fn describe_negatives(scores: &Scores, params: &MetricsParams, unit: &str) -> String {
    match scores.sauc_variant {
        SaucVariant::Shuffled => format!(
            "shuffled: per split, min(fixations, negatives) = {} of the {} distinct negative {} \
             (other meshes' fixations) drawn without replacement, {} splits, threshold step {}",
            scores.fixations.min(scores.negatives),
            scores.negatives,
            unit,
            params.splits,
            params.step
        ),
        SaucVariant::Borji => format!(
            "borji: no negatives given, so sauc is AUC-Borji: per split, {} {} drawn uniformly \
             with replacement from all evaluated {}, {} splits, threshold step {}",
            scores.fixations, unit, unit, params.splits, params.step
        ),
    }
}

/// A 1-D numeric map as `f64` (checked for finiteness by [`check_finite`] once the mask is
/// known).
fn read_map(path: &Path, what: &str) -> Result<Vec<f64>> {
    let a = read(path)?;
    a.one_d(path, what)?;
    Ok(a.values.into_f64())
}

/// An array file (.npy or one value per line, see [`read_array`]); a file that cannot be
/// opened is reported as "cannot read PATH: why".
fn read(path: &Path) -> Result<Array> {
    read_array(path).map_err(|e| match e {
        ExportError::Io { path, source } => {
            anyhow::Error::new(source).context(format!("cannot read {}", path.display()))
        }
        e => e.into(),
    })
}

/// Errors on a NaN or infinity where the map is evaluated (inside the mask, if any): values
/// outside it, e.g. a prediction left undefined where no ray reaches, are never read.
fn check_finite(path: &Path, what: &str, v: &[f64], mask: Option<&[bool]>) -> Result<()> {
    let bad = (0..v.len()).find(|&i| !v[i].is_finite() && mask.is_none_or(|m| m[i]));
    if let Some(i) = bad {
        bail!(
            "{}: {what} has a non-finite value ({}) at index {i}{}",
            path.display(),
            v[i],
            if mask.is_some() {
                ", inside the mask"
            } else {
                ""
            }
        );
    }
    Ok(())
}

/// A 1-D mask: bool, or numeric with non-zero meaning inside.
fn read_mask(path: &Path) -> Result<Vec<bool>> {
    let a = read(path)?;
    a.one_d(path, "mask")?;
    Ok(match a.values {
        Values::Bool(v) => v,
        Values::Int(v) => v.into_iter().map(|x| x != 0).collect(),
        Values::Float(v) => {
            if let Some(i) = v.iter().position(|x| x.is_nan()) {
                bail!("{}: mask has a NaN at index {i}", path.display());
            }
            v.into_iter().map(|x| x != 0.0).collect()
        }
    })
}

/// Checks integer indices against `n` locations.
fn indices(path: &Path, what: &str, v: &[i64], n: usize, unit: &str) -> Result<Vec<u32>> {
    v.iter()
        .enumerate()
        .map(|(i, &x)| {
            if x < 0 || x as u64 >= n as u64 {
                bail!(
                    "{}: {what} index {x} (entry {i}) is out of range for a mesh of {n} {unit}",
                    path.display()
                );
            }
            Ok(x as u32)
        })
        .collect()
}

/// Fixations from a file: integer indices, or a bool / float map of length `n`.
fn read_fixations<'a>(
    path: &'a Path,
    n: usize,
    unit: &str,
) -> Result<(Vec<u32>, FixationsRecord<'a>)> {
    let a = read(path)?;
    let len = a.one_d(path, "fixations")?;
    let (fix, format) = match &a.values {
        Values::Int(v) if len == n && n > 2 && v.iter().all(|&x| x == 0 || x == 1) => bail!(
            "{}: an integer array of {n} zeros and ones looks like a 0/1 fixation map, not \
             indices; save the map as bool or float (e.g. `.astype(bool)`), or give the fixated \
             indices (`np.flatnonzero(map)`)",
            path.display()
        ),
        Values::Int(v) => (indices(path, "fixation", v, n, unit)?, "indices"),
        Values::Bool(_) | Values::Float(_) if len != n => {
            bail!(
                "{}: a bool or float fixation array is read as a map and needs one value per \
                 location ({n} {unit}), but it has {len}; give indices as an integer array",
                path.display()
            )
        }
        Values::Bool(v) => (
            (0..n as u32).filter(|&i| v[i as usize]).collect(),
            "bool map",
        ),
        Values::Float(v) => {
            if let Some(i) = v.iter().position(|x| x.is_nan()) {
                bail!("{}: fixation map has a NaN at index {i}", path.display());
            }
            (
                (0..n as u32).filter(|&i| v[i as usize] > 0.0).collect(),
                "map (> 0)",
            )
        }
    };
    if fix.is_empty() {
        bail!("{}: no fixated location", path.display());
    }
    let mut unique = fix.clone();
    unique.sort_unstable();
    unique.dedup();
    let info = FixationsRecord::File {
        path,
        format,
        length: len,
        count: unique.len(),
    };
    Ok((fix, info))
}

/// Negatives from a file: integer indices, or (k, 3) points snapped to this mesh.
fn read_negatives<'a>(
    path: &'a Path,
    prepared: &meshgaze_mesh::PreparedMesh,
    per_face: bool,
    n: usize,
    unit: &str,
) -> Result<(Vec<u32>, NegativesRecord<'a>)> {
    let a = read(path)?;
    match (&a.values, a.shape.as_slice()) {
        (Values::Int(v), [len]) => {
            let ix = indices(path, "negative", v, n, unit)?;
            if ix.is_empty() {
                bail!("{}: no negatives", path.display());
            }
            let mut unique = ix.clone();
            unique.sort_unstable();
            unique.dedup();
            let info = NegativesRecord::Indices {
                path,
                format: "indices",
                given: *len,
                unique: unique.len(),
            };
            Ok((ix, info))
        }
        (Values::Float(v), [k, 3]) => {
            let points: Vec<[f32; 3]> = v
                .chunks_exact(3)
                .map(|c| [c[0] as f32, c[1] as f32, c[2] as f32])
                .collect();
            let norm = &prepared.normalization;
            let sites: Vec<[f32; 3]> = if per_face {
                prepared
                    .mesh
                    .face_centroids()
                    .into_iter()
                    .map(|c| norm.apply(c).to_array())
                    .collect()
            } else {
                prepared
                    .mesh
                    .positions
                    .iter()
                    .map(|&p| norm.apply(p).to_array())
                    .collect()
            };
            let snapped = shuffled_negatives(&sites, &points)
                .with_context(|| format!("{}: cannot snap the negatives", path.display()))?;
            let info = NegativesRecord::Points {
                path,
                format: "points in the normalized frame, snapped",
                given: *k,
                unique: snapped.indices.len(),
                snapped_to: if per_face {
                    "nearest face centroid"
                } else {
                    "nearest vertex"
                },
                snap_distance_max: snapped.max_distance,
                snap_distance_mean: snapped.mean_distance,
            };
            Ok((snapped.indices, info))
        }
        (Values::Float(_), shape) => bail!(
            "{}: float negatives must be an (n, 3) array of points, got shape {shape:?}; give \
             indices as an integer array",
            path.display()
        ),
        (_, shape) => bail!(
            "{}: negatives must be a 1-D integer array of indices or an (n, 3) float array of \
             points, got {} with shape {shape:?}",
            path.display(),
            a.descr
        ),
    }
}
