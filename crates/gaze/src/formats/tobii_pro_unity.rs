//! The Tobii Pro SDK for Unity's `VRGazeData`, flattened to CSV: quoted `"(x, y, z)"` vectors,
//! Unity's left-handed frame in metres, `DeviceTimeStamp` in microseconds. The world form reads
//! `CombinedGazeRayWorld*` (or one eye's `*GazeRayWorld*`); the head form composes the HMD pose
//! `Pose_Position`/`Pose_Rotation` with the per-eye `GazeOrigin`/`GazeDirection` of the HMD frame.

use glam::DVec3;

use super::{cyclopean, one_subject, ConvertOptions, Eye, EyeFrame, Table};
use crate::{GazeError, Ray, Recording, SampleGaze};

/// `DeviceTimeStamp` ticks per second (microseconds; the shared log steps by ~8,331 at 120 Hz).
const TICKS_PER_S: f64 = 1e6;

/// An eye's columns in the head frame.
struct LocalEye {
    origin: super::VecCol,
    origin_valid: usize,
    direction: super::VecCol,
    direction_valid: usize,
}

impl LocalEye {
    fn columns(table: &Table, side: &str) -> Result<LocalEye, GazeError> {
        Ok(LocalEye {
            origin: table.vec_col(&format!("{side}GazeOrigin"), 3)?,
            origin_valid: table.col(&format!("{side}GazeOriginValid"))?,
            direction: table.vec_col(&format!("{side}GazeDirection"), 3)?,
            direction_valid: table.col(&format!("{side}GazeDirectionValid"))?,
        })
    }

    fn read(
        &self,
        row: &super::Row<'_>,
        o: &ConvertOptions,
    ) -> Result<(bool, DVec3, DVec3), GazeError> {
        let valid = row.flag(self.origin_valid)? && row.flag(self.direction_valid)?;
        Ok((
            valid,
            o.mirror(row.vec3(&self.origin)?),
            o.mirror(row.vec3(&self.direction)?),
        ))
    }
}

pub(super) fn read(table: &Table, o: &ConvertOptions) -> Result<Recording, GazeError> {
    let times = table.times(table.col("DeviceTimeStamp")?, 1.0 / TICKS_PER_S)?;
    let eye = o.eye.unwrap_or(Eye::Combined);
    let mut rows = Vec::with_capacity(table.len());
    match o.eye_frame.unwrap_or(EyeFrame::World) {
        EyeFrame::World => {
            let prefix = match eye {
                Eye::Combined => "CombinedGazeRayWorld",
                Eye::Left => "LeftGazeRayWorld",
                Eye::Right => "RightGazeRayWorld",
            };
            let origin = table.vec_col(&format!("{prefix}Origin"), 3)?;
            let direction = table.vec_col(&format!("{prefix}Direction"), 3)?;
            let valid = table.col(&format!("{prefix}Valid"))?;
            for row in table.rows() {
                let ray = Ray {
                    origin: o.mirror(row.vec3(&origin)?),
                    direction: o.mirror(row.vec3(&direction)?),
                };
                rows.push((row.flag(valid)?, SampleGaze::World(ray)));
            }
        }
        EyeFrame::Head => {
            let position = table.vec_col("Pose_Position", 3)?;
            let rotation = table.vec_col("Pose_Rotation", 4)?;
            let pose_valid = table.col("Pose_Valid")?;
            let left = LocalEye::columns(table, "Left")?;
            let right = LocalEye::columns(table, "Right")?;
            for row in table.rows() {
                let (valid, eye_offset, gaze) = match eye {
                    Eye::Left => left.read(&row, o)?,
                    Eye::Right => right.read(&row, o)?,
                    Eye::Combined => {
                        let (lv, lo, ld) = left.read(&row, o)?;
                        let (rv, ro, rd) = right.read(&row, o)?;
                        let (origin, direction) = cyclopean((lo, ld), (ro, rd));
                        (lv && rv, origin, direction)
                    }
                };
                let gaze = SampleGaze::Head {
                    head_position: row.vec3(&position)?,
                    head_rotation: row.quat(&rotation)?,
                    eye_offset,
                    gaze,
                };
                rows.push((valid && row.flag(pose_valid)?, gaze));
            }
        }
    }
    Ok(one_subject(o.subject_name(&table.path), &times, rows))
}
