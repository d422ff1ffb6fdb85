//! The downstream study (the paper's Table 3): does a better ground truth train a better
//! saliency predictor? Predictors are trained on each pipeline's maps of a `meshgaze batch`
//! dataset with k-fold cross-validation over meshes and scored on the held-out meshes against
//! (a) the same pipeline's ground truth (the paper's protocol, which favours whichever ground
//! truth is easier to predict) and (b) the item's independent truth where it has one. Each
//! (model, pipeline, fold) is a cell written as it finishes, so a rerun resumes.

mod dataset;
mod folds;
mod table;

use std::path::Path;
use std::time::Instant;

use meshgaze_export::{write_json, write_npy};
use meshgaze_mesh::PreparedMesh;
use meshgaze_predict::learned::{self, Architecture, EpochRecord, Provenance, TrainParams};
use meshgaze_predict::{Lee2005Params, Method};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

pub use dataset::{read as read_dataset, Dataset, DatasetItem};
pub use folds::Folds;
pub use table::{MapScores, Table3};

use crate::{Progress, StudyError};

/// The study's parameters; the defaults are the recipe's (docs/results.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DownstreamParams {
    /// Predictors: `pointnet`, `dgcnn` (trained), `lee2005`, `curvature`, `uniform` (classic).
    pub models: Vec<String>,
    /// The dataset's pipelines whose ground truths are learned and judged.
    pub pipelines: Vec<String>,
    pub folds: usize,
    /// Training of the learned models ([`TrainParams`]): epochs, points per shape, width
    /// multiplier, DGCNN's neighbours, Adam's step.
    pub epochs: usize,
    pub points: usize,
    pub width: f32,
    pub k: usize,
    pub learning_rate: f64,
    pub seed: u64,
    /// Paired bootstrap replicates over meshes and the interval's level.
    pub bootstrap: usize,
    pub level: f64,
}

impl Default for DownstreamParams {
    fn default() -> Self {
        let train = TrainParams::default();
        DownstreamParams {
            models: vec!["pointnet".into(), "lee2005".into()],
            pipelines: ["srs_euclidean", "srs_hcd", "vcs_euclidean", "vcs_hcd"]
                .map(String::from)
                .to_vec(),
            folds: 4,
            epochs: train.epochs,
            points: train.points,
            width: train.width,
            k: train.k,
            learning_rate: train.learning_rate,
            seed: 0,
            bootstrap: 1000,
            level: 0.95,
        }
    }
}

/// A predictor of the study.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Predictor {
    Classic(Method),
    Learned(Architecture),
}

impl Predictor {
    /// `pointnet`, `dgcnn`, `lee2005`, `curvature` or `uniform`.
    pub fn parse(name: &str) -> Result<Predictor, String> {
        match name {
            "pointnet" => Ok(Predictor::Learned(Architecture::PointNet)),
            "dgcnn" => Ok(Predictor::Learned(Architecture::Dgcnn)),
            other => other.parse::<Method>().map(Predictor::Classic).map_err(|_| {
                format!("unknown model {other:?}: give pointnet, dgcnn, lee2005, curvature or uniform")
            }),
        }
    }
}

impl DownstreamParams {
    /// The first bad field, by name.
    pub fn check(&self) -> Result<(), String> {
        if self.models.is_empty() {
            return Err("models: give at least one".into());
        }
        for m in &self.models {
            Predictor::parse(m).map_err(|e| format!("models: {e}"))?;
        }
        if self.pipelines.is_empty() {
            return Err("pipelines: give at least one".into());
        }
        for (what, names) in [("models", &self.models), ("pipelines", &self.pipelines)] {
            if let Some((i, n)) = names
                .iter()
                .enumerate()
                .find(|(i, n)| names[..*i].contains(n))
            {
                return Err(format!("{what}: {n} is given twice (at {i})"));
            }
        }
        if self.folds < 2 {
            return Err(format!("folds: {} (give 2 or more)", self.folds));
        }
        if !(self.level > 0.0 && self.level < 1.0) {
            return Err(format!("level: {} (give a value in (0, 1))", self.level));
        }
        self.train_params(Architecture::PointNet, 0).check()
    }

    /// The training parameters of `architecture` in `fold`: one seed per fold, the same for
    /// every pipeline, so that pipelines differ only in their targets.
    pub fn train_params(&self, architecture: Architecture, fold: usize) -> TrainParams {
        TrainParams {
            architecture,
            points: self.points,
            epochs: self.epochs,
            learning_rate: self.learning_rate,
            seed: meshgaze_core::seed::key(&[self.seed, fold as u64]),
            k: self.k,
            width: self.width,
            ..TrainParams::default()
        }
    }
}

/// One held-out prediction scored against the ground truth it was trained on (`own`) and the
/// item's truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scored {
    pub mesh: String,
    pub pipeline: String,
    pub own: MapScores,
    pub truth: Option<MapScores>,
}

/// One cell: a classic predictor on every mesh, or a learned one trained on one pipeline's
/// maps of one fold's training meshes and scored on its test meshes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    pub model: String,
    pub pipeline: Option<String>,
    pub fold: Option<usize>,
    pub train: Vec<String>,
    pub test: Vec<String>,
    pub curve: Vec<EpochRecord>,
    pub train_s: f64,
    pub seconds_per_epoch: Option<f64>,
    /// Peak resident memory of the process when the cell finished, MiB.
    pub peak_mib: f64,
    pub scored: Vec<Scored>,
    pub fingerprint: String,
}

/// Runs the study on the batch output `dataset` into `out`: `cells/*.json`, `models/*.safetensors`,
/// `predictions/<model>/[<pipeline>/]<mesh>.npy`, `figures/curves_<model>.png`, `folds.json`,
/// `params.json`, `table3.json` and `table3.md`. The dataset is read and checked before
/// anything is written; cells whose fingerprint matches are reused.
pub fn run_downstream(
    dataset: &Path,
    out: &Path,
    params: &DownstreamParams,
    progress: &dyn Progress,
) -> Result<Table3, StudyError> {
    // === Read and check
    params.check().map_err(StudyError::Input)?;
    let data = read_dataset(dataset, &params.pipelines)?;
    if data.items.len() < params.folds {
        return Err(StudyError::Input(format!(
            "{}: {} finished items for {} folds (give --folds {} or fewer)",
            dataset.display(),
            data.items.len(),
            params.folds,
            data.items.len()
        )));
    }
    let names: Vec<String> = data.items.iter().map(|i| i.name.clone()).collect();
    let folds = Folds::assign(&names, params.folds, params.seed);
    for sub in ["cells", "models", "predictions", "figures"] {
        let dir = out.join(sub);
        std::fs::create_dir_all(&dir)
            .map_err(|e| StudyError::Output(format!("{}: {e}", dir.display())))?;
    }
    write_json(&out.join("params.json"), params)?;
    write_json(&out.join("folds.json"), &folds)?;
    if let Err(e) = write_json(&dataset.join("folds.json"), &folds) {
        progress.note(&format!(
            "folds not written beside the dataset's index: {e}"
        ));
    }
    // === Cells
    let predictors: Vec<(String, Predictor)> = params
        .models
        .iter()
        .map(|m| Predictor::parse(m).map(|p| (m.clone(), p)))
        .collect::<Result<_, _>>()
        .map_err(StudyError::Input)?;
    let mut plan: Vec<(&str, Predictor, Option<usize>, Option<usize>)> = Vec::new();
    for (name, p) in &predictors {
        match p {
            Predictor::Classic(_) => plan.push((name, *p, None, None)),
            Predictor::Learned(_) => {
                for fold in 0..params.folds {
                    for pi in 0..params.pipelines.len() {
                        plan.push((name, *p, Some(pi), Some(fold)));
                    }
                }
            }
        }
    }
    progress.start("downstream", plan.len() as u64);
    // Cells run two at a time on two cores: a training step alone keeps about 1.3 of them
    // busy, and each cell's numbers do not depend on what runs beside it.
    let cells = plan
        .into_par_iter()
        .map(|(name, predictor, pipeline, fold)| {
            let id = cell_id(name, pipeline.map(|p| params.pipelines[p].as_str()), fold);
            let path = out.join("cells").join(format!("{id}.json"));
            let fingerprint = fingerprint(&data, &folds, params, name, pipeline, fold);
            let reused = std::fs::read_to_string(&path)
                .ok()
                .and_then(|t| serde_json::from_str::<Cell>(&t).ok())
                .filter(|c| c.fingerprint == fingerprint);
            let cell = match reused {
                Some(c) => {
                    progress.note(&format!("{id}: reused"));
                    c
                }
                None => {
                    let job = Job {
                        data: &data,
                        folds: &folds,
                        params,
                        out,
                        id: &id,
                        progress,
                    };
                    let mut c = match predictor {
                        Predictor::Classic(method) => job.classic(name, method)?,
                        Predictor::Learned(arch) => job.learned(name, arch, pipeline, fold)?,
                    };
                    c.fingerprint = fingerprint;
                    write_json(&path, &c)?;
                    c
                }
            };
            progress.step(&id);
            Ok(cell)
        })
        .collect::<Result<Vec<Cell>, StudyError>>()?;
    progress.finish();
    // === Tables and figures
    let table = Table3::build(&data, &folds, params, &cells);
    write_json(&out.join("table3.json"), &table)?;
    meshgaze_export::write_atomic(&out.join("table3.md"), table.markdown().as_bytes())?;
    for (name, p) in &predictors {
        if matches!(p, Predictor::Learned(_)) {
            table::save_curves(
                &out.join("figures").join(format!("curves_{name}.png")),
                name,
                &cells,
            )?;
        }
    }
    Ok(table)
}

fn cell_id(model: &str, pipeline: Option<&str>, fold: Option<usize>) -> String {
    match (pipeline, fold) {
        (Some(p), Some(f)) => format!("{model}__{p}__fold{f}"),
        _ => model.to_string(),
    }
}

/// Identifies a cell's inputs: the dataset, the folds, the parameters that shape it and the
/// version.
fn fingerprint(
    data: &Dataset,
    folds: &Folds,
    params: &DownstreamParams,
    model: &str,
    pipeline: Option<usize>,
    fold: Option<usize>,
) -> String {
    let key = serde_json::json!({
        "version": env!("CARGO_PKG_VERSION"),
        "dataset": data.hash,
        "folds": folds,
        "model": model,
        "pipeline": pipeline.map(|p| &params.pipelines[p]),
        "pipelines": params.pipelines,
        "fold": fold,
        "train": fold.map(|f| params.train_params(Architecture::PointNet, f)),
    });
    let mut h = meshgaze_core::hash::Fnv1a::new();
    h.write(key.to_string().as_bytes());
    format!("{:016x}", h.finish())
}

/// What a cell needs to run.
struct Job<'a> {
    data: &'a Dataset,
    folds: &'a Folds,
    params: &'a DownstreamParams,
    out: &'a Path,
    id: &'a str,
    progress: &'a dyn Progress,
}

impl Job<'_> {
    /// A classic predictor on every mesh, scored against every pipeline's map and the truth.
    fn classic(&self, name: &str, method: Method) -> Result<Cell, StudyError> {
        let started = Instant::now();
        let mut scored = Vec::new();
        for item in &self.data.items {
            let prepared = PreparedMesh::procedural(item.mesh.clone());
            let pred = meshgaze_predict::predict(&prepared, method, &Lee2005Params::default());
            let dir = self.out.join("predictions").join(name);
            write_prediction(&dir, &item.name, &pred)?;
            let truth = item
                .truth
                .as_ref()
                .map(|t| MapScores::of(&pred, t, &item.fixations));
            for (p, map) in self.params.pipelines.iter().zip(&item.maps) {
                scored.push(Scored {
                    mesh: item.name.clone(),
                    pipeline: p.clone(),
                    own: MapScores::of(&pred, map, &item.fixations),
                    truth: truth.clone(),
                });
            }
        }
        Ok(Cell {
            model: name.to_string(),
            pipeline: None,
            fold: None,
            train: Vec::new(),
            test: self.data.items.iter().map(|i| i.name.clone()).collect(),
            curve: Vec::new(),
            train_s: started.elapsed().as_secs_f64(),
            seconds_per_epoch: None,
            peak_mib: meshgaze_core::process::peak_mib(),
            scored,
            fingerprint: String::new(),
        })
    }

    /// A learned predictor trained on pipeline `pi`'s maps of fold `fold`'s training meshes,
    /// saved, and scored on the fold's test meshes.
    fn learned(
        &self,
        name: &str,
        architecture: Architecture,
        pi: Option<usize>,
        fold: Option<usize>,
    ) -> Result<Cell, StudyError> {
        let (Some(pi), Some(fold)) = (pi, fold) else {
            return Err(StudyError::Input(format!(
                "{name}: a learned cell needs a pipeline and a fold"
            )));
        };
        let pipeline = &self.params.pipelines[pi];
        let items = &self.data.items;
        let (train, test): (Vec<usize>, Vec<usize>) =
            (0..items.len()).partition(|&i| self.folds.of(i) != fold);
        let meshes: Vec<learned::TrainingMesh> = train
            .iter()
            .map(|&i| learned::TrainingMesh {
                mesh: &items[i].mesh,
                target: &items[i].maps[pi],
            })
            .collect();
        let params = self.params.train_params(architecture, fold);
        let provenance = Provenance {
            dataset_hash: self.data.hash.clone(),
            pipeline: pipeline.clone(),
            note: serde_json::json!({
                "dataset": self.data.root,
                "fold": fold,
                "folds": self.params.folds,
                "train": train.iter().map(|&i| &items[i].name).collect::<Vec<_>>(),
            }),
        };
        let started = Instant::now();
        let epochs = params.epochs;
        let (model, curve) = learned::train(&meshes, &params, provenance, &mut |e| {
            self.progress.phase(&format!(
                "{}: epoch {}/{epochs}, loss {:.4}",
                self.id,
                e.epoch + 1,
                e.loss
            ));
        })
        .map_err(|e| StudyError::Input(format!("{}: {e}", self.id)))?;
        let train_s = started.elapsed().as_secs_f64();
        let model_path = self
            .out
            .join("models")
            .join(format!("{}.safetensors", self.id));
        model
            .save(&model_path)
            .map_err(|e| StudyError::Output(e.to_string()))?;
        let mut scored = Vec::new();
        for &i in &test {
            let item = &items[i];
            let pred = model
                .predict(&item.mesh, params.seed)
                .map_err(|e| StudyError::Input(format!("{}: {}: {e}", self.id, item.name)))?;
            let dir = self.out.join("predictions").join(name).join(pipeline);
            write_prediction(&dir, &item.name, &pred)?;
            scored.push(Scored {
                mesh: item.name.clone(),
                pipeline: pipeline.clone(),
                own: MapScores::of(&pred, &item.maps[pi], &item.fixations),
                truth: item
                    .truth
                    .as_ref()
                    .map(|t| MapScores::of(&pred, t, &item.fixations)),
            });
        }
        let seconds_per_epoch = (!curve.is_empty())
            .then(|| curve.iter().map(|e| e.seconds).sum::<f64>() / curve.len() as f64);
        Ok(Cell {
            model: name.to_string(),
            pipeline: Some(pipeline.clone()),
            fold: Some(fold),
            train: train.iter().map(|&i| items[i].name.clone()).collect(),
            test: test.iter().map(|&i| items[i].name.clone()).collect(),
            curve,
            train_s,
            seconds_per_epoch,
            peak_mib: meshgaze_core::process::peak_mib(),
            scored,
            fingerprint: String::new(),
        })
    }
}

fn write_prediction(dir: &Path, mesh: &str, pred: &[f32]) -> Result<(), StudyError> {
    std::fs::create_dir_all(dir)
        .map_err(|e| StudyError::Output(format!("{}: {e}", dir.display())))?;
    write_npy(&dir.join(format!("{mesh}.npy")), pred)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parameters_are_checked_by_name() {
        assert!(DownstreamParams::default().check().is_ok());
        let with = |f: &dyn Fn(&mut DownstreamParams)| {
            let mut p = DownstreamParams::default();
            f(&mut p);
            p.check().unwrap_err()
        };
        assert!(with(&|p| p.models = vec!["pointnet".into(), "pointnet".into()]).contains("twice"));
        assert!(with(&|p| p.pipelines.push("vcs_hcd".into())).contains("pipelines"));
        assert!(with(&|p| p.models = vec!["resnet".into()]).contains("resnet"));
        assert!(with(&|p| p.folds = 1).contains("folds"));
        assert!(with(&|p| p.epochs = 0).contains("epochs"));
        assert!(with(&|p| p.level = 1.0).contains("level"));
    }
}
