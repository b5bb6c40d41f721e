//! Array-likes in, numpy arrays out, in Rust.
//!
//! A C-contiguous float64 array is read in place (rust-numpy's read-only view, no copy);
//! a list or tuple of plain numbers is read directly; anything else (other dtypes,
//! non-contiguous views, nested lists) goes through `numpy.asarray` once. Finiteness is
//! checked in the same pass as the arithmetic, on the inputs and on the results (a finite
//! input whose result overflows is an error, never an infinity), and the first bad row is
//! named. Outputs are written straight into the buffer that becomes the numpy array.
//! Batches of at least [`PARALLEL_ROWS`] rows run on the worker threads with the
//! interpreter released.

use std::borrow::Cow;

use nalgebra::SVector;
use numpy::prelude::*;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayDyn, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArray};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyBool, PyBytes, PyFloat, PyInt, PyList, PySequence, PyString, PyTuple};
use rayon::prelude::*;

use crate::errors::{Error, Result};
use crate::pool::pool;

/// Batches at least this long run in parallel with the interpreter released.
pub const PARALLEL_ROWS: usize = 16_384;
/// Rows per parallel task.
const TASK_ROWS: usize = 8_192;

static NUMPY: PyOnceLock<Py<PyModule>> = PyOnceLock::new();

/// The numpy module.
fn numpy(py: Python<'_>) -> Result<&Bound<'_, PyModule>> {
    Ok(NUMPY.get_or_try_init(py, || py.import("numpy").map(Bound::unbind))?.bind(py))
}

/// A shape as Python prints it: `(3,)`, `(2, 4)`.
pub fn shape_str(shape: &[usize]) -> String {
    match shape {
        [one] => format!("({one},)"),
        _ => format!("({})", shape.iter().map(usize::to_string).collect::<Vec<_>>().join(", ")),
    }
}

/// `n` motor flags (bools or numpy bools, in any sequence or array); anything else is
/// `error` of a message naming `name`.
pub fn mask(obj: &Bound<'_, PyAny>, n: usize, name: &str, error: fn(String) -> Error) -> Result<Vec<bool>> {
    flags(obj, n, name, "the motor gives torque", error)
}

/// `n` flags (bools or numpy bools, in any sequence or array) whose True means `meaning`;
/// anything else is `error` of a message naming `name`.
pub fn flags(
    obj: &Bound<'_, PyAny>,
    n: usize,
    name: &str,
    meaning: &str,
    error: fn(String) -> Error,
) -> Result<Vec<bool>> {
    let bad = || {
        let type_name = obj.get_type().name().map_or_else(|_| "?".to_string(), |t| t.to_string());
        error(format!("{name}: expected {n} bools (True: {meaning}), got {type_name} {}", repr(obj)))
    };
    if obj.is_instance_of::<PyString>() || obj.is_instance_of::<PyBytes>() {
        return Err(bad());
    }
    let items: Vec<Bound<'_, PyAny>> =
        obj.try_iter().map_err(|_| bad())?.collect::<PyResult<_>>().map_err(|_| bad())?;
    let flags: Vec<bool> = items
        .iter()
        .map(|item| {
            let numpy_bool = item.get_type().name().is_ok_and(|t| t == "bool" || t == "bool_");
            if item.is_instance_of::<PyBool>() || numpy_bool { item.extract::<bool>().ok() } else { None }
        })
        .collect::<Option<_>>()
        .ok_or_else(bad)?;
    if flags.len() != n {
        return Err(error(format!("{name}: expected {n} flags, got {}", flags.len())));
    }
    Ok(flags)
}

/// A real number (int, float, numpy scalar, 0-d array); strings, bytes, bools and
/// everything else without `__float__` are rejected with a message naming `name`.
pub fn real(obj: &Bound<'_, PyAny>, name: &str) -> std::result::Result<f64, String> {
    if obj.is_exact_instance_of::<PyFloat>() || obj.is_exact_instance_of::<PyInt>() {
        return obj.extract::<f64>().map_err(|e| format!("{name}: {e}"));
    }
    let type_name = || obj.get_type().name().map_or_else(|_| "?".to_string(), |n| n.to_string());
    if obj.is_instance_of::<PyString>() || obj.is_instance_of::<PyBytes>() || obj.is_instance_of::<PyBool>() {
        return Err(format!("{name}: expected a real number, got {} {}", type_name(), repr(obj)));
    }
    obj.extract::<f64>().map_err(|_| format!("{name}: expected a real number, got {} {}", type_name(), repr(obj)))
}

/// A short repr for messages.
fn repr(obj: &Bound<'_, PyAny>) -> String {
    let r = obj.repr().map_or_else(|_| "?".to_string(), |r| r.to_string());
    if r.len() > 40 { format!("{}...", &r[..r.char_indices().nth(37).map_or(r.len(), |c| c.0)]) } else { r }
}

/// Where a batch's numbers live.
enum Holder<'py> {
    One(PyReadonlyArray1<'py, f64>),
    Many(PyReadonlyArray2<'py, f64>),
    Owned(Vec<f64>),
}

/// One sample `(width,)` or a batch `(k, width)` of float64, row-major.
pub struct Batch<'py> {
    holder: Holder<'py>,
    /// Number of rows.
    pub rows: usize,
    /// Whether the input was a single sample (the output drops the batch axis).
    pub single: bool,
}

impl Batch<'_> {
    /// The numbers, row-major (a copy only for a non-contiguous input).
    pub fn data(&self) -> Cow<'_, [f64]> {
        match &self.holder {
            // `as_slice` also accepts Fortran order, whose memory order is not the rows'.
            Holder::One(a) => match a.as_slice() {
                Ok(s) if a.is_c_contiguous() => Cow::Borrowed(s),
                _ => Cow::Owned(a.as_array().iter().copied().collect()),
            },
            Holder::Many(a) => match a.as_slice() {
                Ok(s) if a.is_c_contiguous() => Cow::Borrowed(s),
                _ => Cow::Owned(a.as_array().iter().copied().collect()),
            },
            Holder::Owned(v) => Cow::Borrowed(v),
        }
    }
}

fn borrow_error(name: &str, e: impl std::fmt::Display) -> Error {
    Error::Shape(format!("{name}: the array is being written elsewhere ({e})"))
}

fn shape_error(name: &str, width: usize, shape: &[usize]) -> Error {
    Error::Shape(format!("{name}: expected shape ({width},) or (k, {width}), got {}", shape_str(shape)))
}

/// Any array-like through `numpy.asarray`, real dtypes only, as float64.
fn through_numpy<'py>(obj: &Bound<'py, PyAny>, name: &str) -> Result<Bound<'py, PyArrayDyn<f64>>> {
    let py = obj.py();
    let np = numpy(py)?;
    let a = np
        .call_method1("asarray", (obj,))
        .map_err(|e| Error::Shape(format!("{name}: not an array of numbers ({e})")))?;
    let untyped = a.cast::<PyUntypedArray>().map_err(|_| Error::Shape(format!("{name}: not an array of numbers")))?;
    let dtype = untyped.dtype();
    if dtype.kind() == b'O' {
        // numpy before 1.24 makes ragged lists object arrays instead of raising.
        return Err(Error::Shape(format!("{name}: not an array of numbers (ragged nesting, or objects)")));
    }
    if !matches!(dtype.kind(), b'i' | b'u' | b'f') {
        let shown = dtype.str().map_or_else(|_| "?".to_string(), |s| s.to_string());
        return Err(Error::Shape(format!("{name}: expected real numbers, got dtype {shown}")));
    }
    let f = np.call_method1("ascontiguousarray", (a, np.getattr("float64")?))?;
    f.cast_into::<PyArrayDyn<f64>>().map_err(|e| Error::Internal(format!("{name}: {e}")))
}

/// A sample `(width,)` or batch `(k, width)` of real numbers.
pub fn batch<'py>(obj: &Bound<'py, PyAny>, width: usize, name: &str) -> Result<Batch<'py>> {
    if let Ok(a) = obj.cast::<PyArray1<f64>>() {
        let r = a.try_readonly().map_err(|e| borrow_error(name, e))?;
        if r.len() != width {
            return Err(shape_error(name, width, &[r.len()]));
        }
        return Ok(Batch { holder: Holder::One(r), rows: 1, single: true });
    }
    if let Ok(a) = obj.cast::<PyArray2<f64>>() {
        let r = a.try_readonly().map_err(|e| borrow_error(name, e))?;
        let shape = r.shape().to_vec();
        if shape[1] != width {
            return Err(shape_error(name, width, &shape));
        }
        return Ok(Batch { holder: Holder::Many(r), rows: shape[0], single: false });
    }
    if (obj.is_exact_instance_of::<PyList>() || obj.is_exact_instance_of::<PyTuple>())
        && let Ok(seq) = obj.cast::<PySequence>()
        && seq.len().is_ok_and(|l| l == width)
    {
        let mut v = Vec::with_capacity(width);
        for item in seq.try_iter()? {
            let item = item?;
            if !(item.is_exact_instance_of::<PyFloat>() || item.is_exact_instance_of::<PyInt>()) {
                break;
            }
            match item.extract::<f64>() {
                Ok(x) => v.push(x),
                Err(_) => break,
            }
        }
        if v.len() == width {
            return Ok(Batch { holder: Holder::Owned(v), rows: 1, single: true });
        }
    }
    let a = through_numpy(obj, name)?;
    let shape = a.shape().to_vec();
    match shape.as_slice() {
        [w] if *w == width => {
            let one = a.cast_into::<PyArray1<f64>>().map_err(|e| Error::Internal(e.to_string()))?;
            let r = one.try_readonly().map_err(|e| borrow_error(name, e))?;
            Ok(Batch { holder: Holder::One(r), rows: 1, single: true })
        }
        [k, w] if *w == width => {
            let many = a.cast_into::<PyArray2<f64>>().map_err(|e| Error::Internal(e.to_string()))?;
            let r = many.try_readonly().map_err(|e| borrow_error(name, e))?;
            Ok(Batch { holder: Holder::Many(r), rows: *k, single: false })
        }
        _ => Err(shape_error(name, width, &shape)),
    }
}

/// A number or a 1-D array of numbers (headings, times): the values, and whether it was one number.
pub fn scalars(obj: &Bound<'_, PyAny>, name: &str) -> Result<(Vec<f64>, bool)> {
    read_scalars(obj, name, false)
}

/// [`scalars`] where NaN marks a missing value (a gyro rate not measured); infinity is
/// still an error.
pub fn scalars_or_missing(obj: &Bound<'_, PyAny>, name: &str) -> Result<(Vec<f64>, bool)> {
    read_scalars(obj, name, true)
}

fn read_scalars(obj: &Bound<'_, PyAny>, name: &str, nan_missing: bool) -> Result<(Vec<f64>, bool)> {
    let what = if nan_missing { "infinity" } else { "NaN or infinity" };
    let bad = |x: f64| if nan_missing { x.is_infinite() } else { !x.is_finite() };
    let finite = |v: Vec<f64>, single: bool| -> Result<(Vec<f64>, bool)> {
        match v.iter().position(|x| bad(*x)) {
            None => Ok((v, single)),
            Some(_) if single => Err(Error::Shape(format!("{name}: contains {what}"))),
            Some(k) => Err(Error::Shape(format!("{name}: contains {what} (element {k})"))),
        }
    };
    if let Ok(x) = real(obj, name) {
        return finite(vec![x], true);
    }
    if obj.is_instance_of::<PyString>() || obj.is_instance_of::<PyBytes>() || obj.is_instance_of::<PyBool>() {
        return Err(Error::Shape(real(obj, name).err().unwrap_or_default()));
    }
    let a = through_numpy(obj, name)?;
    match a.shape() {
        [] => {
            let v: Vec<f64> = a.try_readonly().map_err(|e| borrow_error(name, e))?.as_array().iter().copied().collect();
            finite(v, true)
        }
        [_] => {
            let v: Vec<f64> = a.try_readonly().map_err(|e| borrow_error(name, e))?.as_array().iter().copied().collect();
            finite(v, false)
        }
        shape => Err(Error::Shape(format!("{name}: expected a number or shape (k,), got {}", shape_str(shape)))),
    }
}

/// A number broadcast to `n` values, or exactly `n` values.
pub fn vector(obj: &Bound<'_, PyAny>, n: usize, name: &str) -> Result<Vec<f64>> {
    let (v, single) = scalars(obj, name)?;
    match (single, v.len()) {
        (true, 1) => Ok(vec![v[0]; n]),
        (false, len) if len == n => Ok(v),
        (_, len) => Err(Error::Shape(format!("{name}: expected a number or shape ({n},), got shape ({len},)"))),
    }
}

/// An `(n, 2)` array of points.
pub fn points(obj: &Bound<'_, PyAny>, name: &str) -> Result<Vec<[f64; 2]>> {
    let a = through_numpy(obj, name)?;
    match a.shape() {
        [_, 2] => {
            let v: Vec<f64> = a.try_readonly().map_err(|e| borrow_error(name, e))?.as_array().iter().copied().collect();
            Ok(v.chunks_exact(2).map(|c| [c[0], c[1]]).collect())
        }
        shape => Err(Error::Shape(format!("{name}: expected shape (n, 2), got {}", shape_str(shape)))),
    }
}

/// Whether every number is finite.
#[inline]
fn all_finite(x: &[f64]) -> bool {
    x.iter().fold(true, |ok, v| ok & v.is_finite())
}

/// `f` on every row of `input` (`IN` wide) into `out` (`OUT` wide); false when some input
/// or output is not finite.
fn run_rows<const IN: usize, const OUT: usize>(
    input: &[f64],
    out: &mut [f64],
    f: &(impl Fn(&SVector<f64, IN>) -> SVector<f64, OUT> + Sync),
) -> bool {
    let mut ok = true;
    for (i, o) in input.chunks_exact(IN).zip(out.chunks_exact_mut(OUT)) {
        let v = SVector::<f64, IN>::from_column_slice(i);
        let r = f(&v);
        o.copy_from_slice(r.as_slice());
        ok &= all_finite(i) & all_finite(o);
    }
    ok
}

/// The error for the first row whose input or output is not finite.
fn first_bad_row<const IN: usize, const OUT: usize>(
    input: &[f64],
    out: &[f64],
    single: bool,
    name: &str,
    result: &str,
) -> Error {
    let rows = input.chunks_exact(IN).zip(out.chunks_exact(OUT)).enumerate();
    for (k, (i, o)) in rows {
        let at = if single { String::new() } else { format!(" (row {k})") };
        if !all_finite(i) {
            return Error::Shape(format!("{name}: contains NaN or infinity{at}"));
        }
        if !all_finite(o) {
            return Error::Overflow(format!("{name}: the {result} overflow float64{at} for the finite input {:?}", i));
        }
    }
    Error::Internal(format!("{name}: a non-finite value vanished"))
}

/// Maps every row of a sample or batch through `f` into a new numpy array: `(OUT,)` for a
/// sample, `(k, OUT)` for a batch. `result` names the output in overflow messages.
pub fn map_rows<'py, const IN: usize, const OUT: usize>(
    py: Python<'py>,
    input: &Batch<'py>,
    name: &str,
    result: &str,
    f: impl Fn(&SVector<f64, IN>) -> SVector<f64, OUT> + Sync,
) -> Result<Bound<'py, PyAny>> {
    let data = input.data();
    let data: &[f64] = &data;
    let k = input.rows;
    if input.single || k < PARALLEL_ROWS {
        let mut out = vec![0.0; k * OUT];
        if !run_rows::<IN, OUT>(data, &mut out, &f) {
            return Err(first_bad_row::<IN, OUT>(data, &out, input.single, name, result));
        }
        return Ok(if input.single {
            PyArray1::from_slice(py, &out).into_any()
        } else {
            let a =
                numpy::ndarray::Array2::from_shape_vec((k, OUT), out).map_err(|e| Error::Internal(e.to_string()))?;
            a.into_pyarray(py).into_any()
        });
    }
    // A large batch: written straight into a buffer of numpy's own (`numpy.empty`: numpy
    // asks the kernel for huge pages on large arrays, so the fresh memory costs few page
    // faults, and it is written once, not zeroed first), by the worker threads with the
    // interpreter released. Every element is overwritten below.
    let array = numpy(py)?
        .call_method1("empty", ((k, OUT),))?
        .cast_into::<PyArray2<f64>>()
        .map_err(|e| Error::Internal(e.to_string()))?;
    {
        let mut rw = array.try_readwrite().map_err(|e| Error::Internal(e.to_string()))?;
        let out = rw.as_slice_mut().map_err(|e| Error::Internal(e.to_string()))?;
        let workers = pool()?;
        let ok = py.detach(|| {
            workers.install(|| {
                out.par_chunks_mut(OUT * TASK_ROWS)
                    .zip(data.par_chunks(IN * TASK_ROWS))
                    .map(|(o, i)| run_rows::<IN, OUT>(i, o, &f))
                    .reduce(|| true, |a, b| a & b)
            })
        });
        if !ok {
            return Err(first_bad_row::<IN, OUT>(data, out, false, name, result));
        }
    }
    Ok(array.into_any())
}

/// A dense copy of a small matrix as a numpy array.
pub fn matrix<'py, const R: usize, const C: usize>(
    py: Python<'py>,
    m: &nalgebra::SMatrix<f64, R, C>,
) -> Bound<'py, PyArray2<f64>> {
    numpy::ndarray::Array2::from_shape_fn((R, C), |(r, c)| m[(r, c)]).into_pyarray(py)
}

/// Values (one per input of a `scalars` call) as a float or a 1-D array.
pub fn scalars_out<'py>(py: Python<'py>, values: Vec<f64>, single: bool) -> Result<Bound<'py, PyAny>> {
    if single {
        Ok(PyFloat::new(py, values.first().copied().unwrap_or(f64::NAN)).into_any())
    } else {
        Ok(values.into_pyarray(py).into_any())
    }
}

/// Floats as little-endian bytes (the records that pickling stores).
pub fn bytes_of_floats(v: &[f64]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// The floats of [`bytes_of_floats`] (a trailing partial float is dropped).
pub fn floats_of_bytes(b: &[u8]) -> Vec<f64> {
    b.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().unwrap_or([0; 8]))).collect()
}

/// A number for messages and reprs: four significant digits, no trailing zeros; beyond
/// 10^6 and below 10^-4 in exponent form (`1e308`, not 309 digits).
pub fn short(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    if !(1e-4..1e6).contains(&x.abs()) {
        let s = format!("{x:.3e}");
        let (mantissa, exponent) = s.split_once('e').unwrap_or((&s, "0"));
        return format!("{}e{exponent}", mantissa.trim_end_matches('0').trim_end_matches('.'));
    }
    let digits = (3 - x.abs().log10().floor() as i32).clamp(0, 12) as usize;
    let s = format!("{x:.digits$}");
    if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.').to_string() } else { s }
}
