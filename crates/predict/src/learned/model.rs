//! A trained model: architecture, training parameters, provenance and weights; predicts a
//! per-vertex map and lives in a safetensors file (named F32 tensors, PyTorch's (out, in)
//! layout, and a `"meshgaze"` metadata entry with the JSON of everything else), so Python's
//! `safetensors` package reads it as it is.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use candle_core::{DType, Device, Tensor};
use meshgaze_core::seed::stream;
use meshgaze_mesh::Mesh;
use safetensors::{Dtype, SafeTensors};
use serde::{Deserialize, Serialize};

use super::net::{self, HostWeights, Net, Weights};
use super::points::{Surface, FEATURES};
use super::{loss, purpose, Architecture, LearnedError, Provenance, TrainParams};

/// The version of the file layout, in the metadata.
pub const FORMAT_VERSION: u32 = 1;
/// The metadata key that holds [`Header`].
const META_KEY: &str = "meshgaze";

/// A trained point-based saliency regressor.
#[derive(Debug, Clone)]
pub struct Model {
    params: TrainParams,
    provenance: Provenance,
    weights: HostWeights,
}

/// The `"meshgaze"` metadata entry.
#[derive(Debug, Serialize, Deserialize)]
struct Header {
    format: u32,
    architecture: Architecture,
    params: TrainParams,
    provenance: Provenance,
    meshgaze_predict: String,
}

impl Model {
    pub(crate) fn new(params: TrainParams, provenance: Provenance, weights: HostWeights) -> Self {
        Self {
            params,
            provenance,
            weights,
        }
    }

    pub fn architecture(&self) -> Architecture {
        self.params.architecture
    }

    pub fn params(&self) -> &TrainParams {
        &self.params
    }

    pub fn provenance(&self) -> &Provenance {
        &self.provenance
    }

    /// Every weight tensor: name, shape and values (row-major), in name order.
    pub fn tensors(&self) -> impl Iterator<Item = (&str, &[usize], &[f32])> {
        self.weights
            .iter()
            .map(|(n, (s, v))| (n.as_str(), s.as_slice(), v.as_slice()))
    }

    /// Per-vertex prediction in [0, 1] (min-max normalised like the classic predictors),
    /// sampling `params.points` points with `seed`: the softmax over the points, brought back
    /// to the vertices by [`super::points::PointSample::to_vertices`].
    pub fn predict(&self, mesh: &Mesh, seed: u64) -> Result<Vec<f32>, LearnedError> {
        let surface = Surface::new(mesh).map_err(|reason| LearnedError::BadMesh {
            which: "the mesh to predict".into(),
            reason,
        })?;
        let sample = surface.sample(self.params.points, &mut stream(&[seed, purpose::PREDICT]));
        let net = Net {
            arch: self.params.architecture,
            k: self.params.k,
            weights: Weights::from_host(&self.weights, DType::F32)?,
        };
        let x = sample
            .features
            .iter()
            .flatten()
            .copied()
            .collect::<Vec<f32>>();
        let x = Tensor::from_vec(x, (sample.len(), FEATURES), &Device::Cpu)?;
        let p = loss::log_softmax(&net.forward(&x)?)?
            .exp()?
            .to_vec1::<f32>()?;
        let v = sample.to_vertices(mesh, &p);
        let (lo, hi) = v
            .iter()
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(l, h), &x| {
                (l.min(x), h.max(x))
            });
        if hi.is_nan() || lo.is_nan() || hi <= lo {
            return Ok(vec![0.0; v.len()]);
        }
        Ok(v.iter().map(|&x| (x - lo) / (hi - lo)).collect())
    }

    /// Writes the model to `path` atomically: a temporary file beside it, then a rename.
    pub fn save(&self, path: &Path) -> Result<(), LearnedError> {
        let io = |source| LearnedError::Io {
            path: path.to_path_buf(),
            source,
        };
        let header = Header {
            format: FORMAT_VERSION,
            architecture: self.params.architecture,
            params: self.params.clone(),
            provenance: self.provenance.clone(),
            meshgaze_predict: env!("CARGO_PKG_VERSION").into(),
        };
        let json = serde_json::to_string(&header).map_err(|e| io(e.into()))?;
        let bytes: Vec<(&String, &Vec<usize>, Vec<u8>)> = self
            .weights
            .iter()
            .map(|(n, (s, v))| (n, s, v.iter().flat_map(|x| x.to_le_bytes()).collect()))
            .collect();
        let views = bytes
            .iter()
            .map(|(n, s, b)| {
                Ok((
                    n.as_str(),
                    safetensors::tensor::TensorView::new(Dtype::F32, s.to_vec(), b)?,
                ))
            })
            .collect::<Result<Vec<_>, safetensors::SafeTensorError>>()
            .and_then(|v| safetensors::serialize(v, Some(HashMap::from([(META_KEY.into(), json)]))))
            .map_err(|e| io(std::io::Error::other(e)))?;
        let name = path
            .file_name()
            .ok_or_else(|| io(std::io::Error::other("not a file name")))?;
        let tmp = path.with_file_name(format!(
            ".{}.tmp{}",
            name.to_string_lossy(),
            std::process::id()
        ));
        let written = std::fs::write(&tmp, views).and_then(|()| std::fs::rename(&tmp, path));
        if let Err(e) = written {
            let _ = std::fs::remove_file(&tmp);
            return Err(io(e));
        }
        Ok(())
    }

    /// Reads a model written by [`Model::save`], checking every tensor's name, type and shape
    /// against the architecture; a foreign or damaged file is an error naming it.
    pub fn load(path: &Path) -> Result<Model, LearnedError> {
        let bytes = std::fs::read(path).map_err(|source| LearnedError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        from_bytes(&bytes).map_err(|reason| LearnedError::Format {
            path: PathBuf::from(path),
            reason,
        })
    }
}

fn from_bytes(bytes: &[u8]) -> Result<Model, String> {
    let (_, meta) = SafeTensors::read_metadata(bytes).map_err(|e| format!("safetensors: {e}"))?;
    let st = SafeTensors::deserialize(bytes).map_err(|e| format!("safetensors: {e}"))?;
    let json = meta
        .metadata()
        .as_ref()
        .and_then(|m| m.get(META_KEY))
        .ok_or("no \"meshgaze\" metadata entry")?;
    let h: Header =
        serde_json::from_str(json).map_err(|e| format!("\"meshgaze\" metadata: {e}"))?;
    if h.format != FORMAT_VERSION {
        return Err(format!(
            "format version {} (this build reads {FORMAT_VERSION})",
            h.format
        ));
    }
    if h.architecture != h.params.architecture {
        return Err("the architecture and the params' architecture differ".into());
    }
    h.params.check()?;
    let specs = net::specs(h.architecture, h.params.width);
    if st.len() != specs.len() {
        return Err(format!(
            "{} tensors, {:?} at width {} has {}",
            st.len(),
            h.architecture,
            h.params.width,
            specs.len()
        ));
    }
    let mut weights = HostWeights::new();
    for s in specs {
        let t = st
            .tensor(&s.name)
            .map_err(|_| format!("no tensor {}", s.name))?;
        if t.dtype() != Dtype::F32 || t.shape() != s.shape.as_slice() {
            return Err(format!(
                "tensor {} is {:?} {:?}, not F32 {:?}",
                s.name,
                t.dtype(),
                t.shape(),
                s.shape
            ));
        }
        let values = t
            .data()
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect();
        weights.insert(s.name, (s.shape, values));
    }
    Ok(Model::new(h.params, h.provenance, weights))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learned::fixtures::bumped_plane_with_blob;
    use crate::learned::{train, TrainingMesh};

    #[test]
    fn save_load_predict_gives_the_same_prediction() {
        let dir = tempfile::tempdir().unwrap();
        let (mesh, target) = bumped_plane_with_blob();
        for architecture in [Architecture::PointNet, Architecture::Dgcnn] {
            let params = TrainParams {
                architecture,
                points: 128,
                epochs: 1,
                k: 8,
                width: 0.125,
                ..Default::default()
            };
            let prov = Provenance {
                dataset_hash: "abc".into(),
                pipeline: "test".into(),
                note: serde_json::json!({"n": 1}),
            };
            let set = [TrainingMesh {
                mesh: &mesh,
                target: &target,
            }];
            let (model, _) = train(&set, &params, prov.clone(), &mut |_| {}).unwrap();
            let path = dir.path().join("m.safetensors");
            model.save(&path).unwrap();
            let back = Model::load(&path).unwrap();
            assert_eq!(back.params(), &params);
            assert_eq!(back.provenance(), &prov);
            assert_eq!(back.architecture(), architecture);
            assert!(model.tensors().eq(back.tensors()));
            assert_eq!(
                model.predict(&mesh, 5).unwrap(),
                back.predict(&mesh, 5).unwrap()
            );
            // Only the model is left in the folder: the temporary file was renamed.
            assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
        }
    }

    #[test]
    fn damaged_and_foreign_files_are_errors_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let (mesh, target) = bumped_plane_with_blob();
        let params = TrainParams {
            points: 64,
            epochs: 1,
            width: 0.125,
            ..Default::default()
        };
        let set = [TrainingMesh {
            mesh: &mesh,
            target: &target,
        }];
        let (model, _) = train(&set, &params, Provenance::default(), &mut |_| {}).unwrap();
        let path = dir.path().join("good.safetensors");
        model.save(&path).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let cut = dir.path().join("cut.safetensors");
        std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
        let foreign = dir.path().join("foreign.safetensors");
        let data = [0u8; 16];
        let view = safetensors::tensor::TensorView::new(Dtype::F32, vec![4], &data).unwrap();
        std::fs::write(
            &foreign,
            safetensors::serialize([("w", view)], None).unwrap(),
        )
        .unwrap();
        let text = dir.path().join("text.safetensors");
        std::fs::write(&text, "hello").unwrap();
        for p in [
            &cut,
            &foreign,
            &text,
            &dir.path().join("missing.safetensors"),
        ] {
            let e = Model::load(p).unwrap_err().to_string();
            assert!(e.contains(&p.display().to_string()), "{e}");
        }
        let e = Model::load(&foreign).unwrap_err().to_string();
        assert!(e.contains("meshgaze"), "{e}");
    }
}
