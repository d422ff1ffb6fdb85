//! The Varjo XR plugin's example logger: `;`-separated, `CaptureTime` (ns), `HMDPosition` and
//! `HMDRotation` (the XR camera's pose relative to the rig), `GazeStatus` (INVALID / ADJUST /
//! VALID or 0 / 1 / 2), `CombinedGazeForward` and `CombinedGazePosition` relative to the head,
//! all in Unity's frame and metres; invalid fields are empty.

use super::{one_subject, ConvertOptions, Table};
use crate::{GazeError, Recording, SampleGaze};

pub(super) fn read(table: &Table, o: &ConvertOptions) -> Result<Recording, GazeError> {
    let times = table.times(table.col("CaptureTime")?, 1e-9)?;
    let position = table.vec_col("HMDPosition", 3)?;
    let rotation = table.vec_col("HMDRotation", 4)?;
    let status = table.col("GazeStatus")?;
    let forward = table.vec_col("CombinedGazeForward", 3)?;
    let eye = table.vec_col("CombinedGazePosition", 3)?;
    let mut rows = Vec::with_capacity(table.len());
    for row in table.rows() {
        let valid = match row.field(status).to_ascii_uppercase().as_str() {
            "VALID" | "ADJUST" | "2" | "1" => true,
            "INVALID" | "0" | "" => false,
            _ => return Err(row.field_error(status, "INVALID, ADJUST or VALID")),
        };
        let gaze = SampleGaze::Head {
            head_position: row.vec3(&position)? * o.units.to_metres(),
            head_rotation: row.quat(&rotation)?,
            eye_offset: o.mirror(row.vec3(&eye)?),
            gaze: o.mirror(row.vec3(&forward)?),
        };
        rows.push((valid, gaze));
    }
    Ok(one_subject(o.subject_name(&table.path), &times, rows))
}
