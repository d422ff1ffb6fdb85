//! NumPy arrays: `.npy` (one array) and `.npz` (a zip of named `.npy` entries, as
//! `numpy.savez` writes). Arrays are written little-endian, C order. [`read_array`] reads any
//! bool, integer or float `.npy` (either byte order, C or Fortran order, any number of
//! dimensions), and also text files with one value per line, so a command that reads its maps
//! with it takes either.

use std::io::{Read, Write};
use std::path::Path;
use std::str::FromStr;

use npyz::{DType, NpyFile, NpyHeader, Order, TypeChar, WriterBuilder};

use crate::{write_atomic_with, ExportError};

/// Writes `data` as a 1-D `.npy` into `w`.
fn write_npy_to<T: npyz::AutoSerialize + Copy>(
    w: &mut impl Write,
    data: &[T],
) -> std::io::Result<()> {
    let mut npy = npyz::WriteOptions::new()
        .default_dtype()
        .shape(&[data.len() as u64])
        .writer(w)
        .begin_nd()?;
    npy.extend(data.iter().copied())?;
    npy.finish()
}

/// Writes a 1-D array (`u32` -> `<u4`, `f32` -> `<f4`, ...) to `path`, atomically.
pub fn write_npy<T: npyz::AutoSerialize + Copy>(
    path: &Path,
    data: &[T],
) -> Result<(), ExportError> {
    write_atomic_with(path, |w| write_npy_to(w, data))
}

/// Writes named 1-D arrays into one `.npz` (uncompressed), atomically: `np.load(path)[name]`.
/// Entries are streamed into the file, not gathered in memory first.
pub fn write_npz<T: npyz::AutoSerialize + Copy>(
    path: &Path,
    arrays: &[(String, &[T])],
) -> Result<(), ExportError> {
    let options = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Stored)
        .large_file(false);
    write_atomic_with(path, |w| {
        let mut zip = zip::ZipWriter::new(w);
        for (name, data) in arrays {
            zip.start_file(format!("{name}.npy"), options)
                .map_err(std::io::Error::other)?;
            // Buffered, so that the zip writer (and its CRC) sees large writes rather than one
            // value at a time.
            let mut entry = std::io::BufWriter::with_capacity(1 << 16, &mut zip);
            write_npy_to(&mut entry, data)?;
            entry.flush()?;
        }
        zip.finish().map_err(std::io::Error::other)?;
        Ok(())
    })
}

/// The values of an [`Array`], flat, in C order (the last axis varies fastest).
#[derive(Debug, Clone, PartialEq)]
pub enum Values {
    /// `|b1`.
    Bool(Vec<bool>),
    /// Every signed and unsigned integer dtype of 1, 2, 4 or 8 bytes (`uint64` values above
    /// `i64::MAX` are an error).
    Int(Vec<i64>),
    /// `float32` and `float64`, and the values of a text file.
    Float(Vec<f64>),
}

impl Values {
    /// The number of values.
    pub fn len(&self) -> usize {
        match self {
            Values::Bool(v) => v.len(),
            Values::Int(v) => v.len(),
            Values::Float(v) => v.len(),
        }
    }

    /// Whether there are no values.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Every value as `f64`: `false` / `true` as 0 / 1, integers rounded to the nearest `f64`
    /// (exact up to 2^53).
    pub fn into_f64(self) -> Vec<f64> {
        match self {
            Values::Bool(v) => v.into_iter().map(|b| f64::from(u8::from(b))).collect(),
            Values::Int(v) => v.into_iter().map(|x| x as f64).collect(),
            Values::Float(v) => v,
        }
    }
}

/// An array read by [`read_array`].
#[derive(Debug, Clone, PartialEq)]
pub struct Array {
    /// The shape as in the file; `[n]` for a text file of `n` values.
    pub shape: Vec<usize>,
    /// The dtype as NumPy writes it (`<f4`, `|b1`, `>i8`, ...); `<f8` for a text file.
    pub descr: String,
    /// The values, in C order whatever the file's order.
    pub values: Values,
}

impl Array {
    /// The length of a 1-D array; otherwise an error naming `path` and saying that `what` (e.g.
    /// `"truth"`) must be a 1-D array.
    pub fn one_d(&self, path: &Path, what: &str) -> Result<usize, ExportError> {
        match self.shape.as_slice() {
            [n] => Ok(*n),
            s => Err(format_error(
                path,
                format!("{what} must be a 1-D array, got shape {s:?}"),
            )),
        }
    }

    fn expect_1d(&self) -> Result<(), String> {
        match self.shape.as_slice() {
            [_] => Ok(()),
            s => Err(format!("expected a 1-D array, got shape {s:?}")),
        }
    }

    fn into_f32(self) -> Result<Vec<f32>, String> {
        self.expect_1d()?;
        match self.values {
            Values::Float(v) => Ok(v.into_iter().map(|x| x as f32).collect()),
            _ => Err(format!(
                "expected a float array (float32 or float64), got dtype {}",
                self.descr
            )),
        }
    }

    fn into_u32(self) -> Result<Vec<u32>, String> {
        self.expect_1d()?;
        match self.values {
            Values::Int(v) => v
                .iter()
                .enumerate()
                .map(|(i, &x)| {
                    u32::try_from(x).map_err(|_| {
                        format!("value {x} at index {i} is outside the range of uint32")
                    })
                })
                .collect(),
            _ => Err(format!(
                "expected an integer array, got dtype {}",
                self.descr
            )),
        }
    }
}

fn format_error(path: &Path, message: impl Into<String>) -> ExportError {
    ExportError::Format {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

fn read_all(path: &Path) -> Result<Vec<u8>, ExportError> {
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|mut f| f.read_to_end(&mut bytes))
        .map_err(ExportError::io(path))?;
    Ok(bytes)
}

/// Whether `bytes` (read from `path`) are to be read as `.npy`: they start with the NumPy magic
/// string, or the name ends in `.npy` (so that a damaged `.npy` gets a `.npy` error).
fn is_npy(path: &Path, bytes: &[u8]) -> bool {
    bytes.starts_with(b"\x93NUMPY")
        || path
            .extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| e.eq_ignore_ascii_case("npy"))
}

/// Reorders `v`, stored with the element strides `strides` (the file's order), into C order.
fn to_c_order<T: Copy>(v: Vec<T>, shape: &[usize], strides: &[u64]) -> Vec<T> {
    let mut out = Vec::with_capacity(v.len());
    let mut index = vec![0usize; shape.len()];
    for _ in 0..v.len() {
        let at: u64 = index.iter().zip(strides).map(|(&i, &s)| i as u64 * s).sum();
        out.push(v[at as usize]);
        for k in (0..shape.len()).rev() {
            index[k] += 1;
            if index[k] < shape[k] {
                break;
            }
            index[k] = 0;
        }
    }
    out
}

/// Parses the bytes of one `.npy` array; the error is the message, without the file name.
fn parse_npy(bytes: &[u8]) -> Result<Array, String> {
    parse_npy_data(bytes).map_err(|m| format!("not a readable .npy array: {m}"))
}

fn parse_npy_data(bytes: &[u8]) -> Result<Array, String> {
    // The first line only: a header syntax error comes with a multi-line excerpt.
    let bad = |e: std::io::Error| {
        let e = e.to_string();
        e.lines().next().unwrap_or("").trim_end().to_string()
    };
    let mut data = bytes;
    let header = NpyHeader::from_reader(&mut data).map_err(|e| {
        let cut = e.kind() == std::io::ErrorKind::UnexpectedEof || bytes.len() < 8;
        if cut && bytes.starts_with(b"\x93NUMPY") {
            "truncated header".to_string()
        } else {
            bad(e)
        }
    })?;
    let dtype = header.dtype();
    let descr = match &dtype {
        DType::Plain(ts) => ts.to_string(),
        other => other.descr(),
    };
    let shape = header
        .shape()
        .iter()
        .map(|&d| {
            usize::try_from(d).map_err(|_| format!("shape {:?} is too large", header.shape()))
        })
        .collect::<Result<Vec<usize>, String>>()?;
    let unsupported =
        || format!("unsupported dtype {descr} (bool, integer, float32 or float64 only)");
    let DType::Plain(ts) = &dtype else {
        return Err(unsupported());
    };
    let (kind, size) = (ts.type_char(), ts.size_field());
    if !matches!(
        (kind, size),
        (TypeChar::Bool, 1)
            | (TypeChar::Int | TypeChar::Uint, 1 | 2 | 4 | 8)
            | (TypeChar::Float, 4 | 8)
    ) {
        return Err(unsupported());
    }
    let expected = shape
        .iter()
        .try_fold(size as usize, |a, &d| a.checked_mul(d))
        .ok_or_else(|| format!("shape {shape:?} of {descr} is too large"))?;
    if data.len() != expected {
        return Err(format!(
            "{} data bytes for shape {shape:?} of {descr}, expected {expected}{}",
            data.len(),
            if data.len() < expected {
                " (truncated)"
            } else {
                ""
            }
        ));
    }
    let order = header.order();
    let strides = header.strides().to_vec();
    let file = NpyFile::with_header(header, data);
    let read = |e: std::io::Error| format!("cannot read the {descr} data: {e}");
    let values = match (kind, size) {
        (TypeChar::Bool, _) => Values::Bool(file.into_vec::<bool>().map_err(read)?),
        (TypeChar::Int, 1) => Values::Int(widen(file.into_vec::<i8>().map_err(read)?)),
        (TypeChar::Int, 2) => Values::Int(widen(file.into_vec::<i16>().map_err(read)?)),
        (TypeChar::Int, 4) => Values::Int(widen(file.into_vec::<i32>().map_err(read)?)),
        (TypeChar::Int, _) => Values::Int(file.into_vec::<i64>().map_err(read)?),
        (TypeChar::Uint, 1) => Values::Int(widen(file.into_vec::<u8>().map_err(read)?)),
        (TypeChar::Uint, 2) => Values::Int(widen(file.into_vec::<u16>().map_err(read)?)),
        (TypeChar::Uint, 4) => Values::Int(widen(file.into_vec::<u32>().map_err(read)?)),
        (TypeChar::Uint, _) => {
            let v = file.into_vec::<u64>().map_err(read)?;
            Values::Int(
                v.iter()
                    .enumerate()
                    .map(|(i, &x)| {
                        i64::try_from(x).map_err(|_| {
                            format!("value {x} at index {i} is outside the range of int64")
                        })
                    })
                    .collect::<Result<Vec<i64>, String>>()?,
            )
        }
        (TypeChar::Float, 4) => Values::Float(
            file.into_vec::<f32>()
                .map_err(read)?
                .into_iter()
                .map(f64::from)
                .collect(),
        ),
        _ => Values::Float(file.into_vec::<f64>().map_err(read)?),
    };
    let values = if order == Order::Fortran && shape.len() > 1 {
        match values {
            Values::Bool(v) => Values::Bool(to_c_order(v, &shape, &strides)),
            Values::Int(v) => Values::Int(to_c_order(v, &shape, &strides)),
            Values::Float(v) => Values::Float(to_c_order(v, &shape, &strides)),
        }
    } else {
        values
    };
    Ok(Array {
        shape,
        descr,
        values,
    })
}

fn widen<T: Into<i64>>(v: Vec<T>) -> Vec<i64> {
    v.into_iter().map(Into::into).collect()
}

/// Parses a text file of one value per line (see [`read_array`]).
fn parse_text<T: FromStr>(path: &Path, bytes: &[u8]) -> Result<Vec<T>, ExportError> {
    let text = std::str::from_utf8(bytes)
        .map_err(|_| format_error(path, "not a .npy array and not UTF-8 text"))?;
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut out = Vec::new();
    let mut header = false;
    for (i, line) in text.lines().enumerate() {
        let field = line.split('#').next().unwrap_or("").trim();
        if field.is_empty() {
            continue;
        }
        match field.parse::<T>() {
            Ok(v) => out.push(v),
            Err(_) if out.is_empty() && !header => header = true,
            Err(_) => {
                return Err(format_error(
                    path,
                    format!("line {}: {field:?} is not a number", i + 1),
                ))
            }
        }
    }
    if out.is_empty() {
        return Err(format_error(path, "no values"));
    }
    Ok(out)
}

fn read_npy_file(path: &Path) -> Result<Array, ExportError> {
    parse_npy(&read_all(path)?).map_err(|m| format_error(path, m))
}

/// Reads an array: a `.npy` of any bool, integer or float dtype (`|b1`, `i1`-`i8`, `u1`-`u8`,
/// `f4`, `f8`; little- or big-endian), of any shape, in C or Fortran order (values returned in C
/// order); or a text file (`.csv`, `.txt`, ...) with one value per line, read as a 1-D `float64`
/// array (blank lines and `#` comments skipped; the first line that is not blank or a comment
/// may be a header, e.g. `saliency`). A file is read as `.npy` if it starts with the NumPy magic
/// string or its name ends in `.npy`.
///
/// Errors name the file, and for text the line.
pub fn read_array(path: &Path) -> Result<Array, ExportError> {
    let bytes = read_all(path)?;
    if is_npy(path, &bytes) {
        return parse_npy(&bytes).map_err(|m| format_error(path, m));
    }
    let values = parse_text::<f64>(path, &bytes)?;
    Ok(Array {
        shape: vec![values.len()],
        descr: "<f8".into(),
        values: Values::Float(values),
    })
}

/// Reads a 1-D float `.npy` (`float32`; `float64` is converted).
pub fn read_npy_f32(path: &Path) -> Result<Vec<f32>, ExportError> {
    read_npy_file(path)?
        .into_f32()
        .map_err(|m| format_error(path, m))
}

/// Reads a 1-D integer `.npy` as `u32` (`uint32`; every other integer dtype is converted when
/// its values are in range).
pub fn read_npy_u32(path: &Path) -> Result<Vec<u32>, ExportError> {
    read_npy_file(path)?
        .into_u32()
        .map_err(|m| format_error(path, m))
}

/// Reads every array of a `.npz` written by [`write_npz`] (or `numpy.savez`) as `u32`.
pub fn read_npz_u32(path: &Path) -> Result<Vec<(String, Vec<u32>)>, ExportError> {
    read_npz_arrays(path)?
        .into_iter()
        .map(|(name, a)| {
            a.into_u32()
                .map(|v| (name.clone(), v))
                .map_err(|m| format_error(path, format!("array {name}: {m}")))
        })
        .collect()
}

/// Reads every array of a `.npz` (uncompressed, as [`write_npz`] and `numpy.savez` write it),
/// each as [`read_array`] reads a `.npy`, named without the `.npy` suffix, in file order.
pub fn read_npz_arrays(path: &Path) -> Result<Vec<(String, Array)>, ExportError> {
    let bytes = read_all(path)?;
    let zerr = |e: zip::result::ZipError| format_error(path, e.to_string());
    let mut zip = zip::ZipArchive::new(std::io::Cursor::new(bytes)).map_err(zerr)?;
    let mut out = Vec::new();
    for i in 0..zip.len() {
        let mut entry = zip.by_index(i).map_err(zerr)?;
        let name = entry.name().trim_end_matches(".npy").to_string();
        let mut data = Vec::new();
        entry
            .read_to_end(&mut data)
            .map_err(ExportError::io(path))?;
        let array =
            parse_npy(&data).map_err(|m| format_error(path, format!("array {name}: {m}")))?;
        out.push((name, array));
    }
    Ok(out)
}

/// Reads a 1-D numeric array as `f32`: a `.npy` of any numeric dtype (float as
/// [`read_npy_f32`] does; integers such as `face_hits.npy` and bools converted), or a text file
/// of one value per line as [`read_array`] does. Errors name the file and, for text, the line.
pub fn read_values(path: &Path) -> Result<Vec<f32>, ExportError> {
    let bytes = read_all(path)?;
    if is_npy(path, &bytes) {
        return parse_npy(&bytes)
            .and_then(|a| {
                a.expect_1d()?;
                Ok(match a.values {
                    Values::Int(v) => v.into_iter().map(|x| x as f32).collect(),
                    Values::Bool(v) => v.into_iter().map(|x| f32::from(u8::from(x))).collect(),
                    Values::Float(v) => v.into_iter().map(|x| x as f32).collect(),
                })
            })
            .map_err(|m| format_error(path, m));
    }
    // Parsed as f32 directly: the nearest f32 to each decimal, never rounded twice.
    parse_text::<f32>(path, &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A `.npy` as `numpy.save` writes it (version 1.0, header padded to 64 bytes).
    fn npy(descr: &str, shape: &str, fortran: bool, data: &[u8]) -> Vec<u8> {
        npy_with_descr(&format!("'{descr}'"), shape, fortran, data)
    }

    /// The same with the header's `descr` value as written (a structured dtype is a list).
    fn npy_with_descr(descr: &str, shape: &str, fortran: bool, data: &[u8]) -> Vec<u8> {
        let mut h = format!(
            "{{'descr': {descr}, 'fortran_order': {}, 'shape': {shape}, }}",
            if fortran { "True" } else { "False" }
        );
        while (10 + h.len() + 1) % 64 != 0 {
            h.push(' ');
        }
        h.push('\n');
        let mut b = b"\x93NUMPY\x01\x00".to_vec();
        b.extend_from_slice(&(h.len() as u16).to_le_bytes());
        b.extend_from_slice(h.as_bytes());
        b.extend_from_slice(data);
        b
    }

    fn f32_bytes(v: &[f32]) -> Vec<u8> {
        v.iter().flat_map(|x| x.to_le_bytes()).collect()
    }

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
        write_npy(&p, &[0.25f64, 3.0]).unwrap();
        assert_eq!(read_npy_f32(&p).unwrap(), vec![0.25, 3.0]);
        write_npy(&p, &[7i64, 8]).unwrap();
        assert_eq!(read_npy_u32(&p).unwrap(), vec![7, 8]);
        let e = read_npy_f32(&p).unwrap_err().to_string();
        assert!(e.contains("h.npy") && e.contains("got dtype <i8"), "{e}");
        write_npy(&p, &[-1i64]).unwrap();
        let e = read_npy_u32(&p).unwrap_err().to_string();
        assert!(
            e.contains("h.npy") && e.contains("outside the range of uint32"),
            "{e}"
        );
        write_npy(&p, &[1.0f32]).unwrap();
        let e = read_npy_u32(&p).unwrap_err().to_string();
        assert!(
            e.contains("expected an integer array, got dtype <f4"),
            "{e}"
        );
        std::fs::write(&p, b"garbage").unwrap();
        let e = read_npy_f32(&p).unwrap_err().to_string();
        assert!(
            e.contains("h.npy") && e.contains("not a readable .npy"),
            "{e}"
        );
        std::fs::write(&p, npy("<f4", "(2, 3)", false, &[0; 24])).unwrap();
        let e = read_npy_f32(&p).unwrap_err().to_string();
        assert!(e.contains("expected a 1-D array, got shape [2, 3]"), "{e}");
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
        write_npz(&p, &[("P03".to_string(), &[0.5f32][..])]).unwrap();
        let e = read_npz_u32(&p).unwrap_err().to_string();
        assert!(e.contains("s.npz") && e.contains("array P03"), "{e}");
    }

    #[test]
    fn array_of_every_dtype() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.npy");
        let check = |descr: &str, want: Values| {
            let a = read_array(&p).unwrap();
            assert_eq!(a.descr, descr);
            assert_eq!(a.shape, vec![want.len()]);
            assert_eq!(a.one_d(&p, "map").unwrap(), want.len());
            assert_eq!(a.values, want);
        };
        write_npy(&p, &[true, false, true]).unwrap();
        check("|b1", Values::Bool(vec![true, false, true]));
        write_npy(&p, &[-3i32, 7, i32::MIN]).unwrap();
        check("<i4", Values::Int(vec![-3, 7, i32::MIN as i64]));
        write_npy(&p, &[i64::MIN, -1, i64::MAX]).unwrap();
        check("<i8", Values::Int(vec![i64::MIN, -1, i64::MAX]));
        write_npy(&p, &[0u32, u32::MAX]).unwrap();
        check("<u4", Values::Int(vec![0, u32::MAX as i64]));
        write_npy(&p, &[0.1f32, -2.5, f32::NAN]).unwrap();
        let a = read_array(&p).unwrap();
        assert_eq!(a.descr, "<f4");
        let Values::Float(v) = a.values else {
            panic!("float32 reads as Float")
        };
        assert_eq!(v[..2], [f64::from(0.1f32), -2.5]);
        assert!(v[2].is_nan());
        write_npy(&p, &[0.1f64, 1e300]).unwrap();
        check("<f8", Values::Float(vec![0.1, 1e300]));
        // Narrow integers, as NumPy writes them.
        std::fs::write(&p, npy("|u1", "(2,)", false, &[0, 255])).unwrap();
        check("|u1", Values::Int(vec![0, 255]));
        std::fs::write(&p, npy("<i2", "(1,)", false, &[0xfe, 0xff])).unwrap();
        check("<i2", Values::Int(vec![-2]));
        // Big-endian (`a.astype('>f8')`) is read too.
        let be: Vec<u8> = [1.5f64, -4.0]
            .iter()
            .flat_map(|x| x.to_be_bytes())
            .collect();
        std::fs::write(&p, npy(">f8", "(2,)", false, &be)).unwrap();
        check(">f8", Values::Float(vec![1.5, -4.0]));
        std::fs::write(&p, npy(">i4", "(1,)", false, &(-9i32).to_be_bytes())).unwrap();
        check(">i4", Values::Int(vec![-9]));
        // A 0-d array has one value.
        std::fs::write(&p, npy("<f4", "()", false, &f32_bytes(&[2.0]))).unwrap();
        let a = read_array(&p).unwrap();
        assert!(a.one_d(&p, "map").is_err());
        assert_eq!((a.shape.len(), a.values), (0, Values::Float(vec![2.0])));
        // Values::into_f64 widens everything.
        assert_eq!(Values::Bool(vec![true, false]).into_f64(), vec![1.0, 0.0]);
        assert_eq!(Values::Int(vec![-2, 3]).into_f64(), vec![-2.0, 3.0]);
    }

    #[test]
    fn two_d_in_c_and_fortran_order() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("points.npy");
        // A (4, 3) array: row i is (i, 10 + i, 20 + i).
        let rows: Vec<[f32; 3]> = (0..4)
            .map(|i| [i as f32, 10.0 + i as f32, 20.0 + i as f32])
            .collect();
        let c_order: Vec<f32> = rows.iter().flatten().copied().collect();
        let want = Values::Float(c_order.iter().map(|&x| f64::from(x)).collect());
        std::fs::write(&p, npy("<f4", "(4, 3)", false, &f32_bytes(&c_order))).unwrap();
        let a = read_array(&p).unwrap();
        assert_eq!(a.shape, vec![4, 3]);
        assert_eq!(a.values, want);
        let e = a.one_d(&p, "negatives").unwrap_err().to_string();
        assert!(
            e.contains("points.npy")
                && e.contains("negatives must be a 1-D array, got shape [4, 3]"),
            "{e}"
        );
        // np.asfortranarray: the file holds the columns one after the other.
        let columns: Vec<f32> = (0..3)
            .flat_map(|j| rows.iter().map(move |r| r[j]))
            .collect();
        std::fs::write(&p, npy("<f4", "(4, 3)", true, &f32_bytes(&columns))).unwrap();
        let a = read_array(&p).unwrap();
        assert_eq!(a.shape, vec![4, 3]);
        assert_eq!(a.values, want);
        // float64 in Fortran order, and 3-D: element (i, j, k) = 100 i + 10 j + k.
        let (n0, n1, n2) = (2usize, 3usize, 2usize);
        let mut stored = Vec::new();
        for k in 0..n2 {
            for j in 0..n1 {
                for i in 0..n0 {
                    stored.extend_from_slice(&((100 * i + 10 * j + k) as f64).to_le_bytes());
                }
            }
        }
        std::fs::write(&p, npy("<f8", "(2, 3, 2)", true, &stored)).unwrap();
        let a = read_array(&p).unwrap();
        let mut c = Vec::new();
        for i in 0..n0 {
            for j in 0..n1 {
                for k in 0..n2 {
                    c.push((100 * i + 10 * j + k) as f64);
                }
            }
        }
        assert_eq!((a.shape, a.values), (vec![2, 3, 2], Values::Float(c)));
    }

    #[test]
    fn unsupported_truncated_and_damaged_files_are_errors_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("bad.npy");
        let err = |bytes: &[u8]| {
            std::fs::write(&p, bytes).unwrap();
            let e = read_array(&p).unwrap_err().to_string();
            assert!(e.contains("bad.npy"), "{e}");
            e
        };
        for descr in ["<c16", "<f2", "<U3", "|O", "<M8[s]", "|S4"] {
            let e = err(&npy(descr, "(1,)", false, &[0; 16]));
            assert!(
                e.contains(&format!(
                    "not a readable .npy array: unsupported dtype {descr}"
                )),
                "{e}"
            );
        }
        let e = err(&npy_with_descr("[('a', '<f4')]", "(1,)", false, &[0; 4]));
        assert!(e.contains("unsupported dtype"), "{e}");
        // Data cut short, or with bytes left over.
        let e = err(&npy("<f4", "(4,)", false, &f32_bytes(&[1.0, 2.0, 3.0])));
        assert!(
            e.contains("12 data bytes for shape [4] of <f4, expected 16 (truncated)"),
            "{e}"
        );
        let e = err(&npy("<f4", "(2,)", false, &f32_bytes(&[1.0, 2.0, 3.0])));
        assert!(e.contains("expected 8"), "{e}");
        // Cut inside the header; no magic string; a shape whose size overflows.
        let whole = npy("<f4", "(1,)", false, &f32_bytes(&[1.0]));
        for cut in [7, 9, 30] {
            let e = err(&whole[..cut]);
            assert!(
                e.contains("not a readable .npy array: truncated header"),
                "{e}"
            );
        }
        let e = err(b"definitely not numpy");
        assert!(e.contains("not a readable .npy array"), "{e}");
        let e = err(&npy("<f8", "(2147483648, 2147483648)", false, &[]));
        assert!(e.contains("too large"), "{e}");
        // A bool byte other than 0 or 1.
        let e = err(&npy("|b1", "(1,)", false, &[2]));
        assert!(e.contains("bool"), "{e}");
        // uint64 beyond int64.
        let e = err(&npy("<u8", "(1,)", false, &u64::MAX.to_le_bytes()));
        assert!(e.contains("outside the range of int64"), "{e}");
        // Missing file: an I/O error naming it.
        let missing = dir.path().join("missing.npy");
        let e = read_array(&missing).unwrap_err();
        assert!(matches!(e, ExportError::Io { .. }));
        assert!(e.to_string().contains("missing.npy"), "{e}");
    }

    #[test]
    fn text_files_read_as_1d_float() {
        let dir = tempfile::tempdir().unwrap();
        let csv = dir.path().join("saliency_per_face.csv");
        std::fs::write(
            &csv,
            "\u{feff}# per-face ground truth\nsaliency\n0.25\n\n1e-3 # a note\r\n-2\nnan\n",
        )
        .unwrap();
        let a = read_array(&csv).unwrap();
        assert_eq!(a.shape, vec![4]);
        assert_eq!(a.descr, "<f8");
        let Values::Float(v) = &a.values else {
            panic!("text reads as Float")
        };
        assert_eq!(v[..3], [0.25, 0.001, -2.0]);
        assert!(v[3].is_nan());
        assert_eq!(a.one_d(&csv, "truth").unwrap(), 4);
        // read_values gives the same values as f32, each the nearest f32 to its decimal.
        let txt = dir.path().join("v.txt");
        std::fs::write(&txt, "0.1\n0.2\n").unwrap();
        assert_eq!(read_values(&txt).unwrap(), vec![0.1f32, 0.2]);
        assert_eq!(
            read_array(&txt).unwrap().values,
            Values::Float(vec![0.1, 0.2])
        );
        // A .npy under any name is read as .npy.
        let odd = dir.path().join("map.data");
        write_npy(&odd, &[3u32]).unwrap();
        assert_eq!(read_array(&odd).unwrap().values, Values::Int(vec![3]));
        // Errors name the file and the line.
        std::fs::write(&csv, "saliency\n0.25\nx\n").unwrap();
        let e = read_array(&csv).unwrap_err().to_string();
        assert!(
            e.contains("saliency_per_face.csv") && e.contains("line 3: \"x\" is not a number"),
            "{e}"
        );
        std::fs::write(&csv, "0.25,0.5\n1,2\n").unwrap();
        let e = read_array(&csv).unwrap_err().to_string();
        assert!(e.contains("line 2"), "{e}");
        std::fs::write(&csv, "# nothing\n\n").unwrap();
        let e = read_array(&csv).unwrap_err().to_string();
        assert!(e.contains("no values"), "{e}");
        std::fs::write(&csv, [0xff, 0xfe, 0x00, 0x01]).unwrap();
        let e = read_array(&csv).unwrap_err().to_string();
        assert!(
            e.contains("saliency_per_face.csv") && e.contains("not UTF-8"),
            "{e}"
        );
    }

    #[test]
    fn values_from_npy_or_text() {
        let dir = tempfile::tempdir().unwrap();
        let npy = dir.path().join("v.npy");
        write_npy(&npy, &[1.5f32, 2.0]).unwrap();
        assert_eq!(read_values(&npy).unwrap(), vec![1.5, 2.0]);
        // Integer counts (raw hits) as they are.
        write_npy(&npy, &[0u32, 7, 1 << 20]).unwrap();
        assert_eq!(read_values(&npy).unwrap(), vec![0.0, 7.0, 1048576.0]);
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
