//! Pictures of a run, from its `log/*.jsonl` files: the trajectory (SVG and PNG), the wheel
//! speeds, and per-stage latency histograms. Pure Rust: the PNG's text uses a vendored
//! DejaVu Sans (`assets/`), never the system's fonts. Also a sweep's success rate against
//! obstacle density ([`success_rate_svg`], from plain rows).

mod data;
mod goals;
mod latency;
mod sweep;
mod thin;
mod trajectory;
mod wheels;

pub use data::RunLog;
pub use goals::{goal_marks, GoalMark};
pub use latency::{latency_svg, SPANS};
pub use sweep::{success_rate_svg, SuccessPoint};
pub use trajectory::{trajectory_png, trajectory_svg};
pub use wheels::wheel_speeds_svg;

use scenario::Scenario;
use std::fmt;
use std::path::{Path, PathBuf};

/// Why a picture could not be made; each names the file.
#[derive(Debug, Clone, PartialEq)]
pub enum PlotError {
    Io {
        path: String,
        message: String,
    },
    /// A line of a JSON Lines file that is not a sample.
    Parse {
        path: String,
        line: usize,
        message: String,
    },
    /// The drawing backend failed.
    Draw {
        path: String,
        message: String,
    },
    Font(String),
}

impl PlotError {
    pub(crate) fn io(path: &Path, e: impl fmt::Display) -> Self {
        PlotError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        }
    }

    pub(crate) fn draw(path: &Path) -> impl Fn(&dyn fmt::Display) -> PlotError + '_ {
        move |e| PlotError::Draw {
            path: path.display().to_string(),
            message: e.to_string(),
        }
    }
}

impl fmt::Display for PlotError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PlotError::Io { path, message } => write!(f, "{path}: {message}"),
            PlotError::Parse {
                path,
                line,
                message,
            } => write!(f, "{path} line {line}: {message}"),
            PlotError::Draw { path, message } => write!(f, "drawing {path}: {message}"),
            PlotError::Font(m) => write!(f, "the vendored font: {m}"),
        }
    }
}

impl std::error::Error for PlotError {}

/// Maps a plotters error into a [`PlotError::Draw`] naming the output file.
macro_rules! draw {
    ($path:expr, $e:expr) => {
        $e.map_err(|e| $crate::PlotError::draw($path)(&e))
    };
}
pub(crate) use draw;

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Registers the vendored font as `sans-serif` (once). Every picture's text uses it: plotters
/// measures text with it for SVG too.
pub(crate) fn ensure_font() -> Result<(), PlotError> {
    static RESULT: std::sync::OnceLock<Result<(), String>> = std::sync::OnceLock::new();
    RESULT
        .get_or_init(|| {
            plotters::style::register_font("sans-serif", plotters::style::FontStyle::Normal, FONT)
                .map_err(|_| "DejaVuSans.ttf is not a valid font".to_string())
        })
        .clone()
        .map_err(PlotError::Font)
}

/// The latency budget of a run: `budget_us` of its summary.json if there, else one cycle.
pub fn budget_us(run_dir: &Path, log: &RunLog) -> f64 {
    let from_summary = std::fs::read_to_string(run_dir.join("summary.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| v["budget_us"].as_f64())
        .filter(|b| b.is_finite() && *b > 0.0);
    from_summary.unwrap_or_else(|| log.cycle_s().unwrap_or(0.48) * 1e6)
}

/// Writes trajectory.svg, trajectory.png, wheel_speeds.svg and latency.svg into `run_dir` and
/// returns their paths.
pub fn plot_run(run_dir: &Path, scenario: &Scenario) -> Result<Vec<PathBuf>, PlotError> {
    let log = RunLog::read(run_dir)?;
    let label = run_dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "run".into());
    let runs = [(label.as_str(), &log)];
    let out = |name: &str| run_dir.join(name);
    let files = vec![
        out("trajectory.svg"),
        out("trajectory.png"),
        out("wheel_speeds.svg"),
        out("latency.svg"),
    ];
    // The two trajectories on a thread of their own, the time series on this one: a long
    // run's pictures take about as long each way.
    let (paths, series) = std::thread::scope(|s| {
        let paths = s.spawn(|| {
            whole(&files[0], |f| {
                trajectory::trajectory_svg_logs(&runs, scenario, f)
            })?;
            whole(&files[1], |f| {
                trajectory::trajectory_png_logs(&runs, scenario, f)
            })
        });
        let series = whole(&files[2], |f| wheels::wheel_speeds_svg_log(&log, f)).and_then(|_| {
            let figures = latency::summary_figures(run_dir);
            whole(&files[3], |f| {
                latency::latency_svg_log(&log, &figures, budget_us(run_dir, &log), f)
            })
        });
        let paths = paths.join().unwrap_or_else(|_| {
            Err(PlotError::Draw {
                path: files[0].display().to_string(),
                message: "drawing it panicked".into(),
            })
        });
        (paths, series)
    });
    paths?;
    series?;
    Ok(files)
}

/// Draws into `path` whole or not at all: into `NAME.part.EXT` first, renamed when complete,
/// removed when drawing failed (a full disk left half a picture). The backends open their file by
/// name, so the part file lives in a new private directory beside `path`: nothing planted in the
/// run directory is opened, and the rename replaces a link at `path` rather than following it.
pub(crate) fn whole(
    path: &Path,
    draw: impl FnOnce(&Path) -> Result<(), PlotError>,
) -> Result<(), PlotError> {
    // The extension stays last: the bitmap backend picks the image format from it.
    let stem = path.file_stem().unwrap_or_default().to_string_lossy();
    let ext = path.extension().unwrap_or_default().to_string_lossy();
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let private = shared_types::run_files::private_dir(parent, "plot")
        .map_err(|e| PlotError::io(parent, e))?;
    let part = private.join(format!("{stem}.part.{ext}"));
    let drawn = draw(&part).and_then(|()| {
        std::fs::rename(&part, path).map_err(|e| PlotError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        })
    });
    let _ = std::fs::remove_dir_all(&private);
    drawn
}

#[cfg(test)]
mod tests;
