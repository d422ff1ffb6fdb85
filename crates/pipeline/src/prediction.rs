//! Predicted maps: a classic predictor (Lee et al. 2005, smoothed curvature, uniform) or a
//! trained model on a mesh, as a [`SaliencyMap`] with its record, so that a prediction is
//! written, scored, rendered and viewed like a ground truth.

use std::path::Path;

use anyhow::{bail, Context, Result};
use meshgaze_map::{MapParams, SaliencyMap};
use meshgaze_mesh::PreparedMesh;
use meshgaze_predict::learned::Model;
use meshgaze_predict::{Lee2005Params, Method};
use serde::Serialize;

use crate::records::MeshRecord;

/// What predicts.
pub enum Predictor {
    Classic(Method, Lee2005Params),
    /// A model trained by `meshgaze study downstream`, read from its file.
    Model(Box<Model>),
}

impl Predictor {
    /// The trained model in `path`.
    pub fn load(path: &Path) -> Result<Predictor> {
        let model = Model::load(path).with_context(|| format!("model {}", path.display()))?;
        Ok(Predictor::Model(Box::new(model)))
    }
}

/// A prediction's `summary.json`.
#[derive(Serialize)]
pub struct PredictionRecord<'a> {
    pub mesh: MeshRecord<'a>,
    /// `lee2005`, `curvature`, `uniform`, or `model`.
    pub predictor: &'a str,
    /// Lee 2005's scales, for the classic predictors.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lee2005: Option<&'a Lee2005Params>,
    /// The model's file and what it was trained with and on.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub model: Option<serde_json::Value>,
    /// The seed of the model's surface points.
    pub seed: u64,
    pub map: &'a MapParams,
    pub elapsed_s: f64,
}

/// The per-vertex prediction of `predictor` on `prepared` as a map, with `seed` for a model's
/// surface points.
pub fn predict_map(
    prepared: &PreparedMesh,
    predictor: &Predictor,
    map: &MapParams,
    seed: u64,
) -> Result<SaliencyMap> {
    if prepared.mesh.faces.is_empty() {
        bail!("the mesh has no faces");
    }
    let vertex = match predictor {
        Predictor::Classic(method, params) => {
            params.check().map_err(anyhow::Error::msg)?;
            meshgaze_predict::predict(prepared, *method, params)
        }
        Predictor::Model(model) => model.predict(&prepared.mesh, seed)?,
    };
    Ok(SaliencyMap::from_vertex(vertex, &prepared.mesh.faces, map))
}

/// The name and parameters a record gives for `predictor`.
pub fn describe(
    predictor: &Predictor,
    path: Option<&Path>,
) -> (&'static str, Option<serde_json::Value>) {
    match predictor {
        Predictor::Classic(Method::Lee2005, _) => ("lee2005", None),
        Predictor::Classic(Method::Curvature, _) => ("curvature", None),
        Predictor::Classic(Method::Uniform, _) => ("uniform", None),
        Predictor::Model(m) => (
            "model",
            Some(serde_json::json!({
                "path": path,
                "architecture": m.architecture(),
                "train": m.params(),
                "provenance": m.provenance(),
            })),
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use meshgaze_mesh::procedural;

    /// A prediction is a full map: per vertex in [0, 1], faces the normalized corner means, one
    /// colour per vertex; a mesh without faces is an error.
    #[test]
    fn a_prediction_is_written_like_a_ground_truth() {
        let p = PreparedMesh::procedural(procedural::icosphere(1.0, 2));
        let predictor = Predictor::Classic(Method::Curvature, Lee2005Params::default());
        let m = predict_map(&p, &predictor, &MapParams::default(), 0).unwrap();
        assert_eq!(m.vertex_saliency.len(), p.mesh.positions.len());
        assert_eq!(m.face_saliency.len(), p.mesh.faces.len());
        assert_eq!(m.colors.len(), p.mesh.positions.len());
        let uniform = Predictor::Classic(Method::Uniform, Lee2005Params::default());
        let u = predict_map(&p, &uniform, &MapParams::default(), 0).unwrap();
        assert!(u.vertex_saliency.iter().all(|&v| v == 1.0));
        let empty = PreparedMesh::procedural(meshgaze_mesh::Mesh::default());
        assert!(predict_map(&empty, &predictor, &MapParams::default(), 0).is_err());
    }
}
