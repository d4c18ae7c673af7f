//! Arguments in, results out: a scenario argument resolved into a [`Scenario`] with the CLI's
//! parser, scalar and array arguments checked with messages that name them, JSON documents
//! (the summaries) into Python objects, output columns into numpy arrays.

use std::path::PathBuf;

use numpy::{AllowTypeChange, Element, PyArray1, PyArrayLike1};
use pyo3::exceptions::{PyOverflowError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{
    PyBool, PyByteArray, PyBytes, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple, PyType,
};

use reach_cli::report::{Column, ColumnData};
use reach_cli::scenario::Scenario;

use crate::errors;

/// Where a dict scenario comes from in error messages.
pub const DICT_SOURCE: &str = "<dict>";
/// Where a TOML-string scenario comes from in error messages.
pub const STRING_SOURCE: &str = "<string>";

/// Resolve a scenario argument:
/// * `None` → the embedded default scenario (`reach scenario default`);
/// * `"default"` or `"ucsd-3"` → that embedded scenario;
/// * a `dict` → the TOML document it spells (tables are dicts, arrays of tables lists of dicts);
/// * an `os.PathLike`, or a `str` without a newline or `=` → a TOML file;
/// * any other `str` → TOML text.
pub fn scenario_arg(arg: Option<&Bound<'_, PyAny>>) -> PyResult<Scenario> {
    let Some(arg) = arg.filter(|a| !a.is_none()) else {
        return Ok(Scenario::default_scenario());
    };
    if arg.is_instance_of::<PyDict>() {
        let text = dict_to_toml(arg)?;
        return Scenario::from_toml(&text, DICT_SOURCE).map_err(errors::input);
    }
    if arg.is_instance_of::<PyString>() {
        let s = str_arg("scenario", arg)?;
        let s = s.as_str();
        return match s {
            "default" => Ok(Scenario::default_scenario()),
            "ucsd-3" => Ok(reach_cli::lab::ucsd3_scenario()),
            // Read as a path, it would be refused as a file with no name.
            _ if s.trim().is_empty() => Err(errors::input(format!(
                "scenario: {s:?} is neither a path nor TOML text (None is the default scenario)"
            ))),
            _ if s.contains('\n') || s.contains('=') => {
                Scenario::from_toml(s, STRING_SOURCE).map_err(errors::input)
            }
            _ => Scenario::from_path(std::path::Path::new(s)).map_err(errors::input),
        };
    }
    if !is_path_like(arg)? {
        return Err(errors::input_type(
            "scenario",
            "None, a dict, a TOML string or a path",
            arg,
        ));
    }
    let path = path_arg("scenario", Some(arg))?.expect("a path-like is not None");
    Scenario::from_path(&path).map_err(errors::input)
}

/// A str argument as Rust text: a str that UTF-8 cannot encode (a lone surrogate, as
/// `os.fsdecode` makes of undecodable bytes) is bad input naming `name`, not Python's bare
/// `UnicodeEncodeError`.
fn str_arg(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<String> {
    obj.extract::<String>().map_err(|e| {
        errors::input(format!(
            "{name}: a str that is not valid Unicode text ({})",
            e.value(obj.py())
        ))
    })
}

/// Whether `obj` is a str or an `os.PathLike` (has `__fspath__`).
fn is_path_like(obj: &Bound<'_, PyAny>) -> PyResult<bool> {
    Ok(obj.is_instance_of::<PyString>() || obj.hasattr("__fspath__")?)
}

/// An optional path argument (`str` or `os.PathLike`). A str or path-like that is no file name
/// (one the file system encoding cannot encode) is refused as a value, not as the wrong type.
pub fn path_arg(name: &str, arg: Option<&Bound<'_, PyAny>>) -> PyResult<Option<PathBuf>> {
    match arg.filter(|a| !a.is_none()) {
        None => Ok(None),
        Some(a) => a.extract::<PathBuf>().map(Some).map_err(|e| {
            if is_path_like(a).unwrap_or(false) {
                errors::input(format!(
                    "{name}: {} cannot be a file name ({})",
                    a.repr().map_or_else(|_| "?".into(), |r| r.to_string()),
                    e.value(a.py())
                ))
            } else {
                errors::input_type(name, "a path (str or os.PathLike)", a)
            }
        }),
    }
}

/// How deep a dict scenario may nest (the scenario's own tables are three levels deep); deeper is
/// refused rather than recursed into (a dict that contains itself would never end).
const MAX_DICT_DEPTH: usize = 32;

/// A Python dict as TOML text: tables are dicts, arrays lists or tuples (or numpy arrays), and
/// the values str, int, float (NaN and inf too, as TOML spells them), bool. Anything else
/// (`None`, which has no TOML spelling, an object, a key that is not a str) is refused naming
/// its key.
fn dict_to_toml(d: &Bound<'_, PyAny>) -> PyResult<String> {
    let table = py_to_toml(d, "", 0)?;
    toml::to_string(&table).map_err(|e| errors::InputError::new_err(format!("{DICT_SOURCE}: {e}")))
}

/// One Python value as TOML, `at` its dotted key (`run.duration`, `sensors[0].kind`).
fn py_to_toml(v: &Bound<'_, PyAny>, at: &str, depth: usize) -> PyResult<toml::Value> {
    let bad = |what: String| {
        let field = if at.is_empty() {
            String::new()
        } else {
            format!(" field `{at}`:")
        };
        errors::InputError::new_err(format!("{DICT_SOURCE}:{field} {what}"))
    };
    if depth > MAX_DICT_DEPTH {
        return Err(bad(format!(
            "nested more than {MAX_DICT_DEPTH} levels deep (a dict or list that contains itself?)"
        )));
    }
    if v.is_none() {
        return Err(bad(
            "None has no TOML equivalent (leave the key out for its default)".into(),
        ));
    }
    if v.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(v.extract()?));
    }
    if v.is_instance_of::<PyString>() {
        return v.extract().map(toml::Value::String).map_err(|e| {
            bad(format!(
                "a str that is not valid Unicode text ({})",
                e.value(v.py())
            ))
        });
    }
    if let Ok(d) = v.cast::<PyDict>() {
        let mut table = toml::Table::new();
        for (k, x) in d.iter() {
            let Ok(k) = k.extract::<String>() else {
                let what = if k.is_instance_of::<PyString>() {
                    "is not valid Unicode text"
                } else {
                    "is not a str"
                };
                return Err(bad(format!("key {} {what}", k.repr()?)));
            };
            let key = if at.is_empty() {
                k.clone()
            } else {
                format!("{at}.{k}")
            };
            table.insert(k, py_to_toml(&x, &key, depth + 1)?);
        }
        return Ok(toml::Value::Table(table));
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let mut items = Vec::new();
        for (i, x) in v.try_iter()?.enumerate() {
            items.push(py_to_toml(&x?, &format!("{at}[{i}]"), depth + 1)?);
        }
        return Ok(toml::Value::Array(items));
    }
    if v.is_instance_of::<PyInt>() {
        return v
            .extract::<i64>()
            .map(toml::Value::Integer)
            .map_err(|_| bad(format!("{v} is out of range for a TOML integer (64-bit)")));
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(v.extract()?));
    }
    // A masked entry's `tolist` is None, which would be refused as a key left empty; the mask
    // is what the user wrote, so name it.
    if is_masked(v)? {
        return Err(bad(
            "a masked array with masked entries has no TOML equivalent (fill them, e.g. with \
             numpy.ma.filled, or leave the key out for its default)"
                .into(),
        ));
    }
    // numpy scalars and arrays: as the Python numbers and lists they stand for.
    if v.hasattr("tolist")? {
        return py_to_toml(&v.call_method0("tolist")?, at, depth + 1);
    }
    let ty = v.get_type().name().map_or("?".into(), |n| n.to_string());
    Err(bad(format!(
        "a value of type `{ty}` has no TOML equivalent (use dicts, lists, str, int, float or bool)"
    )))
}

/// The TOML text of a scenario argument as the CLI would read it (a dict turned into TOML,
/// a file's contents, an embedded scenario's text).
///
/// Args:
///     scenario: None, "default", "ucsd-3", a dict, a TOML string or a path.
///
/// Returns:
///     str: the scenario's TOML text.
///
/// Raises:
///     reach.InputError: the scenario cannot be read or is invalid (the message names the field).
#[pyfunction]
#[pyo3(signature = (scenario=None))]
pub fn scenario_toml(scenario: Option<&Bound<'_, PyAny>>) -> PyResult<String> {
    Ok(scenario_arg(scenario)?.text)
}

/// A JSON document as Python objects (through the `json` module: dicts, lists, floats, None).
pub fn json_to_py<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (v.to_string(),))
}

/// Output columns as a dict: name → 1-D float64 array (NaN where the CSV cell is empty), or a
/// list of str for text columns.
pub fn columns_to_dict<'py>(py: Python<'py>, cols: &[Column]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for c in cols {
        match &c.data {
            ColumnData::Num(v) => d.set_item(&c.name, PyArray1::from_slice(py, v))?,
            ColumnData::Text(v) => d.set_item(&c.name, PyList::new(py, v)?)?,
        }
    }
    Ok(d)
}

/// A real-number argument (`t`, `dt`, `delay_s`): what Python's `float()` takes from a number
/// (int, float, numpy scalars; not a str). A wrong type is an `InputTypeError` naming `name`.
pub fn real_arg(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<f64> {
    // `push(True, z)` was a sample at t = 1 s and `Fish(dt=True)` a 1 s step: a flag where a
    // number belongs, refused as `z` refuses True.
    if is_bool(obj)? {
        return Err(errors::input_type(name, "a real number", obj));
    }
    obj.extract::<f64>()
        .map_err(|e| scalar_error(name, "a real number", obj, e))
}

/// Whether `obj` is Python's or numpy's bool (0-d bool arrays included), which `float()` and
/// `__index__` read as 0 or 1.
fn is_bool(obj: &Bound<'_, PyAny>) -> PyResult<bool> {
    if obj.is_instance_of::<PyBool>()
        || obj.is_instance(NUMPY_BOOL.import(obj.py(), "numpy", "bool_")?)?
    {
        return Ok(true);
    }
    if obj.hasattr("dtype")?
        && obj.getattr("ndim").and_then(|n| n.extract::<usize>()).ok() == Some(0)
    {
        return Ok(obj.getattr("dtype")?.getattr("kind")?.extract::<String>()? == "b");
    }
    Ok(false)
}

/// An integer argument (`steps_per_sample`): an int or anything with `__index__` (numpy
/// integers), not a float; the caller checks the range.
pub fn int_arg(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<i64> {
    if is_bool(obj)? {
        return Err(errors::input_type(name, "an integer", obj));
    }
    obj.extract::<i64>()
        .map_err(|e| scalar_error(name, "an integer", obj, e))
}

/// A flag (`truth_only`, ...): True or False (numpy's bool too), as pyo3 takes a `bool`; an int
/// or None is refused rather than read as true or false.
pub fn bool_arg(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<bool> {
    obj.extract::<bool>()
        .map_err(|e| scalar_error(name, "a bool (True or False)", obj, e))
}

/// pyo3's conversion error as ours: a `TypeError` is the wrong type; an `OverflowError` or a
/// `ValueError` (an int beyond 64 bits or beyond a float) a value that cannot be used. Anything
/// else (a user's `__float__` raising `KeyboardInterrupt`) is not ours to reword.
fn scalar_error(name: &str, expected: &str, obj: &Bound<'_, PyAny>, e: PyErr) -> PyErr {
    let py = obj.py();
    if e.is_instance_of::<PyTypeError>(py) {
        errors::input_type(name, expected, obj)
    } else if e.is_instance_of::<PyOverflowError>(py) || e.is_instance_of::<PyValueError>(py) {
        errors::input(format!("{name}: out of range ({})", e.value(py)))
    } else {
        e
    }
}

/// The extractors of `#[pyo3(from_py_with = ...)]`, one per public scalar argument: pyo3 hands
/// an extractor the object alone, and the error has to name the argument.
pub mod arg {
    use pyo3::prelude::*;

    macro_rules! named {
        ($($name:ident: $ty:ty = $conv:ident;)*) => {$(
            #[doc = concat!("The argument `", stringify!($name), "` (", stringify!($ty), ").")]
            pub fn $name(obj: &Bound<'_, PyAny>) -> PyResult<$ty> {
                super::$conv(stringify!($name), obj)
            }
        )*};
    }

    named! {
        t: f64 = real_arg;
        dt: f64 = real_arg;
        delay_s: f64 = real_arg;
        skip_s: f64 = real_arg;
        delta: f64 = real_arg;
        steps_per_sample: i64 = int_arg;
        truth_only: bool = bool_arg;
        skip_bad_rows: bool = bool_arg;
        keep_body_covariance: bool = bool_arg;
        no_health_restart: bool = bool_arg;
    }
}

static MASKED_ARRAY: PyOnceLock<Py<PyType>> = PyOnceLock::new();

/// Whether `obj` is a `numpy.ma.MaskedArray` (`numpy.ma.masked` included). numpy converts one
/// to its data and drops the mask, so the mask has to be read before.
fn is_masked_array(obj: &Bound<'_, PyAny>) -> PyResult<bool> {
    obj.is_instance(MASKED_ARRAY.import(obj.py(), "numpy.ma", "MaskedArray")?)
}

/// Whether `obj` is a masked array with at least one masked entry.
fn is_masked(obj: &Bound<'_, PyAny>) -> PyResult<bool> {
    if !is_masked_array(obj)? {
        return Ok(false);
    }
    obj.py()
        .import("numpy.ma")?
        .call_method1("is_masked", (obj,))?
        .is_truthy()
}

/// A 1-D array-like of measurements (`z`) and the entries a `numpy.ma.MaskedArray` masks
/// (None for anything else: a plain array, a list). The values are numpy's conversion, as in
/// [`vector_arg`]; a masked entry's value is its data, which the caller must not use.
pub fn masked_vector_arg<'py, T>(
    name: &str,
    obj: &Bound<'py, PyAny>,
    expected: &str,
) -> PyResult<(Vec<T>, Option<Vec<bool>>)>
where
    T: Element + Copy + for<'a> FromPyObject<'a, 'py> + 'py,
{
    let values = unmasked_vector_arg(name, obj, expected)?;
    if !is_masked_array(obj)? {
        return Ok((values, None));
    }
    let mask = obj
        .py()
        .import("numpy.ma")?
        .call_method1("getmaskarray", (obj,))?;
    let mask: Vec<bool> = unmasked_vector_arg(name, &mask, expected)?;
    Ok((values, Some(mask)))
}

/// A 1-D array-like argument where a mask has no meaning (`torques`, `present`): a
/// `numpy.ma.MaskedArray` is taken as its data when nothing is masked, and refused naming the
/// argument and the masked entries otherwise (a masked torque is no torque; reading its data
/// would apply a value the user hid). The conversion is `unmasked_vector_arg`'s.
pub fn vector_arg<'py, T>(name: &str, obj: &Bound<'py, PyAny>, expected: &str) -> PyResult<Vec<T>>
where
    T: Element + Copy + for<'a> FromPyObject<'a, 'py> + 'py,
{
    let (values, mask) = masked_vector_arg(name, obj, expected)?;
    let masked: Vec<usize> = mask
        .iter()
        .flatten()
        .enumerate()
        .filter_map(|(i, &m)| m.then_some(i))
        .collect();
    if !masked.is_empty() {
        return Err(errors::input(format!(
            "{name}: a masked array masked at {masked:?}: a masked entry has no meaning here; give \
             every value (numpy.ma.filled fills the masked ones)"
        )));
    }
    Ok(values)
}

/// Whether a flag array (`present`) holds booleans (Python's or numpy's), else an
/// [`errors::InputError`] naming it: numpy's cast to bool reads any non-zero number, NaN and any
/// non-empty str ("no", "False") as True, which would mark present a sensor the user meant
/// absent.
pub fn require_bools(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<()> {
    let dtype = obj
        .py()
        .import("numpy")?
        .call_method1("asarray", (obj,))?
        .getattr("dtype")?;
    if dtype.getattr("kind")?.extract::<String>()? == "b" {
        return Ok(());
    }
    Err(errors::input(format!(
        "{name}: expected True or False per sensor, got values of dtype {dtype} (a number or str \
         is not read as a flag: numpy would take 0.5, NaN or \"no\" as True)"
    )))
}

static NUMBERS_REAL: PyOnceLock<Py<PyType>> = PyOnceLock::new();
static NUMPY_BOOL: PyOnceLock<Py<PyType>> = PyOnceLock::new();

/// Whether a numeric array-like (`z`, `torques`) holds real numbers, else an
/// [`errors::InputError`] naming it and what it holds. numpy's cast to float, which the
/// conversion uses, reads True as 1, a complex number as its real part (with only a warning),
/// a date as its count of days since 1970 and a numeric str as its number: each would be taken
/// as a reading or a torque the user did not mean. Integers are real numbers (a raw output
/// is often an ADC count), and None in a list of objects is numpy's NaN, a missing reading.
/// What numpy cannot make a 1-D array of is left to the conversion, which names the shape.
/// Called before the conversion, so that numpy's cast warns of nothing.
pub fn require_reals(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<()> {
    let py = obj.py();
    // The conversion reads bytes as a sequence of ints: b"\x01\x02" was two readings of 1
    // and 2 rad.
    if obj.is_instance_of::<PyBytes>() || obj.is_instance_of::<PyByteArray>() {
        return Err(errors::input(format!(
            "{name}: expected real numbers (float or int), got {} (binary data; \
             numpy.frombuffer reads it with its dtype)",
            errors::type_name(obj)
        )));
    }
    let Ok(arr) = py.import("numpy")?.call_method1("asarray", (obj,)) else {
        return Ok(());
    };
    if arr.getattr("ndim")?.extract::<usize>()? != 1 {
        return Ok(());
    }
    let dtype = arr.getattr("dtype")?;
    let kind: String = dtype.getattr("kind")?.extract()?;
    let what = match kind.as_str() {
        // numpy makes a float array of a list mixing bools and numbers ([0.01, True, 0.02]),
        // True as 1: only an array of numbers is already numbers.
        "f" | "i" | "u" if !obj.hasattr("dtype")? => {
            let mut bool_at = None;
            for (i, item) in obj.try_iter()?.enumerate() {
                if is_bool(&item?)? {
                    bool_at = Some(i);
                    break;
                }
            }
            match bool_at {
                None => return Ok(()),
                Some(i) => format!("a bool at [{i}] (True would be read as 1)"),
            }
        }
        "f" | "i" | "u" => return Ok(()),
        "O" => {
            let real = NUMBERS_REAL.import(py, "numbers", "Real")?;
            let np_bool = NUMPY_BOOL.import(py, "numpy", "bool_")?;
            let mut odd = None;
            for item in arr.call_method0("ravel")?.try_iter()? {
                let item = item?;
                let is_real = item.is_instance(real)?
                    && !item.is_instance_of::<PyBool>()
                    && !item.is_instance(np_bool)?;
                if !item.is_none() && !is_real {
                    odd = Some(item.get_type().name()?.to_string());
                    break;
                }
            }
            match odd {
                None => return Ok(()),
                Some(ty) => format!("an entry of type {ty}"),
            }
        }
        "b" => format!("values of dtype {dtype} (True would be read as 1)"),
        "c" => format!("values of dtype {dtype} (the imaginary part would be dropped)"),
        "M" | "m" => format!("values of dtype {dtype} (a date or duration is no reading)"),
        "U" | "S" => format!("values of dtype {dtype} (text; convert it with float() first)"),
        _ => format!("values of dtype {dtype}"),
    };
    Err(errors::input(format!(
        "{name}: expected real numbers (float or int), got {what}"
    )))
}

/// A 1-D array-like argument (`name`, e.g. `z`), converted to `T` as numpy casts it (a masked
/// array to its data: the callers above read the mask). What numpy cannot make a 1-D array of
/// `T` (None, a nested list, a 2-D array, text that is no number) is an [`errors::InputError`]
/// naming the argument, the shape and what it must be (`expected`, e.g. "3 numbers, one per
/// sensor"); the caller checks the length.
fn unmasked_vector_arg<'py, T>(
    name: &str,
    obj: &Bound<'py, PyAny>,
    expected: &str,
) -> PyResult<Vec<T>>
where
    T: Element + Copy + for<'a> FromPyObject<'a, 'py> + 'py,
{
    match obj.extract::<PyArrayLike1<'py, T, AllowTypeChange>>() {
        Ok(a) => Ok(a.as_array().to_vec()),
        Err(e) => {
            let py = obj.py();
            let ty = obj.get_type().name().map_or("?".into(), |n| n.to_string());
            let shape = py
                .import("numpy")
                .and_then(|np| np.call_method1("shape", (obj,)))
                .ok()
                .and_then(|s| s.extract::<Vec<usize>>().ok());
            let got = match shape {
                Some(s) if s.len() != 1 => format!(
                    "got {ty} of shape ({})",
                    s.iter()
                        .map(|d| d.to_string())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
                _ => format!("got {ty}: {}", e.value(py)),
            };
            Err(errors::input(format!(
                "{name}: expected a 1-D array-like of {expected}, {got}"
            )))
        }
    }
}
