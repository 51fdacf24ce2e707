//! The run folder on disk: its life in a run (`RunFolder::claim`, then the
//! training loop's writers `RunHooks`, then `RunHooks::finish`), its checkpoint format, its lock, atomic writes,
//! the settings clash check, and the default folder of a configuration.

use std::fs;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};

use crate::algo::{self, Tasks, TestPoint};
use crate::checkpoint as ck;
use crate::run::differences;
use crate::run::{
    RunConfig, Summary, CHECKPOINT_FILE, CONFIG_FILE, CURVE_FILE, LOCK_FILE, SUMMARY_FILE,
};

/// Whether the run folder `out` holds a run, finished or not, with other settings
/// than `written` (what a run writes, [`super::agents::config_to_write`]). `None`: no run there,
/// or one with these settings.
pub fn other_settings(out: &Path, written: &RunConfig) -> Option<Clash> {
    let path = out.join(CONFIG_FILE);
    let on_disk = fs::read_to_string(&path).ok()?;
    if on_disk == written.to_toml() {
        return None;
    }
    Some(match crate::run::Settings::from_file(&path).resolve() {
        Ok(theirs) => Clash::Differ(differences(&theirs, written)),
        Err(e) => Clash::Unreadable(e),
    })
}

/// How a run folder's settings clash with a run's ([`other_settings`]).
#[derive(Debug)]
pub enum Clash {
    /// The keys that differ, as `key: there → here` lines; none if the settings
    /// are the same, written differently.
    Differ(Vec<String>),
    /// Its `config.toml` does not read as settings (an older lpopl may have
    /// written it).
    Unreadable(crate::run::ConfigError),
}

impl std::fmt::Display for Clash {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Clash::Differ(d) if d.is_empty() => {
                f.write_str("the same settings written differently")
            }
            Clash::Differ(d) => write!(f, "there → here:\n  {}", d.join("\n  ")),
            Clash::Unreadable(e) => write!(f, "its config.toml is not readable as one ({e})"),
        }
    }
}

/// Writes `bytes` to `path` atomically (a temporary file, then a rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = path.with_extension("tmp");
    fs::write(&tmp, bytes).with_context(|| format!("cannot write {}", tmp.display()))?;
    fs::rename(&tmp, path)
        .with_context(|| format!("cannot rename {} to {}", tmp.display(), path.display()))
}

const CHECKPOINT_MAGIC: &[u8; 8] = b"LPOPLCK\0";
const CHECKPOINT_VERSION: u64 = 1;

/// FNV-1a over `bytes` (detects a corrupt checkpoint body).
fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// What a checkpoint holds besides the training state: what a run needs to
/// finish the run folder as an uninterrupted run would.
#[derive(Debug, Serialize, Deserialize)]
pub(crate) struct RunProgress {
    /// `config.toml` as written.
    pub(crate) config: String,
    /// Curve rows (after the header) written up to the checkpoint.
    pub(crate) rows: u64,
    pub(crate) steps_to_1: Option<u64>,
    /// The last test point (step, rewards).
    pub(crate) last: Option<(u64, Vec<f64>)>,
    /// The stage of the run (0 before the first arrival of tasks, 1 after it, …).
    #[serde(default)]
    pub(crate) stage: usize,
}

/// A checkpoint file: magic, version, body length, body checksum, body; the body
/// is the [`RunProgress`] then the training state.
pub(crate) fn encode_checkpoint(progress: &RunProgress, state: &[u8]) -> Result<Vec<u8>> {
    let mut body = Vec::with_capacity(state.len() + 1024);
    ck::put_json(&mut body, progress)?;
    ck::put_bytes(&mut body, state)?;
    let mut out = Vec::with_capacity(body.len() + 32);
    out.extend_from_slice(CHECKPOINT_MAGIC);
    out.extend_from_slice(&CHECKPOINT_VERSION.to_le_bytes());
    out.extend_from_slice(&(body.len() as u64).to_le_bytes());
    out.extend_from_slice(&fnv1a(&body).to_le_bytes());
    out.extend_from_slice(&body);
    Ok(out)
}

/// Reads a checkpoint file; any defect is an error (never a panic).
pub(crate) fn decode_checkpoint(
    bytes: &[u8],
) -> std::result::Result<(RunProgress, Vec<u8>), String> {
    if bytes.len() < 32 || &bytes[..8] != CHECKPOINT_MAGIC {
        return Err("not a checkpoint (bad magic or too short)".into());
    }
    let word = |i: usize| u64::from_le_bytes(bytes[i..i + 8].try_into().expect("8 bytes"));
    if word(8) != CHECKPOINT_VERSION {
        return Err(format!(
            "checkpoint version {} (expected {CHECKPOINT_VERSION})",
            word(8)
        ));
    }
    let body = &bytes[32..];
    if word(16) != body.len() as u64 {
        return Err(format!(
            "truncated checkpoint ({} of {} bytes)",
            body.len(),
            word(16)
        ));
    }
    if word(24) != fnv1a(body) {
        return Err("corrupt checkpoint (checksum mismatch)".into());
    }
    let mut r = body;
    let progress: RunProgress = ck::get_json(&mut r).map_err(|e| e.to_string())?;
    let state = ck::get_bytes(&mut r, u64::MAX).map_err(|e| e.to_string())?;
    Ok((progress, state))
}

/// Writes `bytes` to `path` through `path.tmp`, synced, then a rename.
pub fn write_synced(path: &Path, bytes: &[u8]) -> Result<()> {
    let mut name = path.as_os_str().to_owned();
    name.push(".tmp");
    let tmp = PathBuf::from(name);
    let mut f =
        fs::File::create(&tmp).with_context(|| format!("cannot create {}", tmp.display()))?;
    f.write_all(bytes)
        .and_then(|()| f.sync_all())
        .with_context(|| format!("cannot write {}", tmp.display()))?;
    fs::rename(&tmp, path)
        .with_context(|| format!("cannot rename {} to {}", tmp.display(), path.display()))
}

/// The first `1 + rows` lines of `curve.csv` (header and rows), if it has them.
pub(crate) fn curve_prefix(path: &Path, rows: u64) -> Option<String> {
    let text = fs::read_to_string(path).ok()?;
    let mut end = 0;
    for _ in 0..=rows {
        let nl = text[end..].find('\n')?;
        end += nl + 1;
    }
    Some(text[..end].to_string())
}

/// What a run writes into its folder besides the curve's rows, and how it
/// treats a folder that holds a run already ([`RunFolder::claim`]).
pub(crate) struct RunFolder {
    /// The settings the run writes, and their text (`config.toml`).
    pub(crate) written: RunConfig,
    pub(crate) config_text: String,
    /// The names of the curve's task columns: every task of the run.
    pub(crate) task_names: Vec<String>,
    /// Task cells per curve row (tasks that have not arrived yet empty).
    pub(crate) columns: usize,
    /// Start afresh: ignore a checkpoint, and overwrite a run with other settings.
    pub(crate) fresh: bool,
    /// Set from elsewhere to stop the run after the step under way.
    pub(crate) stop: Option<Arc<AtomicBool>>,
}

/// What [`RunFolder::claim`] finds: a run done already, or the folder claimed
/// and the run started.
pub(crate) enum Claim<S, P> {
    /// A finished run with these settings, left as it is; its summary.
    Done(Summary),
    /// The folder's writers, and what the run started from.
    Claimed(RunHooks<P>, S),
}

impl RunFolder {
    /// Claims the run folder `out`, the whole of its start in one place. Unless
    /// `fresh`, a run with other settings there is an error that names them, and
    /// a finished one with these settings is [`Claim::Done`] (with a note on
    /// stderr). Else the folder is created, its lock taken (held until the
    /// writers are dropped), its summary removed, and the run `start`s: `Some`
    /// progress of a checkpoint resumed (whose curve is appended to), or `None`
    /// for a fresh start, whose old checkpoint goes and whose `config.toml` and
    /// curve header are written. `report` is told every test point.
    pub(crate) fn claim<S, P>(
        self,
        out: &Path,
        report: P,
        start: impl FnOnce() -> Result<(Option<RunProgress>, S)>,
    ) -> Result<Claim<S, P>> {
        if !self.fresh {
            if let Some(done) = existing_run(out, &self.written)? {
                eprintln!(
                    "{}: this run is done already (summary.json, same settings); nothing to do",
                    out.display()
                );
                return Ok(Claim::Done(done));
            }
        }
        fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
        let lock = lock_run_folder(out)?;
        let _ = fs::remove_file(out.join(SUMMARY_FILE));
        let (resumed, started) = start()?;
        let curve = self.open_curve(out, resumed.is_some())?;
        let progress = resumed.unwrap_or_else(|| RunProgress {
            config: self.config_text.clone(),
            rows: 0,
            steps_to_1: None,
            last: None,
            stage: 0,
        });
        let hooks = RunHooks {
            out: out.to_path_buf(),
            _lock: lock,
            curve: BufWriter::new(curve),
            progress,
            report,
            stop: self.stop,
            columns: self.columns,
        };
        Ok(Claim::Claimed(hooks, started))
    }

    /// Opens `curve.csv` to append to (a resumed run) or writes `config.toml` and
    /// the curve's header (a fresh one, whose old checkpoint goes).
    fn open_curve(&self, out: &Path, resumed: bool) -> Result<fs::File> {
        let curve_path = out.join(CURVE_FILE);
        if resumed {
            return fs::OpenOptions::new()
                .append(true)
                .open(&curve_path)
                .with_context(|| format!("cannot open {}", curve_path.display()));
        }
        let _ = fs::remove_file(out.join(CHECKPOINT_FILE));
        write_atomic(&out.join(CONFIG_FILE), self.config_text.as_bytes())?;
        let mut f = fs::File::create(&curve_path)
            .with_context(|| format!("cannot create {}", curve_path.display()))?;
        writeln!(f, "step,{},mean", self.task_names.join(","))?;
        Ok(f)
    }
}

/// The run folder's writers, called by the training loop: a curve row per test,
/// a checkpoint when the loop says.
pub(crate) struct RunHooks<P> {
    out: PathBuf,
    /// The folder's lock ([`lock_run_folder`]), held while the run writes it.
    _lock: fs::File,
    curve: BufWriter<fs::File>,
    /// The run's progress; the stages set its stage as they begin.
    pub(crate) progress: RunProgress,
    report: P,
    stop: Option<Arc<AtomicBool>>,
    /// Task columns of the curve: every task of the run, those that have not
    /// arrived yet empty.
    columns: usize,
}

impl<P> RunHooks<P> {
    /// Flushes the curve and finishes the folder: `end` makes the run's summary
    /// from its progress at the end (and may write into the folder first, as a
    /// saved agent does); it is written as `summary.json`, atomically (its
    /// presence marks the run done), the checkpoint removed, and it is returned.
    pub(crate) fn finish(
        mut self,
        end: impl FnOnce(RunProgress, &Path) -> Result<Summary>,
    ) -> Result<Summary> {
        self.curve.flush()?;
        let out = &self.out;
        let summary = end(self.progress, out)?;
        write_atomic(
            &out.join(SUMMARY_FILE),
            serde_json::to_string_pretty(&summary)?.as_bytes(),
        )?;
        let _ = fs::remove_file(out.join(CHECKPOINT_FILE));
        Ok(summary)
    }
}

impl<P: FnMut(&TestPoint)> algo::Hooks for RunHooks<P> {
    fn on_test(&mut self, point: &TestPoint) -> Result<()> {
        let mut cells: Vec<String> = point.rewards.iter().map(|r| format!("{r:.6}")).collect();
        cells.resize(self.columns.max(cells.len()), String::new());
        writeln!(
            self.curve,
            "{},{},{:.6}",
            point.step,
            cells.join(","),
            point.mean()
        )?;
        self.curve.flush()?;
        self.progress.rows += 1;
        if self.progress.steps_to_1.is_none() && point.mean() >= 1.0 - 1e-9 {
            self.progress.steps_to_1 = Some(point.step);
        }
        (self.report)(point);
        self.progress.last = Some((point.step, point.rewards.clone()));
        Ok(())
    }

    fn on_checkpoint(&mut self, _step: u64, state: &[u8]) -> Result<()> {
        // The curve rows the checkpoint counts must survive a power loss too.
        self.curve.get_ref().sync_data()?;
        let path = self.out.join(CHECKPOINT_FILE);
        write_synced(&path, &encode_checkpoint(&self.progress, state)?)
    }

    fn should_stop(&mut self) -> bool {
        self.stop
            .as_ref()
            .is_some_and(|s| s.load(Ordering::Relaxed))
    }
}

/// Takes the run folder's lock file, held until the returned file is dropped (or
/// the process ends, however it ends), so that two processes never train into one
/// folder: a second `lpopl train` or `lpopl reproduce` on it fails at once.
pub(crate) fn lock_run_folder(out: &Path) -> Result<fs::File> {
    let path = out.join(LOCK_FILE);
    let file = fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .with_context(|| format!("cannot open {}", path.display()))?;
    match file.try_lock() {
        Ok(()) => Ok(file),
        Err(fs::TryLockError::WouldBlock) => anyhow::bail!(
            "{} is in use: another process is training into it (wait for it, or stop it)",
            out.display()
        ),
        Err(fs::TryLockError::Error(e)) => {
            Err(e).with_context(|| format!("cannot lock {}", path.display()))
        }
    }
}

/// What `out` holds of an earlier run: `Ok(Some(summary))` for a finished run with
/// the settings `written`, `Ok(None)` for no run or an unfinished one with these
/// settings (to resume), and an error naming the differences for a run with other
/// settings.
pub(crate) fn existing_run(out: &Path, written: &RunConfig) -> Result<Option<Summary>> {
    let finished = out.join(SUMMARY_FILE);
    if let Some(clash) = other_settings(out, written) {
        let what = if finished.exists() {
            "a finished run"
        } else {
            "an unfinished run"
        };
        anyhow::bail!(
            "{} holds {what} with other settings; {clash}\n\
             (use --fresh to overwrite it, or another --out)",
            out.display()
        );
    }
    if !finished.exists() {
        return Ok(None);
    }
    let text = fs::read_to_string(&finished)
        .with_context(|| format!("cannot read {}", finished.display()))?;
    match serde_json::from_str(&text) {
        Ok(summary) => Ok(Some(summary)),
        // A damaged summary: the run is redone (its checkpoint is gone).
        Err(_) => Ok(None),
    }
}

/// The default run folder of a configuration: `runs/<tasks>/<algo>/map<m>/seed<s>`.
pub fn default_out(cfg: &RunConfig) -> PathBuf {
    let tasks = match &cfg.tasks {
        Tasks::Set(t) => Path::new(t)
            .file_stem()
            .map_or_else(|| t.clone(), |s| s.to_string_lossy().into_owned()),
        Tasks::Formulas(_) => "tasks".into(),
    };
    let map = Path::new(&cfg.map)
        .file_stem()
        .map_or_else(|| cfg.map.clone(), |s| s.to_string_lossy().into_owned());
    PathBuf::from("runs")
        .join(tasks)
        .join(cfg.algo.name())
        .join(format!("map{map}"))
        .join(format!("seed{}", cfg.train.seed))
}
