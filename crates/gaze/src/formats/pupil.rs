//! Pupil Core / hmd-eyes `gaze_positions.csv`: `gaze_timestamp` (s, Pupil time), `confidence`,
//! `gaze_point_3d_*`, `eye_center0_3d_*` / `gaze_normal0_*` (eye 0 = right) and
//! `eye_center1_3d_*` / `gaze_normal1_*` (eye 1 = left), in the world camera's OpenCV frame (x
//! right, y down, z forward, mm). Negating y and mm -> m gives Unity's camera frame, as hmd-eyes
//! does; the camera pose comes from a pose log on Pupil time.

use glam::DVec3;

use super::{join_with_pose, ConvertOptions, Eye, Table};
use crate::{GazeError, Recording};

/// hmd-eyes' usual confidence threshold.
const DEFAULT_MIN_CONFIDENCE: f64 = 0.6;

/// OpenCV camera frame (y down) to Unity's camera frame (y up).
fn to_unity(v: DVec3) -> DVec3 {
    DVec3::new(v.x, -v.y, v.z)
}

pub(super) fn read(table: &Table, o: &ConvertOptions) -> Result<Recording, GazeError> {
    let times = table.times(table.col("gaze_timestamp")?, 1.0)?;
    let confidence = table.col("confidence")?;
    let min_confidence = o.min_confidence.unwrap_or(DEFAULT_MIN_CONFIDENCE);
    // Combined: from the world camera through gaze_point_3d (hmd-eyes' GazeDirection).
    let (origin, direction) = match o.eye.unwrap_or(Eye::Combined) {
        Eye::Combined => (None, table.vec_col("gaze_point_3d", 3)?),
        Eye::Right => (
            Some(table.vec_col("eye_center0_3d", 3)?),
            table.vec_col("gaze_normal0", 3)?,
        ),
        Eye::Left => (
            Some(table.vec_col("eye_center1_3d", 3)?),
            table.vec_col("gaze_normal1", 3)?,
        ),
    };
    let mut rays = Vec::with_capacity(table.len());
    for row in table.rows() {
        let o_mm = match &origin {
            Some(c) => row.vec3(c)?,
            None => DVec3::ZERO,
        };
        let d = row.vec3(&direction)?;
        rays.push((
            row.num(confidence)? >= min_confidence,
            to_unity(o.mirror(o_mm)) / 1000.0,
            to_unity(o.mirror(d)),
        ));
    }
    let pose = o.pose_log(table, "Pupil gaze is in the world camera's frame", 1.0)?;
    join_with_pose(table, o, &pose, &times, rays)
}
