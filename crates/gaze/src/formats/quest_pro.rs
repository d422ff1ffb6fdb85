//! Meta Quest Pro. Two layouts: OVR eye gaze poses in Unity's frame (the [`super::openxr`]
//! columns, `(x, y, -z)` / `(-x, -y, z, w)` already applied), and the public one-row-per-eye
//! layout `ViewIndex, FOV1..4, PositionX/Y/Z, QuaternionX..W, GazeQX..W, GazePosX/Y/Z, timestep`
//! (world space, `timestep` in ms, no validity column; its frame is unconfirmed, so
//! `--source-frame` is required). Both eyes are kept as two streams of one subject, or combined
//! into a cyclopean ray per frame (`--combine-eyes`).

use glam::DVec3;

use super::{cyclopean, openxr, ConvertOptions, Eye, SourceFrame, Table};
use crate::{Frame, GazeError, GazeSample, Ray, Recording, SampleGaze};

pub(super) fn read(table: &Table, o: &ConvertOptions) -> Result<(Recording, Frame), GazeError> {
    if !table.has("ViewIndex") {
        return openxr::read(table, o, SourceFrame::Unity);
    }
    let frame = o.required(
        o.source_frame,
        table,
        "the one-row-per-eye layout does not say its frame: pass --source-frame openxr (right-handed, -z forward) or --source-frame unity (left-handed, +z forward)",
    )?;
    let times = table.times(table.col("timestep")?, 1e-3)?;
    let view = table.col("ViewIndex")?;
    let orientation = table.vec_col("GazeQ", 4)?;
    let position = table.vec_col("GazePos", 3)?;
    // (time, eye 0 = left / 1 = right, origin, direction) per row.
    let mut eyes: Vec<(f64, usize, DVec3, DVec3)> = Vec::with_capacity(table.len());
    for (row, &t) in table.rows().zip(&times) {
        let v = row.num(view)?;
        let index = match (v == 0.0, v == 1.0) {
            (true, _) => 0,
            (_, true) => 1,
            _ => return Err(row.field_error(view, "0 (left eye) or 1 (right eye)")),
        };
        let q = row.quat(&orientation)?;
        let origin = o.mirror(row.vec3(&position)? * o.units.to_metres());
        let direction = o.mirror(q.normalize() * frame.forward());
        eyes.push((t, index, origin, direction));
    }
    let t0 = times.first().copied().unwrap_or(0.0);
    let mut recording = Recording {
        subjects: vec![o.subject_name(&table.path)],
        samples: Vec::with_capacity(eyes.len()),
        stimuli: Vec::new(),
    };
    let mut push = |t: f64, origin: DVec3, direction: DVec3| {
        let index = recording.samples.len() as u32;
        recording.samples.push(GazeSample {
            subject: 0,
            index,
            t: t - t0,
            valid: true,
            gaze: SampleGaze::World(Ray { origin, direction }),
            model_yaw_deg: None,
            stimulus: None,
        });
    };
    if o.combine_eyes {
        // Rows of one frame share a timestep; a frame with one eye only has no cyclopean ray.
        let mut k = 0;
        while k < eyes.len() {
            let (t, _, _, _) = eyes[k];
            let end = (k..eyes.len())
                .find(|&j| eyes[j].0 != t)
                .unwrap_or(eyes.len());
            let pick = |e: usize| eyes[k..end].iter().find(|r| r.1 == e).map(|r| (r.2, r.3));
            let (origin, direction) = match (pick(0), pick(1)) {
                (Some(l), Some(r)) => cyclopean(l, r),
                _ => (DVec3::NAN, DVec3::NAN),
            };
            push(t, origin, direction);
            k = end;
        }
    } else {
        // Each eye as its own stream, left first: numbering is per stream order, so the odd/even
        // split of Eq. 12 alternates samples within each eye.
        let wanted: &[usize] = match o.eye {
            Some(Eye::Left) => &[0],
            Some(Eye::Right) => &[1],
            _ => &[0, 1],
        };
        for &e in wanted {
            for &(t, _, origin, direction) in eyes.iter().filter(|r| r.1 == e) {
                push(t, origin, direction);
            }
        }
    }
    Ok((recording, frame.handedness()))
}
