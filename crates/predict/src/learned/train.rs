//! Training a point-based saliency regressor: Adam on the saliency-field loss ([`super::loss`]),
//! one step per mesh per epoch in a seeded shuffled order, each step on a fresh area sample
//! of the mesh, turned about the up axis and jittered. Every random draw comes from
//! `meshgaze_core::seed::stream` under the seed, so the same seed and thread count give
//! bit-identical weights.

use std::f32::consts::TAU;
use std::time::Instant;

use candle_core::{DType, Device, Tensor};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use meshgaze_core::seed::stream;
use meshgaze_mesh::Mesh;
use rand::seq::SliceRandom;
use rand::Rng;
use serde::{Deserialize, Serialize};

use super::net::{self, Net, Weights};
use super::points::Surface;
use super::{loss, purpose, LearnedError, Model};

/// Which network (the point-based rows of the paper's Table 3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Architecture {
    /// PointNet (Qi et al. 2017), [`super::pointnet`].
    #[default]
    PointNet,
    /// DGCNN (Wang et al. 2019), [`super::dgcnn`].
    Dgcnn,
}

/// How to train; every field has a default, so a recipe names only what it changes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TrainParams {
    pub architecture: Architecture,
    /// Points sampled per mesh per step (and to predict).
    pub points: usize,
    pub epochs: usize,
    /// Adam's step size.
    pub learning_rate: f64,
    pub seed: u64,
    /// DGCNN's neighbours per point (the point included); unused by PointNet.
    pub k: usize,
    /// Multiplier of every hidden width (1 is the papers' networks).
    pub width: f32,
    /// Standard deviation of the Gaussian noise added to xyz, unit-diagonal frame.
    pub jitter: f32,
    /// Turn each training sample by a random angle about the up axis, +y.
    pub rotate_up: bool,
}

impl Default for TrainParams {
    fn default() -> Self {
        Self {
            architecture: Architecture::PointNet,
            points: 4096,
            epochs: 50,
            learning_rate: 1e-3,
            seed: 0,
            k: 20,
            width: 1.0,
            jitter: 0.01,
            rotate_up: true,
        }
    }
}

impl TrainParams {
    /// Refuses values training cannot use, naming the field.
    pub fn check(&self) -> Result<(), String> {
        if self.points < 2 {
            return Err(format!("points must be at least 2, not {}", self.points));
        }
        if self.epochs == 0 {
            return Err("epochs must be at least 1".into());
        }
        if !(self.learning_rate.is_finite() && self.learning_rate > 0.0) {
            return Err(format!(
                "learning_rate must be positive, not {}",
                self.learning_rate
            ));
        }
        if self.k == 0 || (self.architecture == Architecture::Dgcnn && self.k > self.points) {
            return Err(format!(
                "k must be in 1..=points ({}), not {}",
                self.points, self.k
            ));
        }
        if !(self.width.is_finite() && self.width > 0.0 && self.width <= 16.0) {
            return Err(format!("width must be in (0, 16], not {}", self.width));
        }
        if !(self.jitter.is_finite() && self.jitter >= 0.0) {
            return Err(format!(
                "jitter must be finite and >= 0, not {}",
                self.jitter
            ));
        }
        Ok(())
    }
}

/// A training mesh and its per-vertex target saliency.
#[derive(Debug, Clone, Copy)]
pub struct TrainingMesh<'a> {
    pub mesh: &'a Mesh,
    pub target: &'a [f32],
}

/// One epoch's mean loss over its steps and its wall time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpochRecord {
    pub epoch: usize,
    pub loss: f64,
    pub seconds: f64,
}

/// What a model learned from, kept in its file.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    pub dataset_hash: String,
    pub pipeline: String,
    pub note: serde_json::Value,
}

/// Trains `params.architecture` on `meshes`, calling `on_epoch` after each epoch; returns the
/// model and every epoch's record.
pub fn train(
    meshes: &[TrainingMesh],
    params: &TrainParams,
    provenance: Provenance,
    on_epoch: &mut dyn FnMut(&EpochRecord),
) -> Result<(Model, Vec<EpochRecord>), LearnedError> {
    params.check().map_err(LearnedError::Params)?;
    let surfaces = check_meshes(meshes)?;
    let p = params;
    let host = net::init(&net::specs(p.architecture, p.width), p.seed);
    let (weights, vars) = Weights::vars(&host, DType::F32)?;
    let net = Net {
        arch: p.architecture,
        k: p.k,
        weights,
    };
    let adam = ParamsAdamW {
        lr: p.learning_rate,
        weight_decay: 0.0,
        ..Default::default()
    };
    let mut opt = AdamW::new(vars, adam)?;
    let mut records = Vec::with_capacity(p.epochs);
    for epoch in 0..p.epochs {
        let start = Instant::now();
        let mut order: Vec<usize> = (0..meshes.len()).collect();
        order.shuffle(&mut stream(&[p.seed, purpose::SHUFFLE, epoch as u64]));
        let mut total = 0.0;
        for (step, &m) in order.iter().enumerate() {
            let key = [epoch as u64, step as u64];
            let loss = step_loss(&net, &surfaces[m], meshes[m].target, p, key)?;
            let value = loss.to_scalar::<f32>()? as f64;
            if !value.is_finite() {
                return Err(LearnedError::Diverged { epoch, loss: value });
            }
            opt.backward_step(&loss)?;
            total += value;
        }
        let record = EpochRecord {
            epoch,
            loss: total / meshes.len() as f64,
            seconds: start.elapsed().as_secs_f64(),
        };
        on_epoch(&record);
        records.push(record);
    }
    let model = Model::new(p.clone(), provenance, net.weights.to_host()?);
    Ok((model, records))
}

/// The loss of one step on `surface`: a fresh sample and augmentation keyed by `key`.
fn step_loss(
    net: &Net,
    surface: &Surface,
    target: &[f32],
    p: &TrainParams,
    key: [u64; 2],
) -> Result<Tensor, LearnedError> {
    let sample = surface.sample(
        p.points,
        &mut stream(&[p.seed, purpose::SAMPLE, key[0], key[1]]),
    );
    let mut rng = stream(&[p.seed, purpose::AUGMENT, key[0], key[1]]);
    let angle = if p.rotate_up {
        rng.random::<f32>() * TAU
    } else {
        0.0
    };
    let x = sample.augmented(angle, p.jitter, &mut rng);
    let x = Tensor::from_vec(x, (sample.len(), super::points::FEATURES), &Device::Cpu)?;
    let t: Vec<f64> = sample
        .interpolate(surface.mesh(), target)
        .into_iter()
        .map(f64::from)
        .collect();
    let t = Tensor::from_vec(loss::target_distribution(&t), sample.len(), &Device::Cpu)?;
    Ok(loss::saliency_loss(
        &net.forward(&x)?,
        &t.to_dtype(DType::F32)?,
    )?)
}

/// Each mesh's surface, once its target has the mesh's length and is finite.
fn check_meshes<'a>(meshes: &[TrainingMesh<'a>]) -> Result<Vec<Surface<'a>>, LearnedError> {
    if meshes.is_empty() {
        return Err(LearnedError::NoMeshes);
    }
    meshes
        .iter()
        .enumerate()
        .map(|(i, m)| {
            let vertices = m.mesh.positions.len();
            if m.target.len() != vertices {
                return Err(LearnedError::TargetLength {
                    mesh: i,
                    target: m.target.len(),
                    vertices,
                });
            }
            if let Some(vertex) = m.target.iter().position(|v| !v.is_finite()) {
                let value = m.target[vertex];
                return Err(LearnedError::NonFiniteTarget {
                    mesh: i,
                    vertex,
                    value,
                });
            }
            Surface::new(m.mesh).map_err(|reason| LearnedError::BadMesh {
                which: format!("training mesh {i}"),
                reason,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learned::fixtures::{bumped_plane_with_blob, cc};
    use meshgaze_mesh::procedural;

    fn overfit(architecture: Architecture, epochs: usize, learning_rate: f64) {
        let (mesh, target) = bumped_plane_with_blob();
        let params = TrainParams {
            architecture,
            points: 768,
            epochs,
            learning_rate,
            k: 16,
            width: 0.25,
            jitter: 0.0,
            rotate_up: false,
            ..Default::default()
        };
        let set = [TrainingMesh {
            mesh: &mesh,
            target: &target,
        }];
        let mut seen = 0;
        let (model, records) = train(&set, &params, Provenance::default(), &mut |r| {
            assert_eq!(r.epoch, seen);
            seen += 1;
        })
        .unwrap();
        assert_eq!(seen, epochs);
        let pred = model.predict(&mesh, 99).unwrap();
        assert!(pred.iter().all(|v| (0.0..=1.0).contains(v)));
        let c = cc(&pred, &target);
        let (first, last) = (records[0].loss, records[epochs - 1].loss);
        assert!(c > 0.95, "{architecture:?}: CC {c}, loss {first} -> {last}");
    }

    #[test]
    fn pointnet_overfits_one_mesh() {
        overfit(Architecture::PointNet, 300, 3e-3);
    }

    #[test]
    fn dgcnn_overfits_one_mesh() {
        overfit(Architecture::Dgcnn, 200, 3e-3);
    }

    fn tiny(seed: u64, architecture: Architecture) -> Model {
        let (mesh, target) = bumped_plane_with_blob();
        let sphere = procedural::icosphere(1.0, 2);
        let st: Vec<f32> = sphere.positions.iter().map(|p| p.y.max(0.0)).collect();
        let set = [
            TrainingMesh {
                mesh: &mesh,
                target: &target,
            },
            TrainingMesh {
                mesh: &sphere,
                target: &st,
            },
        ];
        let params = TrainParams {
            architecture,
            points: 128,
            epochs: 2,
            k: 8,
            width: 0.125,
            seed,
            ..Default::default()
        };
        train(&set, &params, Provenance::default(), &mut |_| {})
            .unwrap()
            .0
    }

    #[test]
    fn the_same_seed_gives_bit_identical_weights() {
        for arch in [Architecture::PointNet, Architecture::Dgcnn] {
            let (a, b, c) = (tiny(1, arch), tiny(1, arch), tiny(2, arch));
            let bits = |m: &Model| -> Vec<u32> {
                m.tensors()
                    .flat_map(|(_, _, v)| v.iter().map(|x| x.to_bits()))
                    .collect()
            };
            assert_eq!(bits(&a), bits(&b), "{arch:?}");
            assert_ne!(bits(&a), bits(&c), "{arch:?}");
        }
    }

    #[test]
    fn bad_inputs_are_errors_that_say_what_is_wrong() {
        let (mesh, target) = bumped_plane_with_blob();
        let p = TrainParams {
            points: 64,
            epochs: 1,
            width: 0.125,
            ..Default::default()
        };
        let run = |set: &[TrainingMesh], p: &TrainParams| {
            train(set, p, Provenance::default(), &mut |_| {})
                .unwrap_err()
                .to_string()
        };
        let ok = TrainingMesh {
            mesh: &mesh,
            target: &target,
        };
        assert!(run(&[], &p).contains("no training meshes"));
        let short = &target[..10];
        let e = run(
            &[
                ok,
                TrainingMesh {
                    mesh: &mesh,
                    target: short,
                },
            ],
            &p,
        );
        assert!(
            e.contains("training mesh 1") && e.contains("10") && e.contains("1681"),
            "{e}"
        );
        let mut nan = target.clone();
        nan[5] = f32::NAN;
        let e = run(
            &[TrainingMesh {
                mesh: &mesh,
                target: &nan,
            }],
            &p,
        );
        assert!(e.contains("vertex 5") && e.contains("NaN"), "{e}");
        let empty = Mesh::default();
        let e = run(
            &[TrainingMesh {
                mesh: &empty,
                target: &[],
            }],
            &p,
        );
        assert!(
            e.contains("training mesh 0") && e.contains("no faces"),
            "{e}"
        );
        let bad = |q: TrainParams| run(&[ok], &q);
        assert!(bad(TrainParams {
            epochs: 0,
            ..p.clone()
        })
        .contains("epochs"));
        assert!(bad(TrainParams {
            points: 0,
            ..p.clone()
        })
        .contains("points"));
        assert!(bad(TrainParams {
            width: 0.0,
            ..p.clone()
        })
        .contains("width"));
        assert!(bad(TrainParams {
            learning_rate: f64::NAN,
            ..p.clone()
        })
        .contains("learning_rate"));
        assert!(bad(TrainParams {
            jitter: -1.0,
            ..p.clone()
        })
        .contains("jitter"));
        let dg = TrainParams {
            architecture: Architecture::Dgcnn,
            k: 65,
            ..p.clone()
        };
        assert!(bad(dg).contains("k must"));
        let e = Model::new(p.clone(), Provenance::default(), Default::default());
        let e = e.predict(&empty, 0).unwrap_err().to_string();
        assert!(e.contains("the mesh to predict"), "{e}");
    }

    #[test]
    fn params_read_from_json_with_defaults_and_lowercase_names() {
        let p: TrainParams =
            serde_json::from_str(r#"{"architecture": "dgcnn", "width": 0.5}"#).unwrap();
        assert_eq!(p.architecture, Architecture::Dgcnn);
        assert_eq!((p.points, p.epochs, p.k, p.width), (4096, 50, 20, 0.5));
        assert!(p.rotate_up && p.jitter == 0.01 && p.check().is_ok());
        assert_eq!(
            serde_json::to_string(&Architecture::PointNet).unwrap(),
            "\"pointnet\""
        );
    }
}
