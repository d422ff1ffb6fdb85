//! A delimited log read row by row: `[table]`'s delimiter (detected when absent), decimal mark,
//! comment character and header line. Rows are streamed, so memory follows the samples kept,
//! not the file's columns.

use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};

use super::spec::TableSpec;
use crate::GazeError;

/// The delimiters tried, in order of preference on ties.
pub const DELIMITERS: [u8; 4] = [b',', b';', b'\t', b'|'];

/// The printable name of a delimiter.
pub fn delimiter_name(d: u8) -> &'static str {
    match d {
        b',' => ",",
        b';' => ";",
        b'\t' => "\\t",
        b'|' => "|",
        _ => "?",
    }
}

/// The delimiter of a header line: the candidate that splits it into the most fields
/// (outside double quotes).
pub fn detect_delimiter(header: &[u8]) -> Option<u8> {
    let mut counts = [0usize; 4];
    let mut quoted = false;
    for &b in header {
        if b == b'"' {
            quoted = !quoted;
        } else if !quoted {
            if let Some(i) = DELIMITERS.iter().position(|&d| d == b) {
                counts[i] += 1;
            }
        }
    }
    let (i, &n) = counts
        .iter()
        .enumerate()
        .max_by_key(|&(i, &n)| (n, std::cmp::Reverse(i)))?;
    (n > 0).then_some(DELIMITERS[i])
}

/// A single character of `[table]`, or an error naming the key.
fn one_char(key: &str, value: &str) -> Result<u8, String> {
    let v = if value == "\\t" || value.eq_ignore_ascii_case("tab") {
        "\t"
    } else {
        value
    };
    match v.as_bytes() {
        [b] if b.is_ascii() => Ok(*b),
        _ => Err(format!(
            "[table] {key} = {value:?} must be one ASCII character"
        )),
    }
}

/// The resolved `[table]`.
#[derive(Debug, Clone)]
pub struct Layout {
    pub delimiter: u8,
    pub decimal_comma: bool,
    pub comment: Option<u8>,
    /// Lines above the header (`header_row - 1`).
    pub skip: u64,
    /// Whether the delimiter was detected rather than given.
    pub detected: bool,
}

/// An open log: its header (trimmed; a trailing empty field dropped) and a row stream.
pub struct LogReader {
    pub path: PathBuf,
    pub layout: Layout,
    pub headers: Vec<String>,
    /// 1-based line of the header in the file.
    pub header_line: u64,
    rdr: csv::Reader<Box<dyn Read + Send>>,
    record: csv::ByteRecord,
}

impl LogReader {
    /// Opens `path` with `spec`; errors are `Err(message)` for the caller to locate in the
    /// profile (`[table]` keys) or `GazeError` for the log itself.
    pub fn open(path: &Path, spec: &TableSpec) -> Result<LogReader, GazeError> {
        let io = |source| GazeError::Io {
            path: path.to_path_buf(),
            source,
        };
        let file = std::fs::File::open(path).map_err(io)?;
        LogReader::from_reader(Box::new(file), path, spec)
    }

    /// Reads from any reader; `path` names the log in errors.
    pub fn from_reader(
        reader: Box<dyn Read + Send>,
        path: &Path,
        spec: &TableSpec,
    ) -> Result<LogReader, GazeError> {
        let err = |line: u64, message: String| GazeError::Csv {
            path: path.to_path_buf(),
            line,
            message,
        };
        let mut buf = BufReader::with_capacity(1 << 20, reader);
        let header_row = spec.header_row.unwrap_or(1);
        if header_row == 0 {
            return Err(err(0, "[table] header_row counts lines from 1".into()));
        }
        let comment = spec
            .comment
            .as_deref()
            .map(|c| one_char("comment", c))
            .transpose()
            .map_err(|m| err(0, m))?;
        // === Skip the preamble, then the comment lines above the header
        let mut line = Vec::new();
        let mut line_no = 0u64;
        loop {
            line.clear();
            let n = buf
                .read_until(b'\n', &mut line)
                .map_err(|source| GazeError::Io {
                    path: path.to_path_buf(),
                    source,
                })?;
            if n == 0 {
                return Err(err(
                    line_no,
                    format!("the log ends before its header (line {header_row})"),
                ));
            }
            line_no += 1;
            let is_comment = comment.is_some_and(|c| line.first() == Some(&c));
            if line_no >= header_row && !is_comment {
                break;
            }
        }
        // A UTF-8 byte-order mark is not part of the first column's name.
        if line.starts_with(&[0xEF, 0xBB, 0xBF]) {
            line.drain(..3);
        }
        let (delimiter, detected) = match spec.delimiter.as_deref() {
            Some(d) => (one_char("delimiter", d).map_err(|m| err(0, m))?, false),
            None => (
                detect_delimiter(&line).ok_or_else(|| {
                    err(
                        line_no,
                        "cannot detect the delimiter: the header holds none of `,` `;` TAB `|`; set [table] delimiter".into(),
                    )
                })?,
                true,
            ),
        };
        let decimal_comma = match spec.decimal.as_deref() {
            None | Some(".") => false,
            Some(",") => true,
            Some(other) => {
                return Err(err(
                    0,
                    format!("[table] decimal = {other:?} must be \".\" or \",\""),
                ))
            }
        };
        if decimal_comma && delimiter == b',' {
            return Err(err(
                0,
                "[table] decimal = \",\" needs a delimiter other than `,`".into(),
            ));
        }
        let header_text = line.clone();
        let rest: Box<dyn Read + Send> = Box::new(std::io::Cursor::new(header_text).chain(buf));
        let mut rdr = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .delimiter(delimiter)
            .buffer_capacity(1 << 20)
            .from_reader(rest);
        let mut record = csv::ByteRecord::new();
        let csv_err = |e: csv::Error| {
            err(
                e.position().map_or(line_no, |p| p.line() + line_no - 1),
                e.to_string(),
            )
        };
        rdr.read_byte_record(&mut record).map_err(csv_err)?;
        let mut headers: Vec<String> = record
            .iter()
            .map(|f| String::from_utf8_lossy(f).trim().to_string())
            .collect();
        // A trailing delimiter is not a column.
        while headers.last().is_some_and(String::is_empty) {
            headers.pop();
        }
        Ok(LogReader {
            path: path.to_path_buf(),
            layout: Layout {
                delimiter,
                decimal_comma,
                comment,
                skip: line_no - 1,
                detected,
            },
            headers,
            header_line: line_no,
            rdr,
            record,
        })
    }

    /// The index of a column by its exact (trimmed) name.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.headers.iter().position(|h| h == name)
    }

    /// The next row and its 1-based line in the file; `None` at the end.
    pub fn next_row(&mut self) -> Result<Option<(&csv::ByteRecord, u64)>, GazeError> {
        let skip = self.layout.skip;
        loop {
            match self.rdr.read_byte_record(&mut self.record) {
                Ok(false) => return Ok(None),
                // Comment lines are skipped here, not by the CSV reader, so that line numbers
                // keep counting them.
                Ok(true)
                    if self.layout.comment.is_some()
                        && self.record.get(0).and_then(|f| f.first()).copied()
                            == self.layout.comment =>
                {
                    continue
                }
                Ok(true) => {
                    let line = self.record.position().map_or(0, |p| p.line()) + skip;
                    return Ok(Some((&self.record, line)));
                }
                Err(e) => {
                    return Err(GazeError::Csv {
                        path: self.path.clone(),
                        line: e.position().map_or(0, |p| p.line()) + skip,
                        message: e.to_string(),
                    })
                }
            }
        }
    }
}

/// A field as a number: `None` for text that is not one; empty is NaN (loggers leave invalid
/// fields empty); `NaN` and `inf` are accepted; a decimal comma is read as a point.
pub fn parse_number(field: &[u8], decimal_comma: bool) -> Option<f64> {
    let s = std::str::from_utf8(field).ok()?.trim();
    if s.is_empty() {
        return Some(f64::NAN);
    }
    if decimal_comma && s.contains(',') {
        return s.replace(',', ".").parse().ok();
    }
    s.parse().ok()
}

/// A packed vector field `"x,y,z"`, `(x, y, z)` or `[x y z]`: exactly `n` numbers (`,` `;` or
/// space separated). An empty field is all NaN.
pub fn parse_packed(field: &[u8], n: usize, out: &mut [f64; 4]) -> bool {
    std::str::from_utf8(field).is_ok_and(|s| parse_parts(s, &[',', ';'], &mut out[..n]))
}

/// The numbers of a printed vector, `(x, y, z)`, `[x y z]` or bare, split on `separators` and
/// whitespace: exactly `out.len()` of them. An empty field is all NaN.
pub(crate) fn parse_parts(field: &str, separators: &[char], out: &mut [f64]) -> bool {
    let inner = field
        .trim()
        .trim_start_matches(['(', '['])
        .trim_end_matches([')', ']'])
        .trim();
    if inner.is_empty() {
        out.fill(f64::NAN);
        return true;
    }
    let mut parts = inner
        .split(|c: char| separators.contains(&c) || c.is_whitespace())
        .filter(|p| !p.is_empty());
    for o in out.iter_mut() {
        match parts.next().and_then(|p| p.parse::<f64>().ok()) {
            Some(v) => *o = v,
            None => return false,
        }
    }
    parts.next().is_none()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn open(text: &str, spec: &TableSpec) -> LogReader {
        let data: Box<dyn Read + Send> = Box::new(std::io::Cursor::new(text.as_bytes().to_vec()));
        LogReader::from_reader(data, Path::new("log.csv"), spec).unwrap()
    }

    #[test]
    fn delimiters_are_detected_outside_quotes() {
        assert_eq!(detect_delimiter(b"a;b;c"), Some(b';'));
        assert_eq!(detect_delimiter(b"a\tb\tc,d"), Some(b'\t'));
        assert_eq!(detect_delimiter(b"\"(x, y, z)\";t"), Some(b';'));
        assert_eq!(detect_delimiter(b"a|b"), Some(b'|'));
        assert_eq!(detect_delimiter(b"abc"), None);
    }

    #[test]
    fn preamble_comments_trailing_delimiters_and_line_numbers() {
        let spec = TableSpec {
            comment: Some("#".into()),
            header_row: Some(2),
            ..TableSpec::default()
        };
        let mut r = open("preamble\n# note\n t ; x ;\n1;2;\n# skipped\n3\n", &spec);
        assert_eq!(r.headers, ["t", "x"]);
        assert_eq!(r.layout.delimiter, b';');
        assert_eq!(r.header_line, 3);
        let (row, line) = r.next_row().unwrap().unwrap();
        assert_eq!((row.get(1), line), (Some(&b"2"[..]), 4));
        let (row, line) = r.next_row().unwrap().unwrap();
        assert_eq!((row.len(), line), (1, 6));
        assert!(r.next_row().unwrap().is_none());
    }

    #[test]
    fn numbers_with_either_decimal_mark() {
        assert_eq!(parse_number(b" 1.5 ", false), Some(1.5));
        assert_eq!(parse_number(b"1,5", true), Some(1.5));
        assert!(parse_number(b"", false).unwrap().is_nan());
        assert!(parse_number(b"NaN", false).unwrap().is_nan());
        assert_eq!(parse_number(b"abc", false), None);
        let mut v = [0.0; 4];
        assert!(parse_packed(b"(1, -2.5, 3e-3)", 3, &mut v));
        assert_eq!(&v[..3], &[1.0, -2.5, 3e-3]);
        assert!(parse_packed(b"1,2,3,4", 4, &mut v));
        assert!(!parse_packed(b"1,2", 3, &mut v));
        assert!(parse_packed(b"", 3, &mut v) && v[0].is_nan());
    }

    #[test]
    fn a_log_without_a_header_is_an_error() {
        let data: Box<dyn Read + Send> = Box::new(std::io::Cursor::new(b"".to_vec()));
        let e = LogReader::from_reader(data, Path::new("empty.csv"), &TableSpec::default())
            .err()
            .unwrap();
        assert!(e.to_string().contains("before its header"), "{e}");
    }
}
