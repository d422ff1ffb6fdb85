//! Pico Neo 3 Pro Eye CSV logs: `Timeline` (s), `Head Rotation. x/y/z` as Euler degrees
//! (Unity's convention: z, then x, then y), `Head Position. x/y/z`, `Combine Eye Gaze Vector.
//! x/y/z` in the head frame, optional `Combine Eye Gaze Point. x/y/z` (the gaze origin in the
//! head frame, 0 when absent), `Left Eye Pose Status` / `Right Eye Pose Status` (52 = valid),
//! in Unity's frame and metres. Without head position columns the pose comes from a pose log.

use glam::{DQuat, DVec3, EulerRot};

use super::{join_with_pose, one_subject, ConvertOptions, PoseLog, Table};
use crate::{GazeError, Recording, SampleGaze};

/// The pose status of a tracked eye in Pico Neo 3 Pro Eye logs.
const POSE_STATUS_VALID: f64 = 52.0;

/// Unity's `Quaternion.Euler(x, y, z)`: rotate by z about z, then x about x, then y about y.
pub(crate) fn unity_euler_deg(e: DVec3) -> DQuat {
    unity_euler_rad(DVec3::new(
        e.x.to_radians(),
        e.y.to_radians(),
        e.z.to_radians(),
    ))
}

/// [`unity_euler_deg`] of angles in radians.
pub(crate) fn unity_euler_rad(e: DVec3) -> DQuat {
    DQuat::from_euler(EulerRot::YXZ, e.y, e.x, e.z)
}

pub(super) fn read(table: &Table, o: &ConvertOptions) -> Result<Recording, GazeError> {
    let times = table.times(table.col("Timeline")?, 1.0)?;
    let direction = table.vec_col("Combine Eye Gaze Vector", 3)?;
    let point = table.opt_vec_col("Combine Eye Gaze Point", 3);
    let status = [
        table.col("Left Eye Pose Status")?,
        table.col("Right Eye Pose Status")?,
    ];
    let mut rays = Vec::with_capacity(table.len());
    for row in table.rows() {
        let mut valid = true;
        for &s in &status {
            valid &= row.num(s)? == POSE_STATUS_VALID;
        }
        let origin = match &point {
            Some(c) => row.vec3(c)?,
            None => DVec3::ZERO,
        };
        rays.push((valid, o.mirror(origin), o.mirror(row.vec3(&direction)?)));
    }
    if let Some(path) = &o.pose {
        let pose = PoseLog::load(path, 1.0, o.units)?;
        return join_with_pose(table, o, &pose, &times, rays);
    }
    let position = table.vec_col("Head Position", 3)?;
    let rotation = table.vec_col("Head Rotation", 3)?;
    let mut rows = Vec::with_capacity(table.len());
    for (row, (valid, eye_offset, gaze)) in table.rows().zip(rays) {
        let gaze = SampleGaze::Head {
            head_position: row.vec3(&position)? * o.units.to_metres(),
            head_rotation: unity_euler_deg(row.vec3(&rotation)?),
            eye_offset,
            gaze,
        };
        rows.push((valid, gaze));
    }
    Ok(one_subject(o.subject_name(&table.path), &times, rows))
}
