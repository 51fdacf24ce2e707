//! Reading run folders back, and the summary table of `lpopl report`.
//!
//! A run folder is `DIR/<tasks>/<algo>/map<m>/seed<s>/` with `curve.csv` (header
//! `step,<task>…,mean`, rows appended as training goes) and, once the run is done,
//! `summary.json`. A run without `summary.json` is *in progress*: its partial curve
//! is used, and its final score is the last mean on the curve. Folders that do not
//! follow the layout are ignored; run folders whose files cannot be read become
//! warnings, never errors.
//!
//! Statistics: percentiles interpolate linearly between order statistics (numpy's
//! default), so the median of 1, 2, 3, 4 is 2.5. "Steps to 0.9" is, per run, the
//! first test step whose mean is at least 0.9; runs that never get there count as
//! infinitely slow, and a group whose median is infinite shows `—`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use thiserror::Error;

use crate::run::CURVE_FILE;
use crate::run::{Summary, ALGOS, CONFIG_FILE, EXPERIMENTS, SUMMARY_FILE};

/// The score that counts as "learnt" for the steps-to-threshold column.
pub const THRESHOLD: f64 = 0.9;

/// Why a run folder could not be read.
#[derive(Debug, Error)]
pub enum ReadError {
    /// A file could not be read.
    #[error("cannot read {path}: {cause}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause (in the message, so not also the error's `source`).
        cause: std::io::Error,
    },
    /// `curve.csv` is malformed.
    #[error("{path}:{line}: {reason}")]
    Curve {
        /// The file.
        path: PathBuf,
        /// The 1-based line.
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// `summary.json` is malformed.
    #[error("{path}: {cause}")]
    Summary {
        /// The file.
        path: PathBuf,
        /// The cause (in the message, so not also the error's `source`).
        cause: serde_json::Error,
    },
    /// The run has neither a summary nor any test point yet.
    #[error("{0}: no results yet")]
    NoData(PathBuf),
}

/// A learning curve: the mean normalised reward at each test step.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Curve {
    /// The task names of the header, in order.
    pub tasks: Vec<String>,
    /// The training steps of the test points, increasing.
    pub steps: Vec<u64>,
    /// The mean normalised reward over the tasks at each test point.
    pub mean: Vec<f64>,
}

impl Curve {
    /// Parses the text of a `curve.csv`. A last line without its newline is a row
    /// still being written and is ignored if it does not parse; any other bad row
    /// is an error. A task's cell is empty before the task arrived
    /// (`[[train.arrivals]]`); only the step and the mean are read.
    pub fn parse(text: &str, path: &Path) -> Result<Curve, ReadError> {
        let bad = |line: usize, reason: String| ReadError::Curve {
            path: path.to_path_buf(),
            line,
            reason,
        };
        let mut lines = text.split_inclusive('\n').enumerate();
        let Some((_, header)) = lines.next() else {
            return Ok(Curve::default());
        };
        if !header.ends_with('\n') {
            // The header itself is still being written.
            return Ok(Curve::default());
        }
        let cols: Vec<&str> = header.trim_end().split(',').map(str::trim).collect();
        if cols.len() < 2 || cols[0] != "step" || cols[cols.len() - 1] != "mean" {
            return Err(bad(
                1,
                format!(
                    "header must be `step,<tasks>…,mean`, got `{}`",
                    header.trim_end()
                ),
            ));
        }
        let mut curve = Curve {
            tasks: cols[1..cols.len() - 1]
                .iter()
                .map(|s| s.to_string())
                .collect(),
            ..Curve::default()
        };
        for (i, raw) in lines {
            let complete = raw.ends_with('\n');
            let line = raw.trim_end();
            if line.is_empty() {
                continue;
            }
            match parse_row(line, cols.len()) {
                Ok((step, mean)) => {
                    if curve.steps.last().is_some_and(|&last| step <= last) {
                        return Err(bad(i + 1, format!("step {step} does not increase")));
                    }
                    curve.steps.push(step);
                    curve.mean.push(mean);
                }
                Err(_) if !complete => break,
                Err(reason) => return Err(bad(i + 1, reason)),
            }
        }
        Ok(curve)
    }

    /// The first test step whose mean reaches `threshold`.
    pub fn first_reaching(&self, threshold: f64) -> Option<u64> {
        self.steps
            .iter()
            .zip(&self.mean)
            .find(|(_, &m)| m >= threshold)
            .map(|(&s, _)| s)
    }

    /// The average of the means over the test points of the last `window` steps
    /// (those after the last step − `window`, and at least the last one): a
    /// steadier figure than the last test alone. `None` for an empty curve.
    pub fn mean_over_last(&self, window: u64) -> Option<f64> {
        let last = *self.steps.last()?;
        let from = self
            .steps
            .partition_point(|&s| s + window <= last)
            .min(self.steps.len() - 1);
        let tail = &self.mean[from..];
        Some(tail.iter().sum::<f64>() / tail.len() as f64)
    }

    /// The mean at the last test point, if any.
    pub fn last(&self) -> Option<f64> {
        self.mean.last().copied()
    }

    /// The value at `step`, carrying the last test point forward; `None` before
    /// the first test point.
    pub fn at(&self, step: u64) -> Option<f64> {
        match self.steps.partition_point(|&s| s <= step) {
            0 => None,
            i => Some(self.mean[i - 1]),
        }
    }
}

fn parse_row(line: &str, width: usize) -> Result<(u64, f64), String> {
    let fields: Vec<&str> = line.split(',').map(str::trim).collect();
    if fields.len() != width {
        return Err(format!("{} fields, header has {width}", fields.len()));
    }
    let step = fields[0]
        .parse::<u64>()
        .map_err(|_| format!("step `{}` is not an integer", fields[0]))?;
    let mean = fields[width - 1]
        .parse::<f64>()
        .map_err(|_| format!("mean `{}` is not a number", fields[width - 1]))?;
    if !mean.is_finite() {
        return Err(format!("mean `{}` is not finite", fields[width - 1]));
    }
    Ok((step, mean))
}

/// The random maps and the adversarial maps are reported apart, as in the paper.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum MapGroup {
    /// Maps 0–4.
    Random,
    /// Maps 5–9.
    Adversarial,
    /// Any other map number (not in the paper).
    Other,
    /// The layouts of the zones world (any number).
    Layouts,
}

impl MapGroup {
    /// The group of a map number.
    pub fn of(map: u32) -> MapGroup {
        match map {
            0..=4 => MapGroup::Random,
            5..=9 => MapGroup::Adversarial,
            _ => MapGroup::Other,
        }
    }

    /// A short label for tables and legends.
    pub fn label(self) -> &'static str {
        match self {
            MapGroup::Random => "random (0–4)",
            MapGroup::Adversarial => "adversarial (5–9)",
            MapGroup::Other => "other (10+)",
            MapGroup::Layouts => "zones layouts",
        }
    }
}

/// One run folder, read back.
#[derive(Clone, Debug, PartialEq)]
pub struct RunRecord {
    /// The task set (from the path).
    pub tasks: String,
    /// The algorithm (from the path).
    pub algo: String,
    /// The map (from the path).
    pub map: u32,
    /// The seed (from the path).
    pub seed: u32,
    /// The learning curve so far (possibly empty for a done run without a curve).
    pub curve: Curve,
    /// The summary, if the run is done.
    pub summary: Option<Summary>,
    /// The world (`world` in the run's `config.toml`; `craft` without one).
    pub world: String,
}

impl RunRecord {
    /// Whether the run is finished.
    pub fn is_done(&self) -> bool {
        self.summary.is_some()
    }

    /// The final score: the summary's if done, else the curve's last mean.
    pub fn final_score(&self) -> Option<f64> {
        self.summary
            .as_ref()
            .map(|s| s.final_score)
            .or_else(|| self.curve.last())
    }

    /// The map group: the craft world's by map number, or the zones world's
    /// layouts.
    pub fn group(&self) -> MapGroup {
        if self.world == "zones" {
            MapGroup::Layouts
        } else {
            MapGroup::of(self.map)
        }
    }

    /// Reads the run folder `dir` of the given coordinates.
    pub fn read(
        dir: &Path,
        tasks: &str,
        algo: &str,
        map: u32,
        seed: u32,
    ) -> Result<RunRecord, ReadError> {
        let summary_path = dir.join(SUMMARY_FILE);
        let summary = match std::fs::read_to_string(&summary_path) {
            Ok(text) => Some(serde_json::from_str::<Summary>(&text).map_err(|source| {
                ReadError::Summary {
                    path: summary_path.clone(),
                    cause: source,
                }
            })?),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
            Err(source) => {
                return Err(ReadError::Io {
                    path: summary_path,
                    cause: source,
                })
            }
        };
        let curve_path = dir.join(CURVE_FILE);
        let curve = match std::fs::read_to_string(&curve_path) {
            Ok(text) => Curve::parse(&text, &curve_path)?,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Curve::default(),
            Err(source) => {
                return Err(ReadError::Io {
                    path: curve_path,
                    cause: source,
                })
            }
        };
        if summary.is_none() && curve.steps.is_empty() {
            return Err(ReadError::NoData(dir.to_path_buf()));
        }
        // The world only labels the map group: an unreadable config.toml (the
        // run's own commands report it) reads as the craft world.
        let world = std::fs::read_to_string(dir.join(CONFIG_FILE))
            .ok()
            .and_then(|text| text.parse::<toml::Table>().ok())
            .and_then(|t| t.get("world").and_then(|w| w.as_str()).map(str::to_string))
            .unwrap_or_else(|| "craft".to_string());
        Ok(RunRecord {
            tasks: tasks.to_string(),
            algo: algo.to_string(),
            map,
            seed,
            curve,
            summary,
            world,
        })
    }
}

/// The runs found under a grid root, and what could not be read.
#[derive(Debug, Default)]
pub struct Loaded {
    /// The readable runs, ordered by task set, algorithm (paper order first), map
    /// and seed.
    pub runs: Vec<RunRecord>,
    /// One line per run folder that was skipped, saying why.
    pub warnings: Vec<String>,
}

fn sub_dirs(dir: &Path) -> Vec<(String, PathBuf)> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut out: Vec<(String, PathBuf)> = entries
        .filter_map(Result::ok)
        .filter(|e| e.path().is_dir()) // symbolic links to folders too
        .filter_map(|e| Some((e.file_name().into_string().ok()?, e.path())))
        .collect();
    out.sort();
    out
}

fn numbered(name: &str, prefix: &str) -> Option<u32> {
    name.strip_prefix(prefix)?.parse().ok()
}

/// The position of `name` in `order`, unknown names after known ones.
fn rank(order: &[&str], name: &str) -> usize {
    order.iter().position(|&o| o == name).unwrap_or(order.len())
}

/// A grid root to read, with an optional label: `DIR`, or `LABEL=DIR` to tell
/// grids of the same algorithms apart (their runs are then reported and drawn
/// as `<algo> (LABEL)`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Root {
    /// The label, if any.
    pub label: Option<String>,
    /// The grid root.
    pub dir: PathBuf,
}

impl std::str::FromStr for Root {
    type Err = std::convert::Infallible;

    fn from_str(s: &str) -> Result<Root, Self::Err> {
        Ok(match s.split_once('=') {
            Some((label, dir)) if !label.is_empty() && !label.contains('/') => Root {
                label: Some(label.to_string()),
                dir: PathBuf::from(dir),
            },
            _ => Root {
                label: None,
                dir: PathBuf::from(s),
            },
        })
    }
}

impl From<&Path> for Root {
    fn from(dir: &Path) -> Root {
        Root {
            label: None,
            dir: dir.to_path_buf(),
        }
    }
}

/// Reads the runs of several grid roots with [`load_runs`], in the order given
/// within each task set; a labelled root's algorithms are renamed
/// `<algo> (LABEL)`.
pub fn load_roots(roots: &[Root]) -> Result<Loaded, ReadError> {
    let mut all = Loaded::default();
    for root in roots {
        let mut loaded = load_runs(&root.dir)?;
        if let Some(label) = &root.label {
            for r in &mut loaded.runs {
                r.algo = format!("{} ({label})", r.algo);
            }
        }
        all.runs.append(&mut loaded.runs);
        all.warnings.append(&mut loaded.warnings);
    }
    // Stable: the roots keep their order within a task set.
    all.runs
        .sort_by_key(|r| (rank(&EXPERIMENTS, &r.tasks), r.tasks.clone()));
    Ok(all)
}

/// Reads every run folder `root/<tasks>/<algo>/map<m>/seed<s>/` that exists.
/// Fails only if `root` itself cannot be read.
pub fn load_runs(root: &Path) -> Result<Loaded, ReadError> {
    std::fs::read_dir(root).map_err(|source| ReadError::Io {
        path: root.to_path_buf(),
        cause: source,
    })?;
    let mut loaded = Loaded::default();
    for (tasks, tasks_dir) in sub_dirs(root) {
        for (algo, algo_dir) in sub_dirs(&tasks_dir) {
            for (map_name, map_dir) in sub_dirs(&algo_dir) {
                let Some(map) = numbered(&map_name, "map") else {
                    continue;
                };
                for (seed_name, seed_dir) in sub_dirs(&map_dir) {
                    let Some(seed) = numbered(&seed_name, "seed") else {
                        continue;
                    };
                    match RunRecord::read(&seed_dir, &tasks, &algo, map, seed) {
                        Ok(run) => loaded.runs.push(run),
                        Err(e) => loaded.warnings.push(format!("skipping run: {e}")),
                    }
                }
            }
        }
    }
    fn key(r: &RunRecord) -> (usize, &str, usize, &str, u32, u32) {
        let (tasks, algo) = (r.tasks.as_str(), r.algo.as_str());
        (
            rank(&EXPERIMENTS, tasks),
            tasks,
            rank(&ALGOS, algo),
            algo,
            r.map,
            r.seed,
        )
    }
    loaded.runs.sort_by(|a, b| key(a).cmp(&key(b)));
    Ok(loaded)
}

/// The `q`-quantile (0 ≤ q ≤ 1) of sorted values, interpolating linearly;
/// `None` for no values. Infinite values are allowed.
pub fn quantile(sorted: &[f64], q: f64) -> Option<f64> {
    if sorted.is_empty() {
        return None;
    }
    let pos = q.clamp(0.0, 1.0) * (sorted.len() - 1) as f64;
    let lo = pos.floor() as usize;
    let hi = pos.ceil() as usize;
    let frac = pos - lo as f64;
    if lo == hi || frac == 0.0 {
        return Some(sorted[lo]);
    }
    if sorted[hi].is_infinite() {
        return Some(sorted[hi]);
    }
    Some(sorted[lo] + (sorted[hi] - sorted[lo]) * frac)
}

/// One row of the report: an algorithm on a task set and a map group.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// The task set.
    pub tasks: String,
    /// The map group.
    pub group: MapGroup,
    /// The algorithm.
    pub algo: String,
    /// Median final score over maps × seeds.
    pub median: f64,
    /// 25th percentile of the final score.
    pub p25: f64,
    /// 75th percentile of the final score.
    pub p75: f64,
    /// Median over the runs of their mean score over the last [`WINDOW`] steps.
    pub last_window: f64,
    /// Median of the first step reaching [`THRESHOLD`]; `None` if more than half
    /// the runs never reach it.
    pub steps_to_threshold: Option<f64>,
    /// Sum of the runs' wall-clock seconds (done runs only).
    pub seconds: f64,
    /// Runs in the row.
    pub runs: usize,
    /// Of which still in progress.
    pub in_progress: usize,
}

/// The steps at the end of a run over which [`Row::last_window`] averages.
pub const WINDOW: u64 = 20_000;

/// Groups runs by (task set, map group, algorithm) and summarises each group.
/// Algorithms keep the order in which `runs` first has them.
pub fn summarise(runs: &[RunRecord]) -> Vec<Row> {
    let first = |algo: &str| runs.iter().position(|r| r.algo == algo).unwrap_or(0);
    let mut keys: Vec<(usize, &str, MapGroup, usize, &str)> = runs
        .iter()
        .map(|r| {
            (
                rank(&EXPERIMENTS, &r.tasks),
                r.tasks.as_str(),
                r.group(),
                first(&r.algo),
                r.algo.as_str(),
            )
        })
        .collect();
    keys.sort();
    keys.dedup();
    keys.into_iter()
        .map(|(_, tasks, group, _, algo)| {
            let members: Vec<&RunRecord> = runs
                .iter()
                .filter(|r| r.tasks == tasks && r.group() == group && r.algo == algo)
                .collect();
            let mut scores: Vec<f64> = members.iter().filter_map(|r| r.final_score()).collect();
            scores.sort_by(f64::total_cmp);
            let mut reach: Vec<f64> = members
                .iter()
                .map(|r| {
                    r.curve
                        .first_reaching(THRESHOLD)
                        .map_or(f64::INFINITY, |s| s as f64)
                })
                .collect();
            reach.sort_by(f64::total_cmp);
            let mut window: Vec<f64> = members
                .iter()
                .filter_map(|r| r.curve.mean_over_last(WINDOW))
                .collect();
            window.sort_by(f64::total_cmp);
            Row {
                tasks: tasks.to_string(),
                group,
                algo: algo.to_string(),
                median: quantile(&scores, 0.5).unwrap_or(f64::NAN),
                p25: quantile(&scores, 0.25).unwrap_or(f64::NAN),
                p75: quantile(&scores, 0.75).unwrap_or(f64::NAN),
                last_window: quantile(&window, 0.5).unwrap_or(f64::NAN),
                steps_to_threshold: quantile(&reach, 0.5).filter(|s| s.is_finite()),
                seconds: members
                    .iter()
                    .filter_map(|r| r.summary.as_ref().map(|s| s.seconds))
                    .sum(),
                runs: members.len(),
                in_progress: members.iter().filter(|r| !r.is_done()).count(),
            }
        })
        .collect()
}

/// Formats seconds as `1h 02m`, `3m 05s` or `12.3s`.
pub fn format_duration(seconds: f64) -> String {
    if !seconds.is_finite() || seconds < 0.0 {
        return "—".to_string();
    }
    if seconds < 60.0 {
        return format!("{seconds:.1}s");
    }
    let s = seconds.round() as u64;
    if s < 3600 {
        format!("{}m {:02}s", s / 60, s % 60)
    } else {
        format!("{}h {:02}m", s / 3600, (s % 3600) / 60)
    }
}

/// The rows as a markdown table.
pub fn markdown(rows: &[Row]) -> String {
    let mut out = String::new();
    out.push_str(
        "| tasks | maps | algorithm | final median | P25 | P75 | last 20k mean (median) | steps to 0.9 (median) | wall time | runs |\n",
    );
    out.push_str("|---|---|---|---:|---:|---:|---:|---:|---:|---:|\n");
    for r in rows {
        let steps = r
            .steps_to_threshold
            .map_or("—".to_string(), |s| format!("{s:.0}"));
        let runs = if r.in_progress > 0 {
            format!("{} ({} in progress)", r.runs, r.in_progress)
        } else {
            r.runs.to_string()
        };
        let _ = writeln!(
            out,
            "| {} | {} | {} | {:.3} | {:.3} | {:.3} | {:.3} | {} | {} | {} |",
            r.tasks,
            r.group.label(),
            r.algo,
            r.median,
            r.p25,
            r.p75,
            r.last_window,
            steps,
            format_duration(r.seconds),
            runs
        );
    }
    let done: usize = rows.iter().map(|r| r.runs - r.in_progress).sum();
    let seconds: f64 = rows.iter().map(|r| r.seconds).sum();
    let _ = writeln!(
        out,
        "\n{done} runs done; their compute time (the sum of their wall times): {}.",
        format_duration(seconds)
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_zones_run_is_grouped_by_its_world_not_its_map_number() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join(CURVE_FILE), "step,a,mean\n100,0.5,0.5\n").unwrap();
        let craft = RunRecord::read(dir.path(), "t", "lpopl", 1, 0).unwrap();
        assert_eq!(
            (craft.world.as_str(), craft.group()),
            ("craft", MapGroup::Random)
        );
        std::fs::write(
            dir.path().join(CONFIG_FILE),
            "world = \"zones\"\nmap = \"1\"\n",
        )
        .unwrap();
        let zones = RunRecord::read(dir.path(), "t", "lpopl", 1, 0).unwrap();
        assert_eq!(zones.group(), MapGroup::Layouts);
        assert_eq!(zones.group().label(), "zones layouts");
    }

    #[test]
    fn the_last_window_mean_takes_the_tests_after_the_cut() {
        let c = Curve {
            tasks: vec![],
            steps: vec![10_000, 20_000, 30_000, 40_000],
            mean: vec![0.0, 0.2, 0.4, 1.0],
        };
        let m = c.mean_over_last(20_000).unwrap(); // 30k and 40k
        assert!((m - 0.7).abs() < 1e-12, "{m}");
        assert_eq!(c.mean_over_last(0), Some(1.0));
        assert_eq!(Curve::default().mean_over_last(20_000), None);
    }

    #[test]
    fn roots_take_an_optional_label() {
        let r: Root = "public=runs/a=b".parse().unwrap();
        assert_eq!(
            (r.label.as_deref(), r.dir),
            (Some("public"), "runs/a=b".into())
        );
        let r: Root = "runs/x=y".parse().unwrap();
        assert_eq!((r.label, r.dir), (None, "runs/x=y".into()));
    }

    #[test]
    fn quantiles_interpolate_like_numpy() {
        let v = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(quantile(&v, 0.5), Some(2.5));
        assert_eq!(quantile(&v, 0.25), Some(1.75));
        assert_eq!(quantile(&v, 0.75), Some(3.25));
        assert_eq!(quantile(&[7.0], 0.25), Some(7.0));
        assert_eq!(quantile(&[], 0.5), None);
        assert_eq!(quantile(&[1.0, f64::INFINITY], 0.5), Some(f64::INFINITY));
        assert_eq!(quantile(&[1.0, 2.0, f64::INFINITY], 0.5), Some(2.0));
    }

    #[test]
    fn curve_parses_and_tolerates_a_partial_last_row() {
        let p = Path::new("c.csv");
        let c = Curve::parse("step,a,b,mean\n100,0,1,0.5\n200,1,1,1.0\n300,0.", p).unwrap();
        assert_eq!(c.tasks, vec!["a", "b"]);
        assert_eq!(c.steps, vec![100, 200]);
        assert_eq!(c.mean, vec![0.5, 1.0]);
        assert_eq!(c.first_reaching(0.9), Some(200));
        assert_eq!(c.at(50), None);
        assert_eq!(c.at(150), Some(0.5));
        assert_eq!(c.at(900), Some(1.0));
        assert_eq!(Curve::parse("", p).unwrap(), Curve::default());
        assert_eq!(Curve::parse("step,a,me", p).unwrap(), Curve::default());
    }

    #[test]
    fn curve_accepts_the_empty_cells_of_tasks_not_yet_arrived() {
        let p = Path::new("c.csv");
        let c = Curve::parse("step,a,b,mean\n100,0.5,,0.5\n200,1,1,1.0\n", p).unwrap();
        assert_eq!(c.tasks, vec!["a", "b"]);
        assert_eq!(c.steps, vec![100, 200]);
        assert_eq!(c.mean, vec![0.5, 1.0]);
    }

    #[test]
    fn curve_rejects_bad_rows() {
        let p = Path::new("c.csv");
        assert!(Curve::parse("x,a,mean\n", p).is_err());
        assert!(Curve::parse("step,a,mean\n1,0\n2,0,0\n", p).is_err());
        assert!(Curve::parse("step,a,mean\n2,0,0\n1,0,0\n", p).is_err());
        assert!(Curve::parse("step,a,mean\nx,0,0\n", p).is_err());
    }

    #[test]
    fn durations_read_well() {
        assert_eq!(format_duration(12.34), "12.3s");
        assert_eq!(format_duration(185.0), "3m 05s");
        assert_eq!(format_duration(3720.0), "1h 02m");
    }
}
