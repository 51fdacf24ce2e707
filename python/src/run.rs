//! Reading a run folder: `config.toml`, `summary.json`, `curve.csv`.

use std::path::{Path, PathBuf};

use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::errors;

fn read(path: &Path) -> PyResult<Option<String>> {
    match std::fs::read_to_string(path) {
        Ok(t) => Ok(Some(t)),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(errors::io_error(
            &format!("cannot read {}: {e}", path.display()),
            &e,
        )),
    }
}

fn toml_to_py<'py>(py: Python<'py>, v: &toml::Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        toml::Value::String(s) => s.into_pyobject(py)?.into_any(),
        toml::Value::Integer(i) => i.into_pyobject(py)?.into_any(),
        toml::Value::Float(f) => f.into_pyobject(py)?.into_any(),
        toml::Value::Boolean(b) => b.into_pyobject(py)?.to_owned().into_any(),
        toml::Value::Datetime(d) => d.to_string().into_pyobject(py)?.into_any(),
        toml::Value::Array(xs) => {
            let items = xs
                .iter()
                .map(|x| toml_to_py(py, x))
                .collect::<PyResult<Vec<_>>>()?;
            PyList::new(py, items)?.into_any()
        }
        toml::Value::Table(t) => {
            let d = PyDict::new(py);
            for (k, x) in t {
                d.set_item(k, toml_to_py(py, x)?)?;
            }
            d.into_any()
        }
    })
}

fn json_to_py<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    use serde_json::Value;
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => b.into_pyobject(py)?.to_owned().into_any(),
        Value::Number(n) => match (n.as_i64(), n.as_u64()) {
            (Some(i), _) => i.into_pyobject(py)?.into_any(),
            (None, Some(u)) => u.into_pyobject(py)?.into_any(),
            _ => n.as_f64().unwrap_or(f64::NAN).into_pyobject(py)?.into_any(),
        },
        Value::String(s) => s.into_pyobject(py)?.into_any(),
        Value::Array(xs) => {
            let items = xs
                .iter()
                .map(|x| json_to_py(py, x))
                .collect::<PyResult<Vec<_>>>()?;
            PyList::new(py, items)?.into_any()
        }
        Value::Object(m) => {
            let d = PyDict::new(py);
            for (k, x) in m {
                d.set_item(k, json_to_py(py, x)?)?;
            }
            d.into_any()
        }
    })
}

/// The columns of a `curve.csv`: names and values (an empty cell is NaN). A last
/// line without its newline is a row still being written and is left out if it
/// does not parse, as `lpopl report` does.
fn parse_curve(text: &str, path: &Path) -> PyResult<(Vec<String>, Vec<Vec<f64>>)> {
    let bad = |line: usize, why: String| {
        PyValueError::new_err(format!("{}:{line}: {why}", path.display()))
    };
    let mut lines = text.split_inclusive('\n').enumerate();
    let Some((_, header)) = lines.next().filter(|(_, h)| h.ends_with('\n')) else {
        return Ok((Vec::new(), Vec::new()));
    };
    let names: Vec<String> = header
        .trim_end()
        .split(',')
        .map(|s| s.trim().to_string())
        .collect();
    if names.first().map(String::as_str) != Some("step") {
        return Err(bad(
            1,
            format!("header must start with `step`, got `{}`", header.trim_end()),
        ));
    }
    let mut cols = vec![Vec::new(); names.len()];
    for (i, raw) in lines {
        let complete = raw.ends_with('\n');
        let line = raw.trim_end();
        if line.is_empty() {
            continue;
        }
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        let row: Result<Vec<f64>, String> = if cells.len() != names.len() {
            Err(format!(
                "{} cells, the header has {}",
                cells.len(),
                names.len()
            ))
        } else {
            cells
                .iter()
                .map(|c| {
                    if c.is_empty() {
                        Ok(f64::NAN)
                    } else {
                        c.parse::<f64>()
                            .map_err(|_| format!("`{c}` is not a number"))
                    }
                })
                .collect()
        };
        match row {
            Ok(row) => {
                for (col, x) in cols.iter_mut().zip(row) {
                    col.push(x);
                }
            }
            Err(_) if !complete => break,
            Err(why) => return Err(bad(i + 1, why)),
        }
    }
    Ok((names, cols))
}

/// Reads the run folder `path`: `(config, summary, curve)`.
#[pyfunction]
fn read_run<'py>(
    py: Python<'py>,
    path: PathBuf,
) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyDict>)> {
    if !path.is_dir() {
        return Err(pyo3::exceptions::PyFileNotFoundError::new_err(format!(
            "{}: no such run folder",
            path.display()
        )));
    }
    let config_path = path.join(lpopl::run::CONFIG_FILE);
    let Some(config_text) = read(&config_path)? else {
        return Err(pyo3::exceptions::PyFileNotFoundError::new_err(format!(
            "{}: not a run folder (no config.toml; `lpopl train` writes it first)",
            config_path.display()
        )));
    };
    let config: toml::Value = toml::from_str(&config_text)
        .map_err(|e| PyValueError::new_err(format!("{}: {e}", config_path.display())))?;
    let config = toml_to_py(py, &config)?;
    let summary_path = path.join(lpopl::run::SUMMARY_FILE);
    let summary = match read(&summary_path)? {
        Some(text) => {
            let v: serde_json::Value = serde_json::from_str(&text)
                .map_err(|e| PyValueError::new_err(format!("{}: {e}", summary_path.display())))?;
            json_to_py(py, &v)?
        }
        None => py.None().into_bound(py),
    };
    let curve_path = path.join(lpopl::run::CURVE_FILE);
    let curve = PyDict::new(py);
    if let Some(text) = read(&curve_path)? {
        let (names, cols) = parse_curve(&text, &curve_path)?;
        for (name, col) in names.iter().zip(cols) {
            curve.set_item(name, PyArray1::from_vec(py, col))?;
        }
    }
    Ok((config, summary, curve))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(train, m)?)?;
    m.add_function(wrap_pyfunction!(read_run, m)?)
}

/// A Python value as a TOML value (bool, int, float, str, path, list, dict).
fn py_to_toml(v: &Bound<'_, PyAny>) -> PyResult<toml::Value> {
    use pyo3::types::{PyBool, PyFloat, PyInt, PyString};
    Ok(if v.is_instance_of::<PyBool>() {
        toml::Value::Boolean(v.extract()?)
    } else if v.is_instance_of::<PyInt>() {
        toml::Value::Integer(v.extract()?)
    } else if v.is_instance_of::<PyFloat>() {
        toml::Value::Float(v.extract()?)
    } else if v.is_instance_of::<PyString>() {
        toml::Value::String(v.extract()?)
    } else if let Ok(d) = v.cast::<PyDict>() {
        toml::Value::Table(py_to_table(d)?)
    } else if let Ok(path) = v.extract::<PathBuf>() {
        toml::Value::String(path.to_string_lossy().into_owned())
    } else if let Ok(items) = v.try_iter() {
        toml::Value::Array(
            items
                .map(|x| py_to_toml(&x?))
                .collect::<PyResult<Vec<_>>>()?,
        )
    } else {
        return Err(pyo3::exceptions::PyTypeError::new_err(format!(
            "a setting must be a bool, int, float, str, list or dict (got {})",
            v.get_type().name()?
        )));
    })
}

pub(crate) fn py_to_table(d: &Bound<'_, PyDict>) -> PyResult<toml::Table> {
    let mut t = toml::Table::new();
    for (k, v) in d.iter() {
        let key: String = k.extract().map_err(|_| {
            pyo3::exceptions::PyTypeError::new_err("the keys of a settings dict must be strings")
        })?;
        t.insert(key, py_to_toml(&v)?);
    }
    Ok(t)
}

/// The options `train` takes besides those of [`OPTION_KEYS`].
const OTHER_OPTIONS: [&str; 7] = [
    "config", "preset", "set", "out", "save", "fresh", "progress",
];

/// Trains one run as `lpopl train` does and returns its folder. See
/// `lpopl.train` (python/lpopl/run.py) for the options.
#[pyfunction]
fn train(py: Python<'_>, options: &Bound<'_, PyDict>) -> PyResult<PathBuf> {
    use lpopl::experiment::run_folder::default_out;
    use lpopl::experiment::train::{run_with, RunOptions};
    use lpopl::run::{option_key, OPTION_KEYS};
    use lpopl::run::{Override, Preset, Settings};
    use pyo3::exceptions::PyTypeError;
    use std::sync::atomic::AtomicBool;
    use std::sync::Arc;

    let mut settings = Settings::default();
    let mut sets = Vec::new();
    let (mut out, mut save, mut fresh, mut progress) = (None, false, false, true);
    for (k, v) in options.iter() {
        let name: String = k.extract()?;
        if v.is_none() {
            continue;
        }
        if let Some(key) = option_key(&name) {
            settings
                .overrides
                .push(Override::new(key, py_to_toml(&v)?, &format!("{name}=")));
            continue;
        }
        match name.as_str() {
            "config" => {
                if let Ok(d) = v.cast::<PyDict>() {
                    sets.extend(Override::all_of(&py_to_table(d)?, "config="));
                } else {
                    settings.file = Some(v.extract::<PathBuf>()?);
                }
            }
            "preset" => {
                let p: String = v.extract()?;
                let preset = p
                    .parse::<Preset>()
                    .map_err(|e| PyValueError::new_err(e.to_string()))?;
                settings.preset = Some(preset);
            }
            "set" => {
                if let Ok(d) = v.cast::<PyDict>() {
                    sets.extend(Override::all_of(&py_to_table(d)?, "set="));
                } else {
                    for item in v.try_iter()? {
                        let text: String = item?.extract()?;
                        sets.push(
                            Override::parse(&text)
                                .map_err(|e| PyValueError::new_err(e.to_string()))?,
                        );
                    }
                }
            }
            "out" => out = Some(v.extract::<PathBuf>()?),
            "save" => save = v.extract()?,
            "fresh" => fresh = v.extract()?,
            "progress" => progress = v.extract()?,
            _ => {
                let mut valid: Vec<&str> = OPTION_KEYS.iter().map(|&(o, _)| o).collect();
                valid.extend(OTHER_OPTIONS);
                return Err(PyTypeError::new_err(format!(
                    "train() got an unexpected option `{name}`; the options are {}",
                    valid.join(", ")
                )));
            }
        }
    }
    // The `config` dict and `set` come after the options, as --set after the flags.
    settings.overrides.extend(sets);
    let cfg = settings
        .resolve()
        .map_err(|e| crate::errors::settings_error(&e))?;
    let out = out.unwrap_or_else(|| default_out(&cfg));
    let stop = Arc::new(AtomicBool::new(false));
    let opts = RunOptions {
        fresh,
        save,
        stop: Some(stop.clone()),
    };
    let bar = crate::progress::progress_bar(progress, cfg.train.steps);
    let mut fb = crate::progress::Feedback::new(&bar, None, stop.clone());
    let result = py.detach(|| run_with(&cfg, &out, opts, |p| fb.point(p)));
    bar.finish_and_clear();
    match (result, fb.raised) {
        (Ok(_), _) => Ok(out),
        (Err(e), Some(py_err)) => {
            eprintln!("{}: {e:#}", out.display());
            Err(py_err)
        }
        (Err(e), None) => Err(PyValueError::new_err(format!("{e:#}"))),
    }
}
