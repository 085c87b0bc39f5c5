//! numpy arrays in and out: shapes checked with a `ValueError` that names the argument,
//! float64 only (numpy's own `TypeError` for another dtype). A contiguous input is read
//! as one slice and copied once into the library's own vectors and matrices (whose
//! buffers nalgebra owns); a vector or matrix result is handed to numpy with its buffer,
//! without a copy (a matrix as a Fortran-ordered array, nalgebra's column-major layout).

use nnddp::nalgebra::{DMatrix, DVector};
use numpy::ndarray::{Array2, Array3, ShapeBuilder};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray1, PyReadonlyArray2};
use numpy::{PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::conversion::FromPyObjectOwned;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;

/// A `ValueError` saying that `what` has the wrong shape.
pub fn shape_error(what: &str, expected: &str, got: &[usize]) -> PyErr {
    PyValueError::new_err(format!("{what}: expected shape {expected}, got {got:?}"))
}

/// A vector of length `n` (any `n` when `None`).
fn vector(what: &str, a: &PyReadonlyArray1<'_, f64>, n: Option<usize>) -> PyResult<DVector<f64>> {
    let len = a.len();
    if n.is_some_and(|n| n != len) {
        return Err(shape_error(
            what,
            &format!("({},)", n.unwrap_or(0)),
            a.shape(),
        ));
    }
    Ok(match a.as_slice() {
        Ok(s) => DVector::from_column_slice(s),
        Err(_) => DVector::from_iterator(len, a.as_array().iter().copied()),
    })
}

/// A `rows × cols` matrix (C order in numpy, any order in nalgebra).
fn matrix(
    what: &str,
    a: &PyReadonlyArray2<'_, f64>,
    rows: Option<usize>,
    cols: Option<usize>,
) -> PyResult<DMatrix<f64>> {
    let shape = a.shape();
    if rows.is_some_and(|r| r != shape[0]) || cols.is_some_and(|c| c != shape[1]) {
        let show = |d: Option<usize>| d.map_or("n".to_string(), |d| d.to_string());
        return Err(shape_error(
            what,
            &format!("({}, {})", show(rows), show(cols)),
            shape,
        ));
    }
    let view = a.as_array();
    Ok(DMatrix::from_fn(shape[0], shape[1], |i, j| view[(i, j)]))
}

/// The rows of an `n × cols` matrix as vectors.
fn rows(what: &str, a: &PyReadonlyArray2<'_, f64>, cols: usize) -> PyResult<Vec<DVector<f64>>> {
    let shape = a.shape();
    if shape[1] != cols {
        return Err(shape_error(what, &format!("(n, {cols})"), shape));
    }
    let view = a.as_array();
    Ok(view
        .rows()
        .into_iter()
        .map(|r| DVector::from_iterator(cols, r.iter().copied()))
        .collect())
}

/// `n` square `d × d` matrices from an `(n, d, d)` array.
fn stack(
    what: &str,
    a: &PyReadonlyArray3<'_, f64>,
    n: usize,
    d: usize,
) -> PyResult<Vec<DMatrix<f64>>> {
    let shape = a.shape();
    if shape != [n, d, d] {
        return Err(shape_error(what, &format!("({n}, {d}, {d})"), shape));
    }
    let view = a.as_array();
    Ok((0..n)
        .map(|k| DMatrix::from_fn(d, d, |i, j| view[(k, i, j)]))
        .collect())
}

/// A vector as a numpy array that takes over its buffer (no copy).
pub fn to_vector<'py>(py: Python<'py>, v: DVector<f64>) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_vec(py, v.data.into())
}

/// A matrix as a Fortran-ordered numpy array that takes over its column-major buffer (no
/// copy).
pub fn to_matrix<'py>(py: Python<'py>, m: DMatrix<f64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let shape = (m.nrows(), m.ncols()).f();
    let a = Array2::from_shape_vec(shape, m.data.into())
        .map_err(|e| PyValueError::new_err(format!("matrix layout: {e}")))?;
    Ok(a.into_pyarray(py))
}

/// Vectors of one length as the rows of a numpy array.
pub fn to_rows<'py>(
    py: Python<'py>,
    vs: &[DVector<f64>],
    cols: usize,
) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((vs.len(), cols), |(i, j)| vs[i][j]).into_pyarray(py)
}

/// Square matrices of one size as an `(n, d, d)` numpy array.
pub fn to_stack<'py>(py: Python<'py>, ms: &[DMatrix<f64>], d: usize) -> Bound<'py, PyArray3<f64>> {
    Array3::from_shape_fn((ms.len(), d, d), |(k, i, j)| ms[k][(i, j)]).into_pyarray(py)
}

/// What `obj` is, for a message: a numpy array's dtype and shape, else its type.
fn describe(obj: &Bound<'_, PyAny>) -> String {
    let dtype = obj
        .getattr("dtype")
        .and_then(|d| d.str())
        .map(|d| d.to_string());
    let shape = obj
        .getattr("shape")
        .and_then(|s| s.str())
        .map(|s| s.to_string());
    match (dtype, shape) {
        (Ok(d), Ok(s)) => format!("a {d} array of shape {s}"),
        _ => obj
            .get_type()
            .name()
            .map_or("an object".into(), |n| format!("a {n}")),
    }
}

/// `obj` as a float64 array of `N` dimensions, or a `TypeError` naming `what`.
fn typed<'py, T: FromPyObjectOwned<'py>>(
    what: &str,
    obj: &Bound<'py, PyAny>,
    dims: usize,
) -> PyResult<T> {
    obj.extract::<T>().map_err(|_| {
        PyTypeError::new_err(format!(
            "{what}: expected a {dims}-D numpy array of float64, got {}",
            describe(obj)
        ))
    })
}

/// [`vector`] of a Python object.
pub fn vector_of(what: &str, obj: &Bound<'_, PyAny>, n: Option<usize>) -> PyResult<DVector<f64>> {
    vector(what, &typed::<PyReadonlyArray1<f64>>(what, obj, 1)?, n)
}

/// [`matrix`] of a Python object.
pub fn matrix_of(
    what: &str,
    obj: &Bound<'_, PyAny>,
    r: Option<usize>,
    c: Option<usize>,
) -> PyResult<DMatrix<f64>> {
    matrix(what, &typed::<PyReadonlyArray2<f64>>(what, obj, 2)?, r, c)
}

/// [`rows`] of a Python object.
pub fn rows_of(what: &str, obj: &Bound<'_, PyAny>, cols: usize) -> PyResult<Vec<DVector<f64>>> {
    rows(what, &typed::<PyReadonlyArray2<f64>>(what, obj, 2)?, cols)
}

/// [`stack`] of a Python object.
pub fn stack_of(
    what: &str,
    obj: &Bound<'_, PyAny>,
    n: usize,
    d: usize,
) -> PyResult<Vec<DMatrix<f64>>> {
    stack(what, &typed::<PyReadonlyArray3<f64>>(what, obj, 3)?, n, d)
}
