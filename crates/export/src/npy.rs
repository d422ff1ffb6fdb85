//! NumPy arrays: `.npy` (one array) and `.npz` (a zip of named `.npy` entries, as
//! `numpy.savez` writes), little-endian, C order.

use std::io::{Read, Write};
use std::path::Path;

use npyz::WriterBuilder;

use crate::{write_atomic, ExportError};

fn npy_bytes<T: npyz::AutoSerialize + Copy>(data: &[T]) -> std::io::Result<Vec<u8>> {
    let mut buf = Vec::with_capacity(128 + std::mem::size_of_val(data));
    {
        let mut w = npyz::WriteOptions::new()
            .default_dtype()
            .shape(&[data.len() as u64])
            .writer(&mut buf)
            .begin_nd()?;
        w.extend(data.iter().copied())?;
        w.finish()?;
    }
    Ok(buf)
}

/// Writes a 1-D array (`u32` -> `<u4`, `f32` -> `<f4`, ...) to `path`, atomically.
pub fn write_npy<T: npyz::AutoSerialize + Copy>(
    path: &Path,
    data: &[T],
) -> Result<(), ExportError> {
    let bytes = npy_bytes(data).map_err(ExportError::io(path))?;
    write_atomic(path, &bytes)
}

/// Writes named 1-D arrays into one `.npz` (uncompressed), atomically: `np.load(path)[name]`.
pub fn write_npz<T: npyz::AutoSerialize + Copy>(
    path: &Path,
    arrays: &[(String, &[T])],
) -> Result<(), ExportError> {
    let mut zip = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    let options = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Stored)
        .large_file(false);
    let zerr = |e: zip::result::ZipError| ExportError::Format {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    for (name, data) in arrays {
        zip.start_file(format!("{name}.npy"), options)
            .map_err(zerr)?;
        let bytes = npy_bytes(data).map_err(ExportError::io(path))?;
        zip.write_all(&bytes).map_err(ExportError::io(path))?;
    }
    let bytes = zip.finish().map_err(zerr)?.into_inner();
    write_atomic(path, &bytes)
}

fn read_npy<T: npyz::Deserialize>(path: &Path, bytes: &[u8]) -> Result<Vec<T>, ExportError> {
    let fmt = |message: String| ExportError::Format {
        path: path.to_path_buf(),
        message,
    };
    let file = npyz::NpyFile::new(bytes).map_err(|e| fmt(format!("not a .npy file: {e}")))?;
    if file.shape().len() != 1 {
        return Err(fmt(format!(
            "expected a 1-D array, got shape {:?}",
            file.shape()
        )));
    }
    let dtype = file.dtype().descr();
    file.into_vec::<T>()
        .map_err(|e| fmt(format!("cannot read dtype {dtype}: {e}")))
}

fn read_all(path: &Path) -> Result<Vec<u8>, ExportError> {
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|mut f| f.read_to_end(&mut bytes))
        .map_err(ExportError::io(path))?;
    Ok(bytes)
}

/// Reads a 1-D float array (`<f4`; `<f8` is converted).
pub fn read_npy_f32(path: &Path) -> Result<Vec<f32>, ExportError> {
    let bytes = read_all(path)?;
    read_npy::<f32>(path, &bytes).or_else(|_| {
        read_npy::<f64>(path, &bytes).map(|v| v.into_iter().map(|x| x as f32).collect())
    })
}

/// Reads a 1-D unsigned integer array (`<u4`; `<i4`, `<i8`, `<u8` are converted when in range).
pub fn read_npy_u32(path: &Path) -> Result<Vec<u32>, ExportError> {
    let bytes = read_all(path)?;
    if let Ok(v) = read_npy::<u32>(path, &bytes) {
        return Ok(v);
    }
    let wide: Vec<i64> = read_npy::<i64>(path, &bytes)
        .or_else(|_| read_npy::<i32>(path, &bytes).map(|v| v.into_iter().map(i64::from).collect()))
        .or_else(|_| {
            read_npy::<u64>(path, &bytes).map(|v| {
                v.into_iter()
                    .map(|x| x.min(i64::MAX as u64) as i64)
                    .collect()
            })
        })?;
    wide.iter()
        .map(|&x| u32::try_from(x).ok())
        .collect::<Option<Vec<u32>>>()
        .ok_or_else(|| ExportError::Format {
            path: path.to_path_buf(),
            message: "values outside the range of uint32".into(),
        })
}

/// Reads every array of a `.npz` written by [`write_npz`] (or `numpy.savez`) as `u32`.
pub fn read_npz_u32(path: &Path) -> Result<Vec<(String, Vec<u32>)>, ExportError> {
    let bytes = read_all(path)?;
    let zerr = |e: zip::result::ZipError| ExportError::Format {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let mut zip = zip::ZipArchive::new(std::io::Cursor::new(bytes)).map_err(zerr)?;
    let mut out = Vec::new();
    for i in 0..zip.len() {
        let mut entry = zip.by_index(i).map_err(zerr)?;
        let name = entry.name().trim_end_matches(".npy").to_string();
        let mut data = Vec::new();
        entry
            .read_to_end(&mut data)
            .map_err(ExportError::io(path))?;
        out.push((name, read_npy::<u32>(path, &data)?));
    }
    Ok(out)
}

/// Reads a 1-D float array from `.npy`, or from a text file (`.csv`, `.txt`) with one value per
/// line (blank lines and `#` comments skipped; a single header line that is not a number is
/// allowed). Errors name the file and, for text, the line.
pub fn read_values(path: &Path) -> Result<Vec<f32>, ExportError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_lowercase);
    if ext.as_deref() == Some("npy") {
        return read_npy_f32(path);
    }
    let bytes = read_all(path)?;
    let text = std::str::from_utf8(&bytes).map_err(|_| ExportError::Format {
        path: path.to_path_buf(),
        message: "not a .npy file and not UTF-8 text".into(),
    })?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let field = line.split('#').next().unwrap_or("").trim();
        if field.is_empty() {
            continue;
        }
        match field.parse::<f32>() {
            Ok(v) => out.push(v),
            Err(_) if out.is_empty() && i == 0 => {} // a header
            Err(_) => {
                return Err(ExportError::Format {
                    path: path.to_path_buf(),
                    message: format!("line {}: {field:?} is not a number", i + 1),
                })
            }
        }
    }
    if out.is_empty() {
        return Err(ExportError::Format {
            path: path.to_path_buf(),
            message: "no values".into(),
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn npy_header_and_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("h.npy");
        write_npy(&p, &[1u32, 2, 3]).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        assert_eq!(&bytes[..6], b"\x93NUMPY");
        let header = String::from_utf8_lossy(&bytes[10..]);
        assert!(
            header.contains("'descr': '<u4'") && header.contains("(3, )"),
            "{header}"
        );
        assert_eq!(read_npy_u32(&p).unwrap(), vec![1, 2, 3]);
        write_npy(&p, &[0.5f32, -1.0]).unwrap();
        assert_eq!(read_npy_f32(&p).unwrap(), vec![0.5, -1.0]);
        write_npy(&p, &[7i64, 8]).unwrap();
        assert_eq!(read_npy_u32(&p).unwrap(), vec![7, 8]);
        write_npy(&p, &[-1i64]).unwrap();
        assert!(read_npy_u32(&p).is_err());
        std::fs::write(&p, b"garbage").unwrap();
        let e = read_npy_f32(&p).unwrap_err().to_string();
        assert!(e.contains("h.npy") && e.contains("not a .npy"), "{e}");
    }

    #[test]
    fn npz_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.npz");
        let (a, b) = (vec![1u32, 0, 4], vec![9u32, 9, 9]);
        write_npz(
            &p,
            &[("P01".to_string(), &a[..]), ("P02".to_string(), &b[..])],
        )
        .unwrap();
        let back = read_npz_u32(&p).unwrap();
        assert_eq!(back, vec![("P01".to_string(), a), ("P02".to_string(), b)]);
    }

    #[test]
    fn values_from_npy_or_text() {
        let dir = tempfile::tempdir().unwrap();
        let npy = dir.path().join("v.npy");
        write_npy(&npy, &[1.5f32, 2.0]).unwrap();
        assert_eq!(read_values(&npy).unwrap(), vec![1.5, 2.0]);
        let csv = dir.path().join("v.csv");
        std::fs::write(&csv, "saliency\n0.25\n\n# note\n1e-3\n").unwrap();
        assert_eq!(read_values(&csv).unwrap(), vec![0.25, 0.001]);
        std::fs::write(&csv, "0.25\nx\n").unwrap();
        let e = read_values(&csv).unwrap_err().to_string();
        assert!(e.contains("v.csv") && e.contains("line 2"), "{e}");
        std::fs::write(&csv, "\n").unwrap();
        assert!(read_values(&csv).is_err());
    }
}
