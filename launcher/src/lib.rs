//! The `apf-nav` command: the launcher and the multicall entry of every process.
//!
//! `apf-nav` (or `apf-nav run`) starts the pipeline described by `launch.toml`;
//! `apf-nav validate FILE` checks a launch file; `apf-nav simulate` runs the in-process closed
//! loop; `apf-nav __process NAME ...` is how the launcher starts its children from this same
//! binary, so `cargo run` needs nothing built separately.

// The launcher's output never decides a run: a stdout or stderr that is closed, full, or whose
// reader went away (`| head -c0`, `>/dev/full`) loses lines, never the summary or the exit code.
// So nothing here prints with the panicking `print!` family; `outln!`/`out!` and `runtime::say!`
// ignore write errors.
#![deny(clippy::print_stdout, clippy::print_stderr)]

/// `println!` that ignores write errors (see above).
macro_rules! outln {
    ($($arg:tt)*) => {{
        use ::std::io::Write as _;
        let _ = ::std::writeln!(::std::io::stdout(), $($arg)*);
    }};
}

/// `print!` that ignores write errors (see above).
macro_rules! out {
    ($($arg:tt)*) => {{
        use ::std::io::Write as _;
        let _ = ::std::write!(::std::io::stdout(), $($arg)*);
    }};
}

pub mod barehop;
pub mod clean;
pub mod cli;
pub mod config;
pub mod console;
pub mod error;
pub mod exit;
pub mod features;
pub mod goal_cmd;
pub mod latency;
pub mod lock;
// Still prints with `eprintln!` (a stderr whose reader went away can panic it).
#[allow(clippy::print_stdout, clippy::print_stderr)]
pub mod monitor;
pub mod plan;
pub mod profile;
pub mod run;
pub mod soak;
pub mod status;
pub mod supervisor;

pub use cli::main_entry;

/// The latency table of a summary, as printed at the end of a run.
pub fn latency_table(
    latency: &latency::LatencyTable,
    budget_us: f64,
    deadline_misses: u64,
) -> String {
    let mut out = format!(
        "{:<22} {:>7} {:>10} {:>10} {:>10} {:>10} {:>10} {:>9}\n",
        "stage (us)", "count", "p50", "p90", "p99", "p99.9", "max", "p50/budget"
    );
    let f = |x: Option<f64>| x.map_or("-".to_string(), |x| format!("{x:.1}"));
    for (name, v) in latency {
        let share = v
            .p50
            .map_or("-".into(), |x| format!("{:.4}%", 100.0 * x / budget_us));
        out.push_str(&format!(
            "{:<22} {:>7} {:>10} {:>10} {:>10} {:>10} {:>10} {:>9}\n",
            name,
            v.count,
            f(v.p50),
            f(v.p90),
            f(v.p99),
            f(v.p999),
            f(v.max),
            share
        ));
    }
    out.push_str(&format!(
        "budget {budget_us:.0} us, deadline misses {deadline_misses}"
    ));
    out
}
