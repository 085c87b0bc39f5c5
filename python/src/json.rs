//! Settings as Python dicts: a dict overlays the library's defaults key by key (nested
//! dicts too) and goes through serde, so a misspelt key or a wrong type is a `ValueError`
//! naming it; records come back as dicts.

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use serde::Serialize;
use serde::de::DeserializeOwned;
use serde_json::Value;

/// `overlay` written over `base`, nested objects merged.
fn merge(base: &mut Value, overlay: Value) {
    match (base, overlay) {
        (Value::Object(b), Value::Object(o)) => {
            for (k, v) in o {
                match b.get_mut(&k) {
                    Some(slot) if slot.is_object() && v.is_object() => merge(slot, v),
                    _ => {
                        b.insert(k, v);
                    }
                }
            }
        }
        (b, o) => *b = o,
    }
}

/// A Python object as JSON (through the `json` module).
pub fn to_value(py: Python<'_>, obj: &Bound<'_, PyAny>) -> PyResult<Value> {
    let text: String = py
        .import("json")?
        .call_method1("dumps", (obj,))?
        .extract()?;
    serde_json::from_str(&text).map_err(|e| PyValueError::new_err(e.to_string()))
}

/// `defaults` with the keys of `overrides` (a dict, or `None`) written over them.
pub fn settings<T: Serialize + DeserializeOwned>(
    py: Python<'_>,
    what: &str,
    defaults: &T,
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<T> {
    let json_error = |e: serde_json::Error| PyValueError::new_err(format!("{what}: {e}"));
    let base = serde_json::to_value(defaults).map_err(json_error)?;
    let Some(o) = overrides else {
        return serde_json::from_value(base).map_err(json_error);
    };
    let overlay = to_value(py, o.as_any())?;
    let mut value = base.clone();
    merge(&mut value, overlay.clone());
    let parsed: T = serde_path_to_error::deserialize(value)
        .map_err(|e| PyValueError::new_err(format!("{what}.{}: {}", e.path(), e.inner())))?;
    let used = serde_json::to_value(&parsed).map_err(json_error)?;
    if let Some(key) = unknown_key(&overlay, &base, &used, "") {
        let key = key.trim_start_matches('.');
        return Err(PyValueError::new_err(format!("{what}: no setting {key:?}")));
    }
    Ok(parsed)
}

/// The first key of `overlay` that neither the defaults nor the parsed settings have
/// (a misspelt key, which serde would otherwise ignore), as a dotted path.
fn unknown_key(overlay: &Value, base: &Value, used: &Value, path: &str) -> Option<String> {
    let Value::Object(o) = overlay else {
        return None;
    };
    o.iter().find_map(|(k, v)| {
        let here = format!("{path}.{k}");
        match (base.get(k), used.get(k)) {
            (None, None) => Some(here),
            (b, u) => {
                let (b, u) = (b.or(u)?, u.or(b)?);
                unknown_key(v, b, u, &here)
            }
        }
    })
}

/// A serialisable value as a Python object (dicts, lists, floats).
pub fn to_py<'py, T: Serialize>(py: Python<'py>, value: &T) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(value).map_err(|e| PyValueError::new_err(e.to_string()))?;
    py.import("json")?.call_method1("loads", (text,))
}
