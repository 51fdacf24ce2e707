//! Formulas: `Formula`, `check`, `subtasks`, the built-in task sets.
//!
//! A formula lives in the store it was built in (its *lineage*): `Formula(text)`
//! parses into a fresh store with a vocabulary inferred from the text, as each
//! `lpopl ltl` command does, and progression stays in that store, so `str(f)` is the
//! text the CLI prints for the same computation. Identity is process-wide: every
//! formula also gets the id of its simplified syntax tree in one interning table
//! (propositions by name, `&`/`|` members as sets), which is the library's identity
//! of simplified formulas ([`Store`] ids) carried across stores. `==` and `hash`
//! compare those ids.

use std::collections::HashMap;
use std::sync::{Arc, LazyLock, Mutex, MutexGuard};

use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyFrozenSet, PyString, PyTuple};

use lpopl::ltl::{
    is_valid_name, parse_formula, Alphabet, Automaton, FormulaId, Label, Names, Node, Semantics,
    Store, TaskSet, TraceStatus, Vocab, SAT_BUDGET,
};

use crate::errors;

/// Locks `m`, recovering from a lock poisoned by a panic.
pub fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// The store and vocabulary formulas were built in.
pub struct Lineage {
    /// The store.
    pub store: Store,
    /// The propositions.
    pub vocab: Vocab,
    /// Whether the vocabulary is closed: a name outside it in a label is an error
    /// (as with `--props`); otherwise it is simply not one of the formula's props.
    pub closed: bool,
    /// The process-wide id of each formula of the store met so far.
    gids: HashMap<FormulaId, u32>,
}

/// A lineage shared by the formulas built in it.
pub type Shared = Arc<Mutex<Lineage>>;

impl Lineage {
    pub fn new(store: Store, vocab: Vocab, closed: bool) -> Shared {
        Arc::new(Mutex::new(Lineage {
            store,
            vocab,
            closed,
            gids: HashMap::new(),
        }))
    }

    /// The process-wide id of `f`.
    fn gid(&mut self, t: &mut Interner, f: FormulaId) -> u32 {
        if let Some(&g) = self.gids.get(&f) {
            return g;
        }
        let key = match self.store.node(f).clone() {
            Node::True => Key::True,
            Node::False => Key::False,
            Node::Prop(p) => Key::Prop(t.name(self.vocab.name(p))),
            Node::NotProp(p) => Key::NotProp(t.name(self.vocab.name(p))),
            Node::And(xs) => Key::And(self.gids_of(t, &xs)),
            Node::Or(xs) => Key::Or(self.gids_of(t, &xs)),
            Node::Next(a) => Key::Next(self.gid(t, a)),
            Node::Until(a, b) => {
                let a = self.gid(t, a);
                Key::Until(a, self.gid(t, b))
            }
            Node::WeakNext(a) => Key::WeakNext(self.gid(t, a)),
            Node::Release(a, b) => {
                let a = self.gid(t, a);
                Key::Release(a, self.gid(t, b))
            }
        };
        let g = t.intern(key);
        self.gids.insert(f, g);
        g
    }

    fn gids_of(&mut self, t: &mut Interner, xs: &[FormulaId]) -> Box<[u32]> {
        let mut gs: Vec<u32> = xs.iter().map(|&x| self.gid(t, x)).collect();
        gs.sort_unstable();
        gs.into_boxed_slice()
    }

    /// The label of `names` (from [`names_of`], read before locking: iterating a
    /// Python object may run Python code, which must never happen under the lock).
    pub fn label(&self, names: &[String]) -> PyResult<Label> {
        let mut label = Label::EMPTY;
        for name in names {
            match self.vocab.get(name) {
                Ok(p) => label = label.with(p),
                Err(e) if self.closed => return Err(errors::vocab_error(&e)),
                Err(_) if !is_valid_name(name) => {
                    return Err(PyValueError::new_err(format!(
                        "`{name}` is not a valid proposition name"
                    )))
                }
                Err(_) => {}
            }
        }
        Ok(label)
    }
}

/// The names of a label argument: a comma-separated string or an iterable of
/// strings.
pub fn names_of(labels: &Bound<'_, PyAny>) -> PyResult<Vec<String>> {
    if let Ok(s) = labels.cast::<PyString>() {
        let s = s.to_cow()?;
        return Ok(s
            .split(',')
            .map(str::trim)
            .filter(|p| !p.is_empty())
            .map(str::to_string)
            .collect());
    }
    let mut out = Vec::new();
    let iter = labels.try_iter().map_err(|_| {
        PyTypeError::new_err(format!(
            "a label is an iterable of proposition names or a comma-separated string, not {}",
            labels
                .get_type()
                .name()
                .map_or_else(|_| "?".into(), |n| n.to_string())
        ))
    })?;
    for item in iter {
        let item = item?;
        let name: String = item.extract().map_err(|_| {
            PyTypeError::new_err(format!("a proposition name must be a str, not {item}"))
        })?;
        out.push(name);
    }
    Ok(out)
}

/// A simplified syntax tree over process-wide ids.
#[derive(Clone, PartialEq, Eq, Hash)]
enum Key {
    True,
    False,
    Prop(u32),
    NotProp(u32),
    And(Box<[u32]>),
    Or(Box<[u32]>),
    Next(u32),
    Until(u32, u32),
    WeakNext(u32),
    Release(u32, u32),
}

/// The process-wide interning table of simplified formulas.
struct Interner {
    keys: HashMap<Key, u32>,
    names: HashMap<String, u32>,
}

impl Interner {
    fn intern(&mut self, key: Key) -> u32 {
        let n = self.keys.len() as u32;
        *self.keys.entry(key).or_insert(n)
    }

    fn name(&mut self, s: &str) -> u32 {
        if let Some(&i) = self.names.get(s) {
            return i;
        }
        let i = self.names.len() as u32;
        self.names.insert(s.to_string(), i);
        i
    }
}

static INTERNER: LazyLock<Mutex<Interner>> = LazyLock::new(|| {
    let mut t = Interner {
        keys: HashMap::new(),
        names: HashMap::new(),
    };
    t.intern(Key::True);
    t.intern(Key::False);
    Mutex::new(t)
});

const GID_TRUE: u32 = 0;
const GID_FALSE: u32 = 1;

/// An LTL formula, simplified: co-safe (the default) or LTLf.
///
/// ``Formula(text, props=None, semantics="cosafe")`` parses ``text`` in Spot's
/// syntax exactly as ``lpopl ltl parse`` does (``!``, ``&``, ``|``, ``->``,
/// ``<->``, ``xor``, ``X``, ``F``, ``U``, ``M``, ``true``/``false``; ``G``, ``R``,
/// ``W``, ``WX`` and negated temporal subformulas are not co-safe) and simplifies
/// it. With ``semantics="ltlf"`` it is read over finite traces (``--semantics
/// ltlf``): every operator, ``X`` strong next, ``WX`` weak next; a formula no
/// finite trace satisfies raises ``LtlError``. Without ``props`` the
/// propositions are the names the formula uses; with ``props`` (an iterable of
/// names) any other name is an error, as with ``--props``. Raises ``LtlError``.
///
/// ``str(f)`` is the simplified formula as the CLI prints it. ``==`` and ``hash`` are
/// by the simplified formula, process-wide: ``Formula("a & b") == Formula("b & a")``
/// although each prints its members in its own order. Propositions compare by
/// name: ``a`` is not ``got_wood`` (only the craft world's tasks read one-letter
/// aliases), and formulas of the two semantics are never equal. Formulas are
/// immutable, hashable and picklable.
#[pyclass(frozen, module = "lpopl")]
pub struct Formula {
    lineage: Shared,
    id: FormulaId,
    gid: u32,
    text: String,
    semantics: Semantics,
}

/// Reads a `semantics=` argument.
pub fn semantics_arg(s: Option<&str>) -> PyResult<Semantics> {
    s.map_or(Ok(Semantics::Cosafe), |s| {
        s.parse().map_err(PyValueError::new_err)
    })
}

impl Formula {
    /// The formula `id` of the locked lineage `l` (which is `shared`).
    pub fn make(shared: &Shared, l: &mut Lineage, id: FormulaId) -> Formula {
        let gid = l.gid(&mut lock(&INTERNER), id);
        Formula {
            lineage: shared.clone(),
            id,
            gid,
            text: l.store.display(id, &l.vocab).to_string(),
            semantics: l.store.semantics(),
        }
    }

    /// Parses `text` into a new lineage.
    pub fn parse(
        py: Python<'_>,
        text: &str,
        props: Option<Vec<String>>,
        semantics: Semantics,
    ) -> PyResult<Formula> {
        let mut store = Store::with_semantics(semantics);
        let closed = props.is_some();
        let mut vocab = match props {
            Some(names) => Vocab::from_pairs(names.iter().map(|s| (s.as_str(), None)))
                .map_err(|e| PyValueError::new_err(format!("bad props: {e}")))?,
            None => Vocab::new(),
        };
        let id = if closed {
            parse_formula(text, &mut Names::Known(&vocab), &mut store)
        } else {
            parse_formula(text, &mut Names::Infer(&mut vocab), &mut store)
        }
        .map_err(|e| errors::ltl_error(py, &e, None))?;
        let shared = Lineage::new(store, vocab, closed);
        let mut l = lock(&shared);
        Ok(Formula::make(&shared, &mut l, id))
    }

    pub fn lineage(&self) -> &Shared {
        &self.lineage
    }

    pub fn id(&self) -> FormulaId {
        self.id
    }

    pub fn text(&self) -> &str {
        &self.text
    }
}

#[pymethods]
impl Formula {
    #[new]
    #[pyo3(signature = (text, props=None, semantics=None))]
    fn py_new(
        py: Python<'_>,
        text: &str,
        props: Option<&Bound<'_, PyAny>>,
        semantics: Option<&str>,
    ) -> PyResult<Formula> {
        let props = props.map(names_of).transpose()?;
        Formula::parse(py, text, props, semantics_arg(semantics)?)
    }

    /// How the formula is read: ``"cosafe"`` or ``"ltlf"``.
    #[getter]
    fn semantics(&self) -> &'static str {
        self.semantics.name()
    }

    /// The propositions the formula mentions (a frozenset of names).
    #[getter]
    fn props<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyFrozenSet>> {
        let names: Vec<String> = {
            let l = lock(&self.lineage);
            let props = l.store.props(self.id);
            props.props().map(|p| l.vocab.name(p).to_string()).collect()
        };
        PyFrozenSet::new(py, names)
    }

    /// Whether the formula is ``true`` (satisfied).
    #[getter]
    fn is_true(&self) -> bool {
        self.gid == GID_TRUE
    }

    /// Whether the formula is ``false`` (falsified).
    #[getter]
    fn is_false(&self) -> bool {
        self.gid == GID_FALSE
    }

    /// The number of nodes of the formula as a tree.
    #[getter]
    fn size(&self) -> u32 {
        lock(&self.lineage).store.size(self.id)
    }

    /// prog(labels, f), LTL progression (Bacchus & Kabanza) over one label, as
    /// ``lpopl ltl progress``.
    ///
    /// ``labels``: the propositions true in the state, an iterable of names or a
    /// comma-separated string (``"a,b"``; ``""`` for none). A name the formula does
    /// not mention is fine: it is simply not one of its props. A string that cannot
    /// name a proposition (``"F"``, ``"1x"``) raises ``ValueError``, as does, for a
    /// formula with a closed vocabulary (``props=`` or the craft world's), a name
    /// outside it.
    fn progress(&self, labels: &Bound<'_, PyAny>) -> PyResult<Formula> {
        let names = names_of(labels)?;
        let mut l = lock(&self.lineage);
        let label = l.label(&names)?;
        let g = l.store.progress(self.id, label);
        Ok(Formula::make(&self.lineage, &mut l, g))
    }

    fn __str__(&self) -> &str {
        &self.text
    }

    fn __repr__(&self) -> String {
        format!("Formula('{}')", self.text)
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<Formula>()
            .is_ok_and(|o| o.get().gid == self.gid && o.get().semantics == self.semantics)
    }

    fn __ne__(&self, other: &Bound<'_, PyAny>) -> bool {
        !self.__eq__(other)
    }

    fn __hash__(&self) -> u64 {
        // Mixed so that ids do not collide with small ints' hashes.
        let ltlf = (self.semantics == Semantics::Ltlf) as u64;
        (self.gid as u64 ^ 0x6c70_6f70_6c00_0000 ^ ltlf << 40).wrapping_mul(0x9e37_79b9_7f4a_7c15)
            >> 1
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let props: Option<Vec<String>> = {
            let l = lock(&self.lineage);
            l.closed.then(|| {
                l.vocab
                    .props()
                    .map(|p| l.vocab.name(p).to_string())
                    .collect()
            })
        };
        let cls = py.get_type::<Formula>();
        (cls, (self.text.as_str(), props, self.semantics.name())).into_pyobject(py)
    }
}

/// A formula argument: a `Formula`, or a string parsed as `Formula(text)`, under `semantics` (a string is read under it; a `Formula`
/// must have it), or, without, a `Formula` as it is and a string as co-safe.
pub fn formula_arg_with(
    py: Python<'_>,
    f: &Bound<'_, PyAny>,
    semantics: Option<Semantics>,
) -> PyResult<Py<Formula>> {
    if let Ok(f) = f.cast::<Formula>() {
        if let Some(s) = semantics.filter(|&s| s != f.get().semantics) {
            return Err(PyValueError::new_err(format!(
                "the formula `{}` is {}, not {s}",
                f.get().text,
                f.get().semantics
            )));
        }
        return Ok(f.clone().unbind());
    }
    if let Ok(s) = f.cast::<PyString>() {
        let sem = semantics.unwrap_or_default();
        return Py::new(py, Formula::parse(py, &s.to_cow()?, None, sem)?);
    }
    Err(PyTypeError::new_err(format!(
        "expected a Formula or a formula string, not {}",
        f.get_type().name()?
    )))
}

/// What `check` says about a finite trace, as ``lpopl ltl check --json``.
///
/// ``status`` is ``"satisfied"``, ``"falsified"`` or ``"pending"``; ``step`` the
/// number of labels consumed when the formula became true or false (None when
/// pending); ``formula`` the formula after the trace.
#[pyclass(frozen, module = "lpopl", name = "Check")]
pub struct CheckResult {
    /// ``"satisfied"``, ``"falsified"`` or ``"pending"``.
    #[pyo3(get)]
    status: &'static str,
    /// The number of labels consumed when the formula became true or false; None
    /// when pending.
    #[pyo3(get)]
    step: Option<usize>,
    /// The formula after the trace.
    #[pyo3(get)]
    formula: Py<Formula>,
}

#[pymethods]
impl CheckResult {
    fn __repr__(&self) -> String {
        let step = self
            .step
            .map_or_else(|| "None".to_string(), |s| s.to_string());
        format!(
            "Check(status='{}', step={step}, formula={})",
            self.status,
            self.formula.get().__repr__()
        )
    }
}

/// Says whether a finite trace satisfies, falsifies or leaves pending a formula,
/// as ``lpopl ltl check``: progresses ``formula`` (a Formula or a string) through
/// the labels of ``trace`` in turn, stopping at the step that settles it.
/// Co-safe, that is when it progresses to true or false; under LTLf
/// (``semantics="ltlf"``, or a Formula read so), it is satisfied at the first
/// step at which the trace so far, as a whole finite trace, satisfies it, and
/// falsified at the first step after which no continuation can.
///
/// ``trace``: a list of labels, each an iterable of names or a comma-separated
/// string; or one string of labels separated by ``;`` (the CLI's ``--trace``,
/// ``"a;;b"``).
#[pyfunction]
#[pyo3(signature = (formula, trace, semantics=None))]
fn check(
    py: Python<'_>,
    formula: &Bound<'_, PyAny>,
    trace: &Bound<'_, PyAny>,
    semantics: Option<&str>,
) -> PyResult<CheckResult> {
    let sem = semantics.map(|s| semantics_arg(Some(s))).transpose()?;
    let f = formula_arg_with(py, formula, sem)?;
    let f = f.get();
    let steps: Vec<Vec<String>> = if let Ok(s) = trace.cast::<PyString>() {
        let s = s.to_cow()?;
        s.split(';')
            .map(|step| names_of(PyString::new(py, step).as_any()))
            .collect::<PyResult<_>>()?
    } else {
        let mut steps = Vec::new();
        for step in trace.try_iter()? {
            steps.push(names_of(&step?)?);
        }
        steps
    };
    let (consumed, made) = {
        let mut l = lock(f.lineage());
        let labels = steps
            .iter()
            .map(|names| l.label(names))
            .collect::<PyResult<Vec<_>>>()?;
        let r = l.store.check_trace(f.id(), &labels, SAT_BUDGET);
        let g = match r {
            TraceStatus::Satisfied(_) => Store::TRUE,
            TraceStatus::Falsified(_) => Store::FALSE,
            TraceStatus::Pending(g) => g,
        };
        (r, Formula::make(f.lineage(), &mut l, g))
    };
    let (status, step) = (consumed.name(), consumed.step());
    let formula = Py::new(py, made)?;
    Ok(CheckResult {
        status,
        step,
        formula,
    })
}

/// Loads a task set (`spec`: a built-in name or a file) with its vocabulary
/// inferred, as `lpopl ltl subtasks` does.
fn load_set(py: Python<'_>, spec: &str, semantics: Semantics) -> PyResult<TaskSet> {
    TaskSet::load_with(spec, None, semantics).map_err(|e| errors::task_error(py, &e))
}

/// The formulas of a task set as a new lineage.
fn set_formulas(set: TaskSet) -> Vec<Formula> {
    let fs = set.formulas();
    let shared = Lineage::new(set.store, set.vocab, false);
    let mut l = lock(&shared);
    fs.iter()
        .map(|&f| Formula::make(&shared, &mut l, f))
        .collect()
}

/// The tasks of a set as a list of Formula: ``spec`` is ``"sequence"``,
/// ``"interleaving"``, ``"safety"`` (the paper's sets, ``tasks/`` in the
/// repository) or the path of a task file (one formula per line, ``#`` starts a
/// comment). The propositions are the names the formulas use, as with
/// ``lpopl ltl subtasks``. Raises ``LtlError`` (with ``line``) for a bad formula,
/// ``FileNotFoundError`` for a missing file. ``semantics``: ``"cosafe"`` or
/// ``"ltlf"``, as ``Formula`` [default: ``"cosafe"``].
#[pyfunction]
#[pyo3(signature = (spec, semantics=None))]
fn task_set(py: Python<'_>, spec: &str, semantics: Option<&str>) -> PyResult<Vec<Formula>> {
    Ok(set_formulas(load_set(py, spec, semantics_arg(semantics)?)?))
}

/// The short names of a set's tasks (the first word of each line's comment, else
/// ``task<i>``), as in the header of ``curve.csv``: ``plank``, ``stick``, ... for
/// the sequence set.
#[pyfunction]
fn task_names(py: Python<'_>, spec: &str) -> PyResult<Vec<String>> {
    // Names come from comments, whatever the semantics; LTLf reads every set.
    let set =
        load_set(py, spec, Semantics::Ltlf).or_else(|_| load_set(py, spec, Semantics::Cosafe))?;
    Ok((0..set.tasks.len()).map(|i| set.task_name(i)).collect())
}

/// Φ⁺, the sub-tasks of a task list (the paper's Algorithm 2, merged by the
/// minimised automaton), in the order and with the formulas of
/// ``lpopl ltl subtasks --json``: every formula progressed over every label of its
/// propositions to a fixed point, true and false left out.
///
/// ``formulas``: an iterable of Formula or strings, or one string naming a task set
/// (``"sequence"``, ...) or a task file. Formulas built in one store (a
/// ``task_set``, or progressions of one ``Formula``) are extracted in a copy of it,
/// exactly as the CLI does; others are re-parsed together into a fresh store.
/// ``semantics``: how strings and task sets are read (``"cosafe"`` or
/// ``"ltlf"``); Formula arguments must have it [default: theirs, else co-safe].
/// Under LTLf a sub-task is satisfied on the step whose trace satisfies it; one
/// that any next step satisfies is ``WX false``.
#[pyfunction]
#[pyo3(signature = (formulas, semantics=None))]
fn subtasks(
    py: Python<'_>,
    formulas: &Bound<'_, PyAny>,
    semantics: Option<&str>,
) -> PyResult<Vec<Formula>> {
    let sem = semantics.map(|s| semantics_arg(Some(s))).transpose()?;
    let (store, vocab, tasks) = if let Ok(s) = formulas.cast::<PyString>() {
        let set = load_set(py, &s.to_cow()?, sem.unwrap_or_default())?;
        let fs = set.formulas();
        (set.store, set.vocab, fs)
    } else {
        let mut fs: Vec<Py<Formula>> = Vec::new();
        for f in formulas.try_iter()? {
            fs.push(formula_arg_with(py, &f?, sem)?);
        }
        let one = fs
            .first()
            .map(|f| f.get().lineage().clone())
            .filter(|first| fs.iter().all(|f| Arc::ptr_eq(f.get().lineage(), first)));
        match one {
            Some(shared) => {
                let l = lock(&shared);
                let ids = fs.iter().map(|f| f.get().id()).collect();
                (l.store.clone(), l.vocab.clone(), ids)
            }
            None => {
                let text: String = fs.iter().map(|f| format!("{}\n", f.get().text())).collect();
                let s = fs
                    .first()
                    .map_or(sem.unwrap_or_default(), |f| f.get().semantics);
                same_semantics(&fs, s)?;
                let set = TaskSet::parse_with("formulas", &text, None, s)
                    .map_err(|e| errors::task_error(py, &e))?;
                let ids = set.formulas();
                (set.store, set.vocab, ids)
            }
        }
    };
    let (store, vocab, states) = py
        .detach(move || -> Result<_, lpopl::ltl::AutomatonError> {
            let mut store = store;
            let a = Automaton::build(&mut store, &vocab, &tasks, &Alphabet::AllLabels)?;
            let states: Vec<FormulaId> = a.subtasks().map(|q| a.states()[q].formula).collect();
            Ok((store, vocab, states))
        })
        .map_err(|e| errors::automaton_error(&e))?;
    let shared = Lineage::new(store, vocab, false);
    let mut l = lock(&shared);
    Ok(states
        .iter()
        .map(|&f| Formula::make(&shared, &mut l, f))
        .collect())
}

/// Formulas of one call must share a semantics.
fn same_semantics(fs: &[Py<Formula>], s: Semantics) -> PyResult<()> {
    match fs.iter().find(|f| f.get().semantics != s) {
        Some(f) => Err(PyValueError::new_err(format!(
            "the formulas mix semantics: `{}` is {}, others {s}",
            f.get().text,
            f.get().semantics
        ))),
        None => Ok(()),
    }
}

/// The names of the built-in task sets.
const TASK_SETS: [&str; 3] = ["sequence", "interleaving", "safety"];

/// A test-only hook: panics while holding the interner's lock, so a test can check that a
/// Rust panic reaches Python as an exception and leaves the tables usable. Only built with
/// the `test-hooks` feature (CI builds its test wheel with it); never in a released wheel.
#[cfg(feature = "test-hooks")]
#[pyfunction]
fn _panic_for_tests() {
    let _guard = lock(&INTERNER);
    panic!("a deliberate panic, to test that it becomes a Python exception");
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Formula>()?;
    m.add_class::<CheckResult>()?;
    m.add_function(wrap_pyfunction!(check, m)?)?;
    m.add_function(wrap_pyfunction!(task_set, m)?)?;
    m.add_function(wrap_pyfunction!(task_names, m)?)?;
    m.add_function(wrap_pyfunction!(subtasks, m)?)?;
    #[cfg(feature = "test-hooks")]
    m.add_function(wrap_pyfunction!(_panic_for_tests, m)?)?;
    m.add("TASK_SETS", PyTuple::new(m.py(), TASK_SETS)?)?;
    Ok(())
}
