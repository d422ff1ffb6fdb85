//! NumPy in and out. Inputs are read through read-only views of C-contiguous arrays (no copy
//! when the dtype is the one the library uses); any other dtype, shape, a non-contiguous array
//! or a non-finite value is an [`InputError`](crate::errors::InputError) naming the argument.
//! Outputs move the library's `Vec`s into NumPy without copying.

use numpy::ndarray::Array2;
use numpy::{
    Element, IntoPyArray, PyArray1, PyArray2, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn,
    PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::prelude::*;

use crate::errors::input;

/// `value` as a NumPy array, or an error naming `what`.
fn untyped<'a, 'py>(
    value: &'a Bound<'py, PyAny>,
    what: &str,
) -> PyResult<&'a Bound<'py, PyUntypedArray>> {
    value.cast::<PyUntypedArray>().map_err(|_| {
        input(format!(
            "{what} must be a NumPy array, got {}",
            value
                .get_type()
                .name()
                .map_or_else(|_| "?".to_string(), |n| n.to_string())
        ))
    })
}

/// The array's dtype name, for messages.
fn dtype_name(a: &Bound<'_, PyUntypedArray>) -> String {
    a.dtype().to_string()
}

/// Checks rank, trailing dimension (`cols`, for 2-D) and contiguity; returns the row count.
fn check_shape(a: &Bound<'_, PyUntypedArray>, what: &str, cols: Option<usize>) -> PyResult<usize> {
    let shape = a.shape();
    match cols {
        None if shape.len() != 1 => {
            return Err(input(format!("{what} must be 1-D, got shape {shape:?}")))
        }
        Some(c) if shape.len() != 2 || shape[1] != c => {
            return Err(input(format!(
                "{what} must have shape (n, {c}), got shape {shape:?}"
            )))
        }
        _ => {}
    }
    if !a.is_c_contiguous() {
        return Err(input(format!(
            "{what} is not C-contiguous: pass numpy.ascontiguousarray({what})"
        )));
    }
    Ok(shape[0])
}

/// A contiguous array of element type `T` as a slice, copied into a `Vec` (the values must
/// outlive the GIL for the heavy calls).
fn typed<T: Element + Copy>(a: &Bound<'_, PyUntypedArray>) -> Option<Vec<T>> {
    let t = a.cast::<PyArrayDyn<T>>().ok()?;
    let view: PyReadonlyArrayDyn<'_, T> = t.try_readonly().ok()?;
    view.as_slice().ok().map(<[T]>::to_vec)
}

/// Tries each listed element type in turn, converting the values with `$conv` (one closure
/// for every listed dtype, so it casts the output type to itself too).
macro_rules! read_as {
    ($a:expr, $out:ty, [$($t:ty),*], $conv:expr) => {{
        let mut out: Option<Vec<$out>> = None;
        $(
            if out.is_none() {
                #[allow(clippy::unnecessary_cast)]
                {
                    out = typed::<$t>($a).map(|v| v.into_iter().map($conv).collect());
                }
            }
        )*
        out
    }};
}

/// A float array (float32 or float64) as `f64`, all values finite.
pub fn floats(value: &Bound<'_, PyAny>, what: &str, cols: Option<usize>) -> PyResult<Vec<f64>> {
    let a = untyped(value, what)?;
    check_shape(a, what, cols)?;
    let v = read_as!(a, f64, [f64, f32], f64::from).ok_or_else(|| {
        input(format!(
            "{what} must be float32 or float64, got dtype {}",
            dtype_name(a)
        ))
    })?;
    finite(&v, what, cols)?;
    Ok(v)
}

/// A float array as `f32` (vertex positions, maps), all values finite. float64 values are
/// rounded to the nearest float32, as the mesh readers do.
pub fn floats32(value: &Bound<'_, PyAny>, what: &str, cols: Option<usize>) -> PyResult<Vec<f32>> {
    let a = untyped(value, what)?;
    check_shape(a, what, cols)?;
    let v = read_as!(a, f32, [f32, f64], |x| x as f32).ok_or_else(|| {
        input(format!(
            "{what} must be float32 or float64, got dtype {}",
            dtype_name(a)
        ))
    })?;
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(not_finite(what, i, cols, v[i])),
        None => Ok(v),
    }
}

/// The error for a non-finite value at flat index `i`, naming its row and column in 2-D.
fn not_finite(what: &str, i: usize, cols: Option<usize>, value: impl std::fmt::Display) -> PyErr {
    let at = match cols {
        Some(c) => format!("row {}, column {}", i / c, i % c),
        None => format!("element {i}"),
    };
    input(format!("{what} must be finite, but {at} is {value}"))
}

fn finite(v: &[f64], what: &str, cols: Option<usize>) -> PyResult<()> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(not_finite(what, i, cols, v[i])),
        None => Ok(()),
    }
}

/// Non-negative integer indices (any integer dtype) as `u32`.
pub fn indices(value: &Bound<'_, PyAny>, what: &str, cols: Option<usize>) -> PyResult<Vec<u32>> {
    let a = untyped(value, what)?;
    check_shape(a, what, cols)?;
    let wide =
        read_as!(a, i128, [u32, i64, i32, u64, u16, u8, i16, i8], i128::from).ok_or_else(|| {
            input(format!(
                "{what} must be an integer array, got dtype {}",
                dtype_name(a)
            ))
        })?;
    wide.iter()
        .enumerate()
        .map(|(i, &x)| {
            u32::try_from(x).map_err(|_| {
                input(format!(
                    "{what} must hold indices in [0, 2^32), but element {i} is {x}"
                ))
            })
        })
        .collect()
}

/// Per-face hits or weights (any integer or float dtype) as `f64`, finite and `>= 0`, as
/// `meshgaze diffuse --hits` reads a `.npy`.
pub fn hits(value: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<f64>> {
    let a = untyped(value, what)?;
    check_shape(a, what, None)?;
    let v = read_as!(
        a,
        f64,
        [u32, f64, f32, i64, i32, u64, u16, u8, i16, i8],
        |x| x as f64
    )
    .ok_or_else(|| {
        input(format!(
            "{what} must be an integer or float array, got dtype {}",
            dtype_name(a)
        ))
    })?;
    match v.iter().position(|x| !(x.is_finite() && *x >= 0.0)) {
        Some(i) => Err(input(format!(
            "{what} must be finite and >= 0, but element {i} is {}",
            v[i]
        ))),
        None => Ok(v),
    }
}

/// A boolean mask (bool or any integer dtype, non-zero = true).
pub fn mask(value: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<bool>> {
    let a = untyped(value, what)?;
    check_shape(a, what, None)?;
    if let Some(v) = typed::<bool>(a) {
        return Ok(v);
    }
    Ok(indices(value, what, None)?
        .into_iter()
        .map(|x| x != 0)
        .collect())
}

/// A `Vec` moved into a 1-D array.
pub fn vec1<T: Element>(py: Python<'_>, v: Vec<T>) -> Py<PyArray1<T>> {
    v.into_pyarray(py).unbind()
}

/// Rows of `N` values moved into an `(n, N)` array.
pub fn rows<T: Element + Copy, const N: usize>(py: Python<'_>, v: Vec<[T; N]>) -> Py<PyArray2<T>> {
    let n = v.len();
    let flat: Vec<T> = v.into_iter().flatten().collect();
    // The shape always matches the length, so this cannot fail.
    match Array2::from_shape_vec((n, N), flat) {
        Ok(a) => a.into_pyarray(py).unbind(),
        Err(_) => unreachable!("(n, N) holds n * N values"),
    }
}

/// Marks an output array read-only: it mirrors Rust-side state that writing would not change.
pub fn frozen<'py, T: Element, D: numpy::ndarray::Dimension>(
    py: Python<'py>,
    a: &Py<numpy::PyArray<T, D>>,
) -> PyResult<()> {
    a.bind(py).getattr("flags")?.setattr("writeable", false)
}
