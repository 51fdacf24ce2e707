//! The feedback of a training run in Python: the progress bar, the callback,
//! Ctrl-C.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use pyo3::prelude::*;
use pyo3::types::PyDict;

use lpopl::algo::{Hooks, TestPoint};

/// The hooks of a run without a folder: the progress bar, the callback, Ctrl-C.
pub(crate) struct Feedback<'a> {
    bar: &'a indicatif::ProgressBar,
    callback: Option<&'a Py<PyAny>>,
    /// The test points so far: `(step, scores)`.
    pub(crate) points: Vec<(u64, Vec<f64>)>,
    stop: Arc<AtomicBool>,
    /// Why training stops early: Ctrl-C (its KeyboardInterrupt), or an exception
    /// raised by the callback.
    pub(crate) raised: Option<PyErr>,
}

impl<'a> Feedback<'a> {
    /// Hooks that drive `bar`, call `callback` and set `stop` to end training.
    pub(crate) fn new(
        bar: &'a indicatif::ProgressBar,
        callback: Option<&'a Py<PyAny>>,
        stop: Arc<AtomicBool>,
    ) -> Feedback<'a> {
        Feedback {
            bar,
            callback,
            points: Vec::new(),
            stop,
            raised: None,
        }
    }

    /// At every test point: the bar, then the callback (False stops), then signals.
    pub(crate) fn point(&mut self, p: &TestPoint) {
        self.bar.set_position(p.step);
        self.bar.set_message(format!("score {:.3}", p.mean()));
        self.points.push((p.step, p.rewards.clone()));
        Python::attach(|py| {
            if let Some(cb) = self.callback {
                let d = PyDict::new(py);
                let r = (|| -> PyResult<bool> {
                    d.set_item("step", p.step)?;
                    d.set_item("scores", p.rewards.clone())?;
                    d.set_item("mean", p.mean())?;
                    let r = cb.bind(py).call1((d,))?;
                    // None (no return) goes on; False stops.
                    Ok(r.is_none() || r.is_truthy()?)
                })();
                match r {
                    Ok(true) => {}
                    Ok(false) => self.stop.store(true, Ordering::Relaxed),
                    Err(e) => {
                        self.raised = Some(e);
                        self.stop.store(true, Ordering::Relaxed);
                    }
                }
            }
            if let Err(e) = py.check_signals() {
                self.raised = Some(e);
                self.stop.store(true, Ordering::Relaxed);
            }
        });
    }
}

impl Hooks for Feedback<'_> {
    fn on_test(&mut self, point: &TestPoint) -> anyhow::Result<()> {
        self.point(point);
        Ok(())
    }

    fn should_stop(&mut self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }
}

/// The progress bar of a training run (hidden unless `show`).
pub(crate) fn progress_bar(show: bool, steps: u64) -> indicatif::ProgressBar {
    let bar = if show {
        indicatif::ProgressBar::new(steps)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:30}] {pos}/{len} steps ({per_sec}, eta {eta}) {msg}",
        )
        .expect("a valid template")
        .progress_chars("=> "),
    );
    bar
}
