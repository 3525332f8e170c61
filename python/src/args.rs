//! Integer arguments checked by name: a Python `int` out of the Rust type's range is a
//! `ValueError` and anything else a `TypeError`, each naming the argument (PyO3's own
//! conversion raises `OverflowError` for the first).

use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyInt};

/// `obj` as a `T`, the argument `name` whose values lie in `range` (for the message).
pub fn int_arg<'a, 'py, T>(obj: &'a Bound<'py, PyAny>, name: &str, range: &str) -> PyResult<T>
where
    T: FromPyObject<'a, 'py>,
{
    if !obj.is_instance_of::<PyInt>() || obj.is_instance_of::<PyBool>() {
        let ty = obj
            .get_type()
            .name()
            .map_or_else(|_| "?".to_string(), |n| n.to_string());
        return Err(PyTypeError::new_err(format!(
            "{name}: expected an int, got {ty}"
        )));
    }
    obj.extract::<T>()
        .map_err(|_| PyValueError::new_err(format!("{name}: must be in {range}, got {obj}")))
}
