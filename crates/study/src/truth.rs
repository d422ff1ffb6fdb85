//! The truth of the ablation: a real per-vertex attention field (e.g. fixation time), used raw
//! or smoothed along the surface, and its fixated vertices.

use meshgaze_diffusion::{diffuse, DiffusionParams, HcdMode, Method};
use meshgaze_map::{face_to_vertex, normalize_min_max};
use meshgaze_mesh::PreparedMesh;

use crate::StudyError;

/// Checks that `field` has one finite, non-negative value per vertex and some signal.
pub fn check_field(field: &[f32], vertices: usize, what: &str) -> Result<(), StudyError> {
    if field.len() != vertices {
        return Err(StudyError::Input(format!(
            "{what}: {} values but the mesh has {vertices} vertices",
            field.len()
        )));
    }
    if let Some(i) = field.iter().position(|v| !v.is_finite() || *v < 0.0) {
        return Err(StudyError::Input(format!(
            "{what}: value {} at vertex {i} (a truth field must be finite and >= 0)",
            field[i]
        )));
    }
    if field.iter().all(|&v| v == 0.0) {
        return Err(StudyError::Input(format!("{what}: all values are zero")));
    }
    Ok(())
}

/// One truth definition: the raw field min-max normalized (`width` = 0), or the field smoothed
/// along the surface by the geodesic Gaussian of HCD (Eq. 9) with sigma = `width` of the AABB
/// diagonal, cut at 3 sigma: per-vertex values go to faces as the mean of their three vertices,
/// are diffused, and come back to vertices by Eq. 10. Never crosses a gap between parts.
pub fn truth_field(prepared: &PreparedMesh, raw: &[f32], width: f64) -> Vec<f32> {
    let raw64: Vec<f64> = raw.iter().map(|&v| v as f64).collect();
    if width <= 0.0 {
        return normalize_min_max(&raw64);
    }
    let per_face: Vec<f64> = prepared
        .mesh
        .faces
        .iter()
        .map(|f| f.iter().map(|&v| raw64[v as usize]).sum::<f64>() / 3.0)
        .collect();
    let params = DiffusionParams {
        method: Method::Hcd,
        hcd_mode: HcdMode::Geodesic,
        sigma: width,
        ..Default::default()
    };
    let s = diffuse(&prepared.mesh, &prepared.topology, &per_face, &params);
    normalize_min_max(&face_to_vertex(&prepared.topology, &s))
}

#[cfg(test)]
mod tests {
    use super::*;
    use meshgaze_mesh::{procedural, LoadReport};

    fn plane() -> PreparedMesh {
        let mesh = procedural::grid_plane(1.0, 40);
        let load = LoadReport {
            faces: mesh.faces.len(),
            vertices: mesh.positions.len(),
            ..Default::default()
        };
        PreparedMesh::new(mesh, load, false)
    }

    #[test]
    fn raw_truth_is_normalized_and_smoothing_spreads_a_spike() {
        let p = plane();
        let n = p.mesh.positions.len();
        let mut raw = vec![0.0f32; n];
        // The vertex nearest the centre.
        let centre = (0..n)
            .min_by(|&a, &b| {
                p.mesh.positions[a]
                    .length()
                    .total_cmp(&p.mesh.positions[b].length())
            })
            .unwrap();
        raw[centre] = 4.0;
        let t0 = truth_field(&p, &raw, 0.0);
        assert_eq!(t0[centre], 1.0);
        assert_eq!(t0.iter().filter(|&&v| v > 0.0).count(), 1);
        let t = truth_field(&p, &raw, 0.05);
        assert!(t[centre] > 0.9);
        let diag = p.mesh.aabb_diagonal();
        let spread = |width: f32| {
            (0..n)
                .filter(|&v| t[v] > 0.01)
                .map(|v| (p.mesh.positions[v] - p.mesh.positions[centre]).length() / diag)
                .fold(0.0f32, f32::max)
                / width
        };
        // Non-zero up to about 3 sigma (the cut), and clearly spread beyond one edge.
        let reach = spread(0.05);
        assert!(reach > 1.0 && reach < 3.3, "{reach}");
    }

    #[test]
    fn bad_fields_are_errors() {
        assert!(check_field(&[1.0, 0.0], 3, "t").is_err());
        assert!(check_field(&[1.0, f32::NAN, 0.0], 3, "t").is_err());
        assert!(check_field(&[1.0, -1.0, 0.0], 3, "t").is_err());
        assert!(check_field(&[0.0; 3], 3, "t").is_err());
        assert!(check_field(&[0.0, 2.0, 0.0], 3, "t").is_ok());
    }
}
