//! Per-face hits (S_raw of Eq. 8) of one strategy, as counts or duration-weighted sums: the
//! odd/even split of Eq. 12, each subject's, and how they are read and written.

use std::path::Path;

use anyhow::{bail, Result};
use meshgaze_export::{read_array, read_npz_arrays, write_npy, write_npz, Array, Values};
use meshgaze_sampling::{FaceHits, Visibility};

/// Per-face hits of one strategy: counts, or duration-weighted sums.
#[derive(Debug, Clone, PartialEq)]
pub enum Hits {
    Counts(FaceHits<u32>),
    Weighted(FaceHits<f64>),
}

/// The same selection of a [`FaceHits`] of either kind, as `f64`.
macro_rules! as_f64 {
    ($hits:expr, |$h:ident| $pick:expr) => {
        match $hits {
            Hits::Counts($h) => $pick.iter().map(|&x| f64::from(x)).collect(),
            Hits::Weighted($h) => $pick.clone(),
        }
    };
}

impl Hits {
    /// S_raw per face as `f64` (exact for counts).
    pub fn face_hits(&self) -> Vec<f64> {
        as_f64!(self, |h| h.face_hits)
    }

    pub fn odd(&self) -> Vec<f64> {
        as_f64!(self, |h| h.face_hits_odd)
    }

    pub fn even(&self) -> Vec<f64> {
        as_f64!(self, |h| h.face_hits_even)
    }

    pub fn subjects(&self) -> usize {
        match self {
            Hits::Counts(h) => h.face_hits_by_subject.len(),
            Hits::Weighted(h) => h.face_hits_by_subject.len(),
        }
    }

    /// The summed hits of `subjects`: counts are summed as integers, then converted.
    pub fn sum_subjects(&self, subjects: &[usize]) -> Vec<f64> {
        fn sum<T: Copy + Default + std::ops::AddAssign>(h: &FaceHits<T>, s: &[usize]) -> Vec<T> {
            let mut out = vec![T::default(); h.face_hits.len()];
            for &k in s {
                for (o, &x) in out.iter_mut().zip(&h.face_hits_by_subject[k]) {
                    *o += x;
                }
            }
            out
        }
        match self {
            Hits::Counts(h) => sum(h, subjects).into_iter().map(f64::from).collect(),
            Hits::Weighted(h) => sum(h, subjects),
        }
    }

    /// Whether face `f` has a kept hit.
    pub fn is_hit(&self, f: usize) -> bool {
        match self {
            Hits::Counts(h) => h.face_hits[f] > 0,
            Hits::Weighted(h) => h.face_hits[f] > 0.0,
        }
    }

    /// Writes `face_hits.npy`, the odd/even splits and `face_hits_by_subject.npz` (`uint32`,
    /// or `float64` when weighted).
    pub fn write(&self, dir: &Path, subject_names: &[String]) -> Result<()> {
        match self {
            Hits::Counts(h) => write_face_hits(dir, h, subject_names),
            Hits::Weighted(h) => write_face_hits(dir, h, subject_names),
        }
    }
}

fn write_face_hits<T: npyz::AutoSerialize + Copy>(
    dir: &Path,
    hits: &FaceHits<T>,
    subject_names: &[String],
) -> Result<()> {
    write_npy(&dir.join("face_hits.npy"), &hits.face_hits)?;
    write_npy(&dir.join("face_hits_odd.npy"), &hits.face_hits_odd)?;
    write_npy(&dir.join("face_hits_even.npy"), &hits.face_hits_even)?;
    let by: Vec<(String, &[T])> = subject_names
        .iter()
        .cloned()
        .zip(hits.face_hits_by_subject.iter().map(Vec::as_slice))
        .collect();
    write_npz(&dir.join("face_hits_by_subject.npz"), &by)?;
    Ok(())
}

/// Writes `visible_faces.npy` and `visible_vertices.npy` (`uint8`, 1 = visible).
pub fn write_visibility(dir: &Path, vis: &Visibility) -> Result<()> {
    let bytes = |v: &[bool]| v.iter().map(|&b| u8::from(b)).collect::<Vec<u8>>();
    write_npy(&dir.join("visible_faces.npy"), &bytes(&vis.faces))?;
    write_npy(&dir.join("visible_vertices.npy"), &bytes(&vis.vertices))?;
    Ok(())
}

/// Per-face hits from a file for `diffuse --hits`: a 1-D `.npy` of any integer or float dtype
/// (counts, or duration-weighted or external weights), or with `subject` that subject's array
/// of a `face_hits_by_subject.npz`. Negative, NaN and infinite values are errors naming the
/// file and index.
pub fn read_hits(path: &Path, subject: Option<&str>) -> Result<Vec<f64>> {
    let npz = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("npz"));
    let array = match (npz, subject) {
        (true, Some(name)) => {
            let mut arrays = read_npz_arrays(path)?;
            match arrays.iter().position(|(n, _)| n == name) {
                Some(i) => arrays.swap_remove(i).1,
                None => bail!(
                    "{}: no subject {name:?}; the subjects are {}",
                    path.display(),
                    subject_list(&arrays)
                ),
            }
        }
        (true, None) => bail!(
            "{}: an .npz holds one array per subject ({}): pick one with --subject",
            path.display(),
            subject_list(&read_npz_arrays(path)?)
        ),
        (false, Some(_)) => bail!(
            "--subject picks one array of a face_hits_by_subject.npz, but {} is not an .npz",
            path.display()
        ),
        (false, None) => read_array(path)?,
    };
    let what = match subject {
        Some(name) => format!("hits of subject {name}"),
        None => "hits".to_string(),
    };
    array.one_d(path, &what)?;
    let bad = |i: usize, v: &dyn std::fmt::Display| {
        anyhow::anyhow!(
            "{}: {what} must be finite and >= 0, but index {i} is {v}",
            path.display()
        )
    };
    match array.values {
        Values::Int(v) => v
            .into_iter()
            .enumerate()
            .map(|(i, x)| if x < 0 { Err(bad(i, &x)) } else { Ok(x as f64) })
            .collect(),
        Values::Float(v) => {
            if let Some(i) = v.iter().position(|x| !(x.is_finite() && *x >= 0.0)) {
                return Err(bad(i, &v[i]));
            }
            Ok(v)
        }
        Values::Bool(_) => bail!(
            "{}: {what} must be integer or float counts, got dtype {}",
            path.display(),
            array.descr
        ),
    }
}

/// The names of an `.npz`'s arrays, comma-separated.
fn subject_list(arrays: &[(String, Array)]) -> String {
    let names: Vec<&str> = arrays.iter().map(|(n, _)| n.as_str()).collect();
    names.join(", ")
}
