//! Learning-curve figures in the manner of the paper's Figures 2–4.
//!
//! One figure per task set: the mean normalised reward against training steps,
//! a median line and a 25th–75th percentile band over (map, seed) per algorithm,
//! random maps (0–4) and adversarial maps (5–9) in two side-by-side panels. Maps
//! outside 0–9 are not drawn.
//!
//! Alignment: runs may test at different steps. Each algorithm's curves in a panel
//! are put on the union of their test steps; a run's value at a step is its last
//! test point at or before that step (carried forward, also past the end of a
//! shorter or unfinished run), and a run takes no part at steps before its first
//! test point.
//!
//! The format follows the extension of the output: `.png` or `.svg`. Text is drawn
//! with DejaVu Sans, embedded in the binary (see `assets/README.md`).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;
use thiserror::Error;

use super::report::{load_roots, quantile, Curve, Loaded, MapGroup, ReadError, Root, RunRecord};

static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");

/// Figure size in pixels (SVG user units).
const SIZE: (u32, u32) = (1400, 520);

/// Why a figure could not be made.
#[derive(Debug, Error)]
pub enum PlotError {
    /// The grid root could not be read.
    #[error(transparent)]
    Read(#[from] ReadError),
    /// No run under the root (for the selected task set).
    #[error("no runs to plot under {root}{}", .tasks.as_ref().map(|t| format!(" for task set `{t}`")).unwrap_or_default())]
    NoRuns {
        /// The grid root.
        root: PathBuf,
        /// The task-set filter, if any.
        tasks: Option<String>,
    },
    /// The output extension is neither `.png` nor `.svg`.
    #[error("cannot tell the figure format of {0}: use a .png or .svg file name")]
    Format(PathBuf),
    /// The embedded font was rejected.
    #[error("the embedded font could not be loaded")]
    Font,
    /// Drawing or writing failed.
    #[error("drawing {path}: {reason}")]
    Draw {
        /// The output file.
        path: PathBuf,
        /// What the backend said.
        reason: String,
    },
}

/// An image format.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// Raster, via the bitmap backend.
    Png,
    /// Vector.
    Svg,
}

impl Format {
    /// The format named by a file's extension (case-insensitive).
    pub fn of(path: &Path) -> Result<Format, PlotError> {
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("png") => Ok(Format::Png),
            Some("svg") => Ok(Format::Svg),
            _ => Err(PlotError::Format(path.to_path_buf())),
        }
    }
}

/// Median and quartile band of several curves on the union of their steps.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Band {
    /// The union of test steps, increasing.
    pub steps: Vec<u64>,
    /// 25th percentile at each step.
    pub p25: Vec<f64>,
    /// Median at each step.
    pub median: Vec<f64>,
    /// 75th percentile at each step.
    pub p75: Vec<f64>,
}

impl Band {
    /// Aligns `curves` as described in the module documentation.
    pub fn of(curves: &[&Curve]) -> Band {
        let mut steps: Vec<u64> = curves
            .iter()
            .flat_map(|c| c.steps.iter().copied())
            .collect();
        steps.sort_unstable();
        steps.dedup();
        let mut band = Band::default();
        for &step in &steps {
            let mut values: Vec<f64> = curves.iter().filter_map(|c| c.at(step)).collect();
            values.sort_by(f64::total_cmp);
            // Every step of the union is some curve's test point, so values is non-empty.
            let (Some(p25), Some(median), Some(p75)) = (
                quantile(&values, 0.25),
                quantile(&values, 0.5),
                quantile(&values, 0.75),
            ) else {
                continue;
            };
            band.steps.push(step);
            band.p25.push(p25);
            band.median.push(median);
            band.p75.push(p75);
        }
        band
    }
}

/// The colour of an algorithm: fixed for the paper's four; any other series (a
/// labelled root's, `lpopl (public-code)`) takes the `index`-th of ten distinct
/// colours (matplotlib's `tab10`).
fn colour(algo: &str, index: usize) -> RGBColor {
    const TAB10: [RGBColor; 10] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
        RGBColor(188, 189, 34),
        RGBColor(23, 190, 207),
    ];
    match algo {
        "lpopl" => TAB10[3],
        "dqn-l" => TAB10[0],
        "hrl-e" => TAB10[2],
        "hrl-l" => TAB10[1],
        _ => TAB10[index % TAB10.len()],
    }
}

/// `25000` as `25k`, `1500000` as `1.5M`.
fn format_steps(x: f64) -> String {
    let a = x.abs();
    let (v, unit) = if a >= 1e6 {
        (x / 1e6, "M")
    } else if a >= 1e3 {
        (x / 1e3, "k")
    } else {
        (x, "")
    };
    let s = format!("{v:.1}");
    let s = s.strip_suffix(".0").unwrap_or(&s);
    format!("{s}{unit}")
}

fn register_font() -> Result<(), PlotError> {
    static OK: OnceLock<bool> = OnceLock::new();
    let ok = *OK.get_or_init(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(PlotError::Font)
    }
}

/// One algorithm in one panel: its name, its band and how many runs made it.
type Entry<'a> = (&'a str, Band, usize);

/// One task set's figure: per panel, per algorithm, a band.
struct Figure<'a> {
    tasks: &'a str,
    panels: [(MapGroup, Vec<Entry<'a>>); 3],
    max_step: u64,
}

impl<'a> Figure<'a> {
    fn new(tasks: &'a str, runs: &[&'a RunRecord]) -> Figure<'a> {
        let mut algos: Vec<&str> = runs.iter().map(|r| r.algo.as_str()).collect();
        algos.dedup(); // runs come ordered by algorithm
        let panel = |group: MapGroup| {
            let bands = algos
                .iter()
                .map(|&algo| {
                    let curves: Vec<&Curve> = runs
                        .iter()
                        .filter(|r| r.algo == algo && r.group() == group)
                        .map(|r| &r.curve)
                        .collect();
                    (algo, Band::of(&curves), curves.len())
                })
                .collect();
            (group, bands)
        };
        let max_step = runs
            .iter()
            .filter(|r| r.group() != MapGroup::Other)
            .filter_map(|r| r.curve.steps.last().copied())
            .max()
            .unwrap_or(0);
        Figure {
            tasks,
            panels: [
                panel(MapGroup::Random),
                panel(MapGroup::Adversarial),
                panel(MapGroup::Layouts),
            ],
            max_step,
        }
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: DrawingArea<DB, Shift>,
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        root.fill(&WHITE)?;
        let root = root.titled(&format!("{} tasks", self.tasks), ("sans-serif", 26))?;
        let x_max = self.max_step.max(1) as f64;
        // A map group without runs (a world of one map) gets no panel.
        let mut shown: Vec<_> = self
            .panels
            .iter()
            .filter(|(_, bands)| bands.iter().any(|(_, _, n)| *n > 0))
            .collect();
        if shown.is_empty() {
            shown = self.panels.iter().collect();
        }
        let areas = root.split_evenly((1, shown.len()));
        for ((group, bands), area) in shown.into_iter().zip(areas) {
            let runs: usize = bands.iter().map(|(_, _, n)| n).sum();
            let mut chart = ChartBuilder::on(&area)
                .caption(
                    format!("{} — {} runs", group.label(), runs),
                    ("sans-serif", 20),
                )
                .margin(12)
                .x_label_area_size(45)
                .y_label_area_size(55)
                .build_cartesian_2d(0f64..x_max, 0f64..1.05)?;
            chart
                .configure_mesh()
                .x_desc("training steps")
                .y_desc("mean normalised reward")
                .x_labels(6)
                .y_labels(6)
                .x_label_formatter(&|x| format_steps(*x))
                .label_style(("sans-serif", 14))
                .axis_desc_style(("sans-serif", 16))
                .light_line_style(WHITE.mix(0.0))
                .draw()?;
            for (i, (algo, band, n)) in bands.iter().enumerate() {
                if *n == 0 {
                    continue;
                }
                let c = colour(algo, i);
                let xs = band.steps.iter().map(|&s| s as f64);
                let mut outline: Vec<(f64, f64)> =
                    xs.clone().zip(band.p75.iter().copied()).collect();
                outline.extend(xs.clone().zip(band.p25.iter().copied()).rev());
                chart.draw_series(std::iter::once(Polygon::new(outline, c.mix(0.2).filled())))?;
                chart
                    .draw_series(LineSeries::new(
                        xs.zip(band.median.iter().copied()),
                        // One pixel: plotters draws wider lines as polygons
                        // whose mitred corners overshoot far at the sharp turns
                        // of a curve tested every 100 steps (below 0 here).
                        c.stroke_width(1),
                    ))?
                    .label(format!("{algo} ({n})"))
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 22, y)], c.stroke_width(3))
                    });
            }
            if bands.iter().any(|(_, _, n)| *n > 0) {
                chart
                    .configure_series_labels()
                    .position(SeriesLabelPosition::LowerRight)
                    .label_font(("sans-serif", 15))
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK.mix(0.5))
                    .draw()?;
            }
        }
        root.present()
    }

    fn write(&self, path: &Path) -> Result<(), PlotError> {
        let draw_err = |e: String| PlotError::Draw {
            path: path.to_path_buf(),
            reason: e,
        };
        match Format::of(path)? {
            Format::Png => self
                .draw(BitMapBackend::new(path, SIZE).into_drawing_area())
                .map_err(|e| draw_err(e.to_string())),
            Format::Svg => self
                .draw(SVGBackend::new(path, SIZE).into_drawing_area())
                .map_err(|e| draw_err(e.to_string())),
        }
    }
}

/// The file for task set `tasks` when a figure per set is written: `out` with
/// `-<tasks>` before its extension (`fig.png` → `fig-sequence.png`).
pub fn per_set_path(out: &Path, tasks: &str) -> PathBuf {
    let stem = out
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let name = match out.extension() {
        Some(ext) => format!("{stem}-{tasks}.{}", ext.to_string_lossy()),
        None => format!("{stem}-{tasks}"),
    };
    out.with_file_name(name)
}

/// Draws the figures of already loaded runs. With a `tasks` filter, or when the
/// runs hold one task set only, the figure goes to `out` itself; otherwise one
/// figure per task set goes to [`per_set_path`]. Returns the files written.
pub fn plot_runs(
    loaded: &Loaded,
    root: &Path,
    out: &Path,
    tasks: Option<&str>,
) -> Result<Vec<PathBuf>, PlotError> {
    Format::of(out)?;
    register_font()?;
    let runs: Vec<&RunRecord> = loaded
        .runs
        .iter()
        .filter(|r| tasks.is_none_or(|t| r.tasks == t))
        .collect();
    let mut sets: Vec<&str> = runs.iter().map(|r| r.tasks.as_str()).collect();
    sets.dedup(); // runs come ordered by task set
    if sets.is_empty() {
        return Err(PlotError::NoRuns {
            root: root.to_path_buf(),
            tasks: tasks.map(str::to_string),
        });
    }
    let single = sets.len() == 1;
    let mut written = Vec::new();
    for set in sets {
        let members: Vec<&RunRecord> = runs.iter().copied().filter(|r| r.tasks == set).collect();
        let path = if single {
            out.to_path_buf()
        } else {
            per_set_path(out, set)
        };
        Figure::new(set, &members).write(&path)?;
        written.push(path);
    }
    Ok(written)
}

/// Loads the runs under `roots` ([`load_roots`]) and draws them with
/// [`plot_runs`], one band per algorithm and root. Returns the files written and
/// the warnings of loading.
pub fn plot_dir(
    roots: &[Root],
    out: &Path,
    tasks: Option<&str>,
) -> Result<(Vec<PathBuf>, Vec<String>), PlotError> {
    let loaded = load_roots(roots)?;
    let first = roots.first().map_or(Path::new("."), |r| r.dir.as_path());
    let written = plot_runs(&loaded, first, out, tasks)?;
    Ok((written, loaded.warnings))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn curve(points: &[(u64, f64)]) -> Curve {
        Curve {
            tasks: vec!["t".into()],
            steps: points.iter().map(|p| p.0).collect(),
            mean: points.iter().map(|p| p.1).collect(),
        }
    }

    #[test]
    fn band_aligns_on_the_union_of_steps_carrying_forward() {
        let a = curve(&[(100, 0.0), (300, 1.0)]);
        let b = curve(&[(200, 0.5), (400, 0.5)]);
        let band = Band::of(&[&a, &b]);
        assert_eq!(band.steps, vec![100, 200, 300, 400]);
        // At 100 only `a` has started.
        assert_eq!(band.median, vec![0.0, 0.25, 0.75, 0.75]);
        assert_eq!(band.p25[1], 0.125);
        assert_eq!(band.p75[1], 0.375);
    }

    #[test]
    fn steps_are_short() {
        assert_eq!(format_steps(0.0), "0");
        assert_eq!(format_steps(25_000.0), "25k");
        assert_eq!(format_steps(1_500_000.0), "1.5M");
    }

    #[test]
    fn per_set_paths_insert_the_set_name() {
        assert_eq!(
            per_set_path(Path::new("out/fig.png"), "safety"),
            Path::new("out/fig-safety.png")
        );
    }

    #[test]
    fn format_comes_from_the_extension() {
        assert_eq!(Format::of(Path::new("a.PNG")).unwrap(), Format::Png);
        assert_eq!(Format::of(Path::new("a.svg")).unwrap(), Format::Svg);
        assert!(Format::of(Path::new("a.pdf")).is_err());
    }
}
