//! A log of the Tobii XR SDK's `TobiiXR_EyeTrackingData`: `Timestamp` (s, Unity's
//! `Time.unscaledTime`), `GazeRay.Origin`, `GazeRay.Direction`, `GazeRay.IsValid`, in Unity's
//! frame and metres. The SDK offers local (head-relative, the XR camera's frame) and world
//! tracking space and the log does not say which: `--eye-frame` is required, and the local form
//! needs a head pose log.

use super::{join_with_pose, one_subject, ConvertOptions, EyeFrame, Table};
use crate::{GazeError, Ray, Recording, SampleGaze};

pub(super) fn read(table: &Table, o: &ConvertOptions) -> Result<Recording, GazeError> {
    let frame = o.required(
        o.eye_frame,
        table,
        "the log does not say whether GazeRay is in local (head) or world tracking space: pass --eye-frame head or --eye-frame world",
    )?;
    let times = table.times(table.col("Timestamp")?, 1.0)?;
    let origin = table.vec_col("GazeRay.Origin", 3)?;
    let direction = table.vec_col("GazeRay.Direction", 3)?;
    let valid = table.col("GazeRay.IsValid")?;
    let mut rays = Vec::with_capacity(table.len());
    for row in table.rows() {
        rays.push((
            row.flag(valid)?,
            o.mirror(row.vec3(&origin)?),
            o.mirror(row.vec3(&direction)?),
        ));
    }
    match frame {
        EyeFrame::World => {
            let rows = rays
                .into_iter()
                .map(|(v, origin, direction)| (v, SampleGaze::World(Ray { origin, direction })))
                .collect();
            Ok(one_subject(o.subject_name(&table.path), &times, rows))
        }
        EyeFrame::Head => {
            let pose = o.pose_log(table, "local GazeRay values are relative to the head", 1.0)?;
            join_with_pose(table, o, &pose, &times, rays)
        }
    }
}
