//! An OpenXR eye gaze pose per sample (`XR_EXT_eye_gaze_interaction`, or Meta's `XrEyeGazeFB`):
//! `time_ns` (XrTime), `gaze_position` (x, y, z) and `gaze_orientation` (x, y, z, w) with the
//! gaze along the pose's forward axis (-z in OpenXR's right-handed frame; +z in Unity's after
//! OVR's `(x, y, -z)` / `(-x, -y, z, w)` conversion), optional `is_valid` and `confidence`.
//! World or head (view) space is not in the log: `--eye-frame` is required, and head space needs
//! a pose log in the same frame.

use super::{join_with_pose, one_subject, ConvertOptions, EyeFrame, SourceFrame, Table};
use crate::{Frame, GazeError, Ray, Recording, SampleGaze};

/// Meta's `OVREyeGaze` drops samples below this confidence.
pub(super) const DEFAULT_MIN_CONFIDENCE: f64 = 0.5;

pub(super) fn read(
    table: &Table,
    o: &ConvertOptions,
    default_frame: SourceFrame,
) -> Result<(Recording, Frame), GazeError> {
    let frame = o.source_frame.unwrap_or(default_frame);
    let space = o.required(
        o.eye_frame,
        table,
        "the log does not say whether the gaze pose is in head (view) or world space: pass --eye-frame head or --eye-frame world",
    )?;
    let times = table.times(table.col("time_ns")?, 1e-9)?;
    let position = table.vec_col("gaze_position", 3)?;
    let orientation = table.vec_col("gaze_orientation", 4)?;
    let valid = table.opt_col("is_valid");
    let confidence = table.opt_col("confidence");
    let min_confidence = o.min_confidence.unwrap_or(DEFAULT_MIN_CONFIDENCE);
    let mut rays = Vec::with_capacity(table.len());
    for row in table.rows() {
        let flagged = match valid {
            Some(i) => row.flag(i)?,
            None => true,
        };
        let confident = match confidence {
            Some(i) => row.num(i)? >= min_confidence,
            None => true,
        };
        let q = row.quat(&orientation)?;
        let origin = o.mirror(row.vec3(&position)? * o.units.to_metres());
        let direction = o.mirror(q.normalize() * frame.forward());
        rays.push((flagged && confident, origin, direction));
    }
    let recording = match space {
        EyeFrame::World => {
            let rows = rays
                .into_iter()
                .map(|(v, origin, direction)| (v, SampleGaze::World(Ray { origin, direction })))
                .collect();
            one_subject(o.subject_name(&table.path), &times, rows)
        }
        EyeFrame::Head => {
            let pose = o.pose_log(
                table,
                "a head-space gaze pose is relative to the head",
                1e-9,
            )?;
            join_with_pose(table, o, &pose, &times, rays)?
        }
    };
    Ok((recording, frame.handedness()))
}
