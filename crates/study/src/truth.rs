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
/// diagonal, cut at 3 sigma. Per-vertex values go to faces as the mean of their three vertices
/// and are averaged under the kernel with face-area weights (a normalized convolution,
/// `sum_c A_c T_c K / sum_c A_c K`), so the result depends on the field, not on where the mesh
/// is finely tessellated, and keeps its level near borders and on thin parts; Eq. 10 brings it
/// back to vertices. Never crosses a gap between parts.
pub fn truth_field(prepared: &PreparedMesh, raw: &[f32], width: f64) -> Vec<f32> {
    let raw64: Vec<f64> = raw.iter().map(|&v| v as f64).collect();
    if width <= 0.0 {
        return normalize_min_max(&raw64);
    }
    normalize_min_max(&smooth_along_surface(prepared, &raw64, width))
}

/// The normalized geodesic convolution of [`truth_field`], before min-max normalization: a
/// constant field stays that constant everywhere.
pub fn smooth_along_surface(prepared: &PreparedMesh, values: &[f64], width: f64) -> Vec<f64> {
    let areas = prepared.mesh.face_areas();
    let weighted: Vec<f64> = prepared
        .mesh
        .faces
        .iter()
        .zip(&areas)
        .map(|(f, &a)| a * f.iter().map(|&v| values[v as usize]).sum::<f64>() / 3.0)
        .collect();
    let params = DiffusionParams {
        method: Method::Hcd,
        hcd_mode: HcdMode::Geodesic,
        sigma: width,
        ..Default::default()
    };
    let (mesh, topology) = (&prepared.mesh, &prepared.topology);
    let (num, den) = rayon::join(
        || diffuse(mesh, topology, &weighted, &params),
        || diffuse(mesh, topology, &areas, &params),
    );
    let smoothed: Vec<f64> = num
        .iter()
        .zip(&den)
        .map(|(&n, &d)| if d > 0.0 { n / d } else { 0.0 })
        .collect();
    face_to_vertex(topology, &smoothed)
}

#[cfg(test)]
mod tests {
    use super::*;
    use meshgaze_mesh::procedural;

    fn plane() -> PreparedMesh {
        let mesh = procedural::grid_plane(1.0, 40);
        PreparedMesh::procedural(mesh)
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

    #[test]
    fn smoothing_a_constant_field_keeps_it_constant_whatever_the_tessellation() {
        // Two parts: a coarse square and, beside it, a finely triangulated one. A constant field
        // must stay constant on both and up to their borders; an unweighted sum of face values
        // would be larger on the fine part and fall off at every border.
        let mut mesh = procedural::grid_plane(1.0, 12);
        mesh.append(&procedural::grid_plane(1.0, 48).transformed(
            1.0,
            glam::Quat::IDENTITY,
            glam::Vec3::new(1.5, 0.0, 0.0),
        ));
        let p = PreparedMesh::procedural(mesh);
        let ones = vec![2.5f64; p.mesh.positions.len()];
        let s = smooth_along_surface(&p, &ones, 0.05);
        let worst = s.iter().map(|v| (v - 2.5).abs()).fold(0.0f64, f64::max);
        assert!(worst < 1e-9, "{worst}");
    }
}
