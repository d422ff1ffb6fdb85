//! The training export `<item>.npz` (uncompressed, as `numpy.savez` writes): arrays of several
//! dtypes and shapes, which `meshgaze_export::write_npz` (1-D, one dtype) does not cover.

use std::io::Write;

use npyz::WriterBuilder;
use std::path::Path;

use meshgaze_export::{write_atomic, ExportError};

/// One named array of the export, C order.
pub enum Entry<'a> {
    F32(&'a [f32], Vec<u64>),
    U32(&'a [u32], Vec<u64>),
}

fn npy<T: npyz::AutoSerialize + Copy>(data: &[T], shape: &[u64]) -> std::io::Result<Vec<u8>> {
    let mut buf = Vec::with_capacity(128 + std::mem::size_of_val(data));
    {
        let mut w = npyz::WriteOptions::new()
            .default_dtype()
            .shape(shape)
            .writer(&mut buf)
            .begin_nd()?;
        w.extend(data.iter().copied())?;
        w.finish()?;
    }
    Ok(buf)
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> ExportError + '_ {
    move |source| ExportError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Writes `entries` into `path` atomically: `np.load(path)[name]`.
pub fn write(path: &Path, entries: &[(String, Entry)]) -> Result<(), ExportError> {
    let zerr = |e: zip::result::ZipError| ExportError::Format {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let mut zip = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    let options = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Stored)
        .large_file(true);
    for (name, entry) in entries {
        let bytes = match entry {
            Entry::F32(d, s) => npy(d, s),
            Entry::U32(d, s) => npy(d, s),
        }
        .map_err(io(path))?;
        zip.start_file(format!("{name}.npy"), options)
            .map_err(zerr)?;
        zip.write_all(&bytes).map_err(io(path))?;
    }
    let bytes = zip.finish().map_err(zerr)?.into_inner();
    write_atomic(path, &bytes)
}
