//! HTC SRanipal `VerboseData` per eye (`left.`, `right.`, `combined.` prefixes):
//! `gaze_origin_mm` (mm) and `gaze_direction_normalized` in the device frame (right-handed, x to
//! the wearer's left, y up, z forward), `eye_data_validata_bit_mask` (bit 0 origin, bit 1
//! direction valid), `timestamp` in ms. Negating x (and mm -> m for the origin) gives Unity's
//! head frame; the head pose comes from a pose log joined by timestamp.

use glam::DVec3;

use super::{join_with_pose, ConvertOptions, Eye, Table};
use crate::{GazeError, Recording};

/// Bits 0 (origin) and 1 (direction) of `eye_data_validata_bit_mask`.
const RAY_VALID_BITS: u64 = 0b11;

/// Device frame (x to the wearer's left) to Unity's head frame (x right): x negated.
fn to_unity(v: DVec3) -> DVec3 {
    DVec3::new(-v.x, v.y, v.z)
}

pub(super) fn read(table: &Table, o: &ConvertOptions) -> Result<Recording, GazeError> {
    let prefix = match o.eye.unwrap_or(Eye::Combined) {
        Eye::Combined => "combined",
        Eye::Left => "left",
        Eye::Right => "right",
    };
    let times = table.times(table.col("timestamp")?, 1e-3)?;
    let origin = table.vec_col(&format!("{prefix}.gaze_origin_mm"), 3)?;
    let direction = table.vec_col(&format!("{prefix}.gaze_direction_normalized"), 3)?;
    let mask = table.col(&format!("{prefix}.eye_data_validata_bit_mask"))?;
    let mut rays = Vec::with_capacity(table.len());
    for row in table.rows() {
        let m = row.num(mask)?;
        let bits = if m.is_finite() && m >= 0.0 && m.fract() == 0.0 {
            m as u64
        } else {
            return Err(row.field_error(mask, "a non-negative integer bit mask"));
        };
        let origin_m = to_unity(o.mirror(row.vec3(&origin)?)) / 1000.0;
        let dir = to_unity(o.mirror(row.vec3(&direction)?));
        rays.push((bits & RAY_VALID_BITS == RAY_VALID_BITS, origin_m, dir));
    }
    let pose = o.pose_log(table, "SRanipal gaze is relative to the HMD", 1e-3)?;
    join_with_pose(table, o, &pose, &times, rays)
}
