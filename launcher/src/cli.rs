use crate::config::Launch;
use crate::run::{run, RunOptions};
use clap::{Args, Parser, Subcommand};
use mission::{simulate, MissionOptions};
use scenario::Scenario;
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::time::Duration;

// `apf-nav sweep` lives in its own file beside this one.
#[path = "sweep_cmd.rs"]
// Still prints with `println!`; it restores SIGPIPE's default, so a reader that goes away ends it.
#[allow(clippy::print_stdout, clippy::print_stderr)]
mod sweep_cmd;

/// `apf-nav --version`: the crate version, the wire protocol version it speaks, and the git
/// revision it was built from when known.
pub static VERSION: std::sync::LazyLock<String> = std::sync::LazyLock::new(|| {
    format!(
        "{} (protocol v{}, git {}, bridges built: {})",
        env!("CARGO_PKG_VERSION"),
        link_protocol::PROTOCOL_VERSION,
        option_env!("APFNAV_GIT_REV").unwrap_or("unknown"),
        crate::features::built_list()
    )
});

#[derive(Debug, Parser)]
#[command(
    name = "apf-nav",
    about = "APF navigation stack for a differential-drive robot (Peixoto et al.)",
    version = VERSION.as_str(),
    args_conflicts_with_subcommands = true
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Cmd>,
    #[command(flatten)]
    run: RunArgs,
}

#[derive(Debug, Subcommand)]
enum Cmd {
    /// Run the pipeline described by a launch file (the default).
    Run(RunArgs),
    /// Check a launch file (and its scenario) without starting anything.
    Validate {
        /// The launch file (default: launch.toml here or in a parent directory).
        file: Option<PathBuf>,
        /// Override a key as `run` would (what is validated is exactly what would start).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Swap a slot's implementation as `run` would, e.g. link=virtual-serial.
        #[arg(long = "swap", value_name = "SLOT=IMPL")]
        swaps: Vec<String>,
    },
    /// Draw the pictures of one or more run directories (several: trajectories overlaid).
    Plot {
        /// Run directories (each with its log/ or run*.mcap).
        #[arg(required = true)]
        runs: Vec<PathBuf>,
        /// Scenario of the runs (default: the copy in the first run directory).
        #[arg(long)]
        scenario: Option<PathBuf>,
        /// Where the trajectory picture goes (SVG); then only it is written, and no run's
        /// pictures are touched. Without it a single run gets its own pictures in its directory,
        /// and several runs an overlay in trajectories.svg.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Profile the simulated pipeline at a fast cycle against the bare iceoryx2 chain and hop.
    Profile {
        /// The launch file (default: launch.toml here or in a parent directory).
        #[arg(long)]
        config: Option<PathBuf>,
        /// The control cycle to profile at (robot time = wall time: no scaling).
        #[arg(long, default_value = "10ms", value_parser = humantime::parse_duration)]
        cycle: Duration,
        /// How many cycles the simulated robot runs.
        #[arg(long, default_value_t = 10_000)]
        cycles: u64,
        /// event, spin or hybrid (for every process).
        #[arg(long, default_value = "event")]
        wait: String,
        /// Write the results here as JSON.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Run directory of the profiled run (default: a new one under runs_dir).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Override any launch.toml key, as for `run`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Samples of each bare baseline: the chain before and after the pipeline, and the hop
        /// (default: a quarter of the cycles, at most 2,500).
        #[arg(long)]
        bare_samples: Option<u64>,
    },
    /// A long real-time run of the simulated pipeline (logger on) that says whether anything
    /// drifts: latency per tenth of the run, RSS and fds per process at start and end, the
    /// namespace's shared memory, the log's growth per hour, and the pictures' sizes.
    Soak {
        /// The launch file (default: launch.toml here or in a parent directory).
        #[arg(long)]
        config: Option<PathBuf>,
        /// The control cycle (robot time = wall time: no scaling).
        #[arg(long, default_value = "10ms", value_parser = humantime::parse_duration)]
        cycle: Duration,
        /// How many cycles the simulated robot runs (100,000 at 10 ms is about 17 minutes).
        #[arg(long, default_value_t = 100_000)]
        cycles: u64,
        /// event, spin or hybrid (for every process).
        #[arg(long, default_value = "event")]
        wait: String,
        /// Write the results here as JSON.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Run directory of the soak (default: a new one under runs_dir).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Override any launch.toml key, as for `run`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Do not draw the run's pictures at the end.
        #[arg(long)]
        no_plot: bool,
    },
    /// Rewrite a run's run.mcap that was cut short (no footer: the logger or the launcher was
    /// killed) into a valid file from its chunks; the original is kept as run.mcap.cut.
    Repair {
        /// The run directory.
        run: PathBuf,
    },
    /// Remove what launches that died without cleaning up left behind (their namespaces'
    /// shared memory, iceoryx2 files and lock files); running launches are left alone.
    Clean,
    /// Write one CSV per channel of a recorded run (for MATLAB, Scilab, pandas).
    Export {
        /// The run directory.
        run: PathBuf,
        /// Where the CSV files go (default: RUN/csv).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Send a goal to a launch running on this machine and print its outcome: exit 0
    /// reached, 1 refused (or no such launch), 2 stalled, timeout, unreachable, preempted or
    /// cancelled, 3 the launch ended first.
    Goal(crate::goal_cmd::GoalArgs),
    /// Show a running (or finished) launch: processes, restarts, the live line.
    Status {
        /// Its run directory (default: the newest under runs/).
        run: Option<PathBuf>,
    },
    /// Run the paper's experiments in-process (no iceoryx2), faster than real time.
    Simulate {
        /// The scenario file.
        #[arg(long, default_value = "scenarios/paper.toml")]
        scenario: PathBuf,
        /// 1, 2 or 3; all three when omitted.
        #[arg(long, value_parser = clap::value_parser!(u8).range(1..=3))]
        experiment: Option<u8>,
        /// With `perception = "sensed"`: how scan points become obstacles, clusters or sectors.
        #[arg(long, default_value = "clusters", value_parser = parse_aggregation)]
        aggregation: apf::AggregationChoice,
        /// The planner: paper (the paper's method), escape, or route (following a global route
        /// planned on the known obstacles, or on a map built from the scans in a sensed world).
        #[arg(long, default_value = "paper", value_parser = apf::PlannerVariant::parse)]
        variant: apf::PlannerVariant,
    },
    /// Many in-process missions on random fields (or a scenario) over a parameter grid.
    Sweep(sweep_cmd::SweepArgs),
}

#[derive(Debug, Clone, Args)]
struct RunArgs {
    /// The launch file (default: launch.toml here or in a parent directory, as cargo finds
    /// Cargo.toml, else the project's beside the apf-nav binary).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Override any launch.toml key, e.g. planner.vortex=false, cycle=10ms, sim.time_scale=20.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    sets: Vec<String>,
    /// Swap a slot's implementation, e.g. link=sim.
    #[arg(long = "swap", value_name = "SLOT=IMPL")]
    swaps: Vec<String>,
    /// Run directory (default: a new one under runs_dir): a new or empty directory of yours.
    /// One that holds an earlier run is refused unless --force; one that holds anything else,
    /// belongs to another user or can be written by every user is always refused.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Replace an earlier run in --out: only a directory apf-nav made (its .run.lock beside a
    /// summary.json or status.json, and nothing but a run's files), and only those files go.
    #[arg(long)]
    force: bool,
    /// Wall-clock limit of the run.
    #[arg(long, value_parser = humantime::parse_duration)]
    max_duration: Option<Duration>,
    /// No live status line.
    #[arg(long)]
    quiet: bool,
    /// Keep the run alive after its last goal, the robot stopped, until a new goal, SIGINT or
    /// the wall-clock limit (the same as --set mission.hold=true).
    #[arg(long)]
    hold: bool,
    /// iceoryx2 namespace of the run (default: a fresh one); a second launch on it is refused.
    /// 1 to 48 characters of A-Z, a-z, 0-9, '_' and '-'.
    #[arg(long, value_parser = parse_namespace)]
    namespace: Option<String>,
    /// Let the bridges that are on take goals while the run goes: `/goal_pose` from Foxglove
    /// clients, `<key_prefix>/goal` from Zenoh peers (foxglove.accept_goals and
    /// zenoh.accept_goals = true). Starts no bridge: swap one in, e.g. --swap foxglove=builtin.
    #[arg(long)]
    goals: bool,
}

/// The settings `--goals` stands for.
pub const GOALS_SETS: [&str; 2] = ["foxglove.accept_goals=true", "zenoh.accept_goals=true"];

impl RunArgs {
    /// `--set` as given, after what `--goals` stands for (so a `--set` may still override it).
    fn all_sets(&self) -> Vec<String> {
        let goals = GOALS_SETS
            .iter()
            .filter(|_| self.goals)
            .map(|s| s.to_string());
        let hold = self.hold.then(|| "mission.hold=true".to_string());
        // The explicit --set last: it wins over the flags.
        goals.chain(hold).chain(self.sets.iter().cloned()).collect()
    }
}

/// Entry of the `apf-nav` binary.
pub fn main_entry(args: impl IntoIterator<Item = OsString>) -> i32 {
    let args: Vec<OsString> = args.into_iter().collect();
    if args.get(1).is_some_and(|a| a == "__process") {
        return run_process(&args[2..]);
    }
    let cli = match Cli::try_parse_from(&args) {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            // --help and --version are successes; a usage error is a usage error (1).
            return if e.exit_code() == 0 {
                crate::exit::SUCCESS
            } else {
                crate::exit::CONFIG_OR_USAGE
            };
        }
    };
    if matches!(
        cli.command,
        Some(
            Cmd::Validate { .. }
                | Cmd::Simulate { .. }
                | Cmd::Plot { .. }
                | Cmd::Export { .. }
                | Cmd::Status { .. }
                | Cmd::Sweep(_)
        )
    ) {
        // These only print: like any Unix tool, end quietly when the reader goes away
        // (`apf-nav export run | head`) instead of panicking on the broken pipe.
        // SAFETY: setting a signal disposition before any thread is started.
        unsafe { libc::signal(libc::SIGPIPE, libc::SIG_DFL) };
    }
    match cli.command {
        None => run_command(&cli.run),
        Some(Cmd::Run(r)) => run_command(&r),
        Some(Cmd::Validate { file, sets, swaps }) => match find_launch_file(file.as_deref()) {
            Ok(file) => validate(&file, &sets, &swaps),
            Err(e) => {
                runtime::say!("error: {e}");
                1
            }
        },
        Some(Cmd::Simulate {
            scenario,
            experiment,
            aggregation,
            variant,
        }) => simulate_command(&scenario, experiment, aggregation, variant),
        Some(Cmd::Plot {
            runs,
            scenario,
            out,
        }) => plot_command(&runs, scenario.as_deref(), out.as_deref()),
        Some(Cmd::Soak {
            config,
            cycle,
            cycles,
            wait,
            json,
            out,
            sets,
            no_plot,
        }) => match find_launch_file(config.as_deref()) {
            Ok(config) => soak_command(&crate::soak::SoakOptions {
                run: crate::profile::FastRun {
                    config,
                    cycle,
                    cycles,
                    wait,
                    json,
                    out,
                    sets,
                },
                plot: !no_plot,
            }),
            Err(e) => {
                runtime::say!("error: {e}");
                1
            }
        },
        Some(Cmd::Profile {
            config,
            cycle,
            cycles,
            wait,
            json,
            out,
            sets,
            bare_samples,
        }) => profile_command(&crate::profile::ProfileOptions {
            run: crate::profile::FastRun {
                config: match find_launch_file(config.as_deref()) {
                    Ok(c) => c,
                    Err(e) => {
                        runtime::say!("error: {e}");
                        return 1;
                    }
                },
                cycle,
                cycles,
                wait,
                json,
                out,
                sets,
            },
            bare_samples: bare_samples.unwrap_or((cycles / 4).clamp(1, 2500)),
        }),
        Some(Cmd::Status { run }) => status_command(run),
        Some(Cmd::Goal(a)) => crate::goal_cmd::goal_command(&a),
        Some(Cmd::Sweep(a)) => sweep_cmd::sweep_command(&a),
        Some(Cmd::Clean) => crate::clean::clean_command(),
        Some(Cmd::Repair { run }) => match export::repair::repair_run(&run) {
            Ok(r) => {
                outln!(
                    "repaired {}/run.mcap: {} messages, {} channels, {} attachments recovered \
                     (reading stopped at {}); the original is {}",
                    run.display(),
                    r.messages,
                    r.channels,
                    r.attachments,
                    r.stopped_at,
                    run.join(export::repair::CUT_FILE).display()
                );
                0
            }
            Err(e) => {
                runtime::say!("error: {e}");
                1
            }
        },
        Some(Cmd::Export { run, out }) => {
            warn_if_cut_short(&run);
            let out = out.unwrap_or_else(|| run.join("csv"));
            match export::export_csv(&run, &out) {
                Ok(files) => {
                    for f in files {
                        outln!("{}", f.display());
                    }
                    for why in export::not_exported(&run) {
                        runtime::say!("{why}");
                    }
                    0
                }
                Err(e) => {
                    runtime::say!("error: {e}");
                    1
                }
            }
        }
    }
}

/// Says so on stderr when a run's run.mcap was cut short (or repaired after it was).
fn warn_if_cut_short(run: &Path) {
    if let Some(w) = export::repair::mcap_integrity(run).warning(run) {
        runtime::say!("{w}");
    }
}

fn status_command(run: Option<PathBuf>) -> i32 {
    let dir = run.or_else(|| crate::status::newest_run(Path::new("runs")));
    let Some(dir) = dir else {
        runtime::say!("error: no run directory given and none with a status.json under runs/");
        return 1;
    };
    match crate::status::render(&dir) {
        Ok(text) => {
            out!("{text}");
            0
        }
        Err(e) => {
            runtime::say!("error: {e}");
            1
        }
    }
}

fn run_process(args: &[OsString]) -> i32 {
    let Some(name) = args.first().and_then(|a| a.to_str()) else {
        runtime::say!("apf-nav __process: which process? (sim-robot, serial-io, virtual-mcu, replay, odometry, planner, route, range-sensor, logger, foxglove, zenoh)");
        return 2;
    };
    let args = args.to_vec();
    match name {
        "sim-robot" => sim_robot::node::main_entry(args),
        "odometry" => odometry::node::main_entry(args),
        "planner" => planner::node::main_entry(args),
        "range-sensor" => range_sensor::node::main_entry(args),
        "route" => route_process::node::main_entry(args),
        "logger" => logger::node::main_entry(args),
        #[cfg(feature = "foxglove")]
        "foxglove" => foxglove_bridge::node::main_entry(args),
        #[cfg(not(feature = "foxglove"))]
        "foxglove" => {
            runtime::say!(
                "apf-nav __process foxglove: {}",
                crate::features::FOXGLOVE.not_built()
            );
            1
        }
        "serial-io" => serial_io::node::main_entry(args),
        "virtual-mcu" => virtual_mcu::node::main_entry(args),
        "replay" => replay::node::main_entry(args),
        #[cfg(feature = "zenoh")]
        "zenoh" => zenoh_bridge::node::main_entry(args),
        #[cfg(not(feature = "zenoh"))]
        "zenoh" => {
            runtime::say!(
                "apf-nav __process zenoh: {}",
                crate::features::ZENOH.not_built()
            );
            1
        }
        "bare-hop-pub" => crate::barehop::publisher_entry(args),
        "bare-hop-sub" => crate::barehop::subscriber_entry(args),
        "bare-chain" => crate::barehop::chain_entry(args),
        other => {
            runtime::say!("apf-nav __process: unknown process {other:?}");
            2
        }
    }
}

fn validate(file: &Path, sets: &[String], swaps: &[String]) -> i32 {
    let launch = match Launch::load(file, sets, swaps) {
        Ok(l) => l,
        Err(e) => {
            runtime::say!("error: {e}");
            return 1;
        }
    };
    match Scenario::load(&launch.scenario_path()) {
        Ok((scenario, warnings)) => {
            for w in warnings {
                runtime::say!("warning: {w}");
            }
            if let Err(e) = launch.config.planner.settings.check(scenario.perception) {
                runtime::say!("error: {e}");
                return 1;
            }
            let sensor = match launch.sensor_implementation(&scenario) {
                Ok(s) => s,
                Err(e) => {
                    runtime::say!("error: {e}");
                    return 1;
                }
            };
            if sensor == crate::config::Implementation::Off
                && scenario.perception == scenario::Perception::Sensed
            {
                runtime::say!(
                    "warning: the scenario's perception is \"sensed\" but sensor.impl is \"off\": the planner sees no obstacle"
                );
            }
            outln!(
                "{}: valid (scenario {}, cycle {:?}, link {}, sensor {})",
                file.display(),
                launch.scenario_path().display(),
                launch.config.cycle,
                launch.config.link.implementation.name(),
                sensor.name()
            );
            0
        }
        Err(e) => {
            runtime::say!("error: {e}");
            1
        }
    }
}

fn parse_namespace(s: &str) -> Result<String, String> {
    crate::lock::check_namespace(s).map(|()| s.to_string())
}

/// The launch file to use: the one given, else `launch.toml` in the current directory or the
/// nearest parent that has one (as cargo finds Cargo.toml), else the project's beside the
/// binary (`target/release/apf-nav` of a checkout). The error lists every place looked at.
pub fn find_launch_file(given: Option<&Path>) -> Result<PathBuf, String> {
    if let Some(path) = given {
        return Ok(path.to_path_buf());
    }
    let mut looked = Vec::new();
    let cwd =
        std::env::current_dir().map_err(|e| format!("cannot read the current directory: {e}"))?;
    let exe_dir = std::env::current_exe()
        .ok()
        .and_then(|e| e.parent().map(Path::to_path_buf));
    for start in std::iter::once(cwd).chain(exe_dir) {
        for dir in start.ancestors() {
            let candidate = dir.join("launch.toml");
            if candidate.is_file() {
                return Ok(candidate);
            }
            let shown = dir.display().to_string();
            if !looked.contains(&shown) {
                looked.push(shown);
            }
        }
    }
    Err(format!(
        "no launch.toml found (give one with --config FILE); looked in {}",
        looked.join(", ")
    ))
}

fn run_command(r: &RunArgs) -> i32 {
    let config = match find_launch_file(r.config.as_deref()) {
        Ok(c) => c,
        Err(e) => {
            runtime::say!("error: {e}");
            return 1;
        }
    };
    let launch = match Launch::load(&config, &r.all_sets(), &r.swaps) {
        Ok(l) => l,
        Err(e) => {
            runtime::say!("error: {e}");
            return 1;
        }
    };
    let options = RunOptions {
        out: r.out.clone(),
        max_duration: r.max_duration,
        quiet: r.quiet,
        namespace: r.namespace.clone(),
        until_link_exits: false,
        report: true,
        force: r.force,
    };
    match run(&launch, &options) {
        Ok(result) => {
            outln!("run directory: {}", result.run_dir.display());
            crate::exit::of_end_reason(result.summary.outcome.end_reason.name())
        }
        Err(e) => {
            runtime::say!("error: {e}");
            e.exit_code()
        }
    }
}

/// Prints an error the way every subcommand does, and gives the exit code 1.
fn fail(e: &dyn std::error::Error) -> i32 {
    runtime::say!("error: {e}");
    1
}

fn parse_aggregation(name: &str) -> Result<apf::AggregationChoice, String> {
    apf::AggregationChoice::from_name(name)
        .ok_or_else(|| format!("{name:?} is not an aggregation: clusters or sectors"))
}

fn simulate_command(
    path: &Path,
    experiment: Option<u8>,
    aggregation: apf::AggregationChoice,
    variant: apf::PlannerVariant,
) -> i32 {
    let scenario = match Scenario::load(path) {
        Ok((s, warnings)) => {
            for w in warnings {
                runtime::say!("warning: {w}");
            }
            s
        }
        Err(e) => {
            runtime::say!("error: {e}");
            return 1;
        }
    };
    let all = [
        (1, "no vortex field", MissionOptions::EXPERIMENT_1),
        (
            2,
            "vortex field and prediction",
            MissionOptions::EXPERIMENT_2,
        ),
        (
            3,
            "vortex field, no prediction, no lag update",
            MissionOptions::EXPERIMENT_3,
        ),
    ];
    for (n, what, opts) in all {
        if experiment.is_some_and(|e| e != n) {
            continue;
        }
        let opts = MissionOptions {
            planner: apf::PlannerSettings {
                aggregation,
                variant,
                ..opts.planner
            },
            ..opts
        };
        if let Err(e) = opts.planner.check(scenario.perception) {
            runtime::say!("error: {e}");
            return 1;
        }
        let (o, _) = simulate(&scenario, &opts);
        let mut line = format!(
            "experiment {n} ({what}): {} after {} cycles ({:.1} s robot time); final true pose ({:.3}, {:.3}); {}; min clearance {:.3} m",
            o.end_reason.name(), o.cycles, o.duration_s, o.final_pose.x_m, o.final_pose.y_m,
            o.estimate_and_truth(), o.min_clearance_m
        );
        if !o.disagreement_note().is_empty() {
            line += &format!(" ({})", o.disagreement_note());
        }
        if let Some(c) = o.collision {
            line += &format!(
                "; collision at ({:.3}, {:.3}) in cycle {}",
                c.x_m, c.y_m, c.cycle
            );
        }
        outln!("{line}");
        if o.goals.len() > 1 {
            for g in &o.goals {
                outln!("  {}", describe_goal(g));
            }
        }
    }
    0
}

/// One goal's outcome on one line: `goal 2 (scenario) at (2.800, 1.400): reached after 57
/// cycles (27.4 s); estimate 0.183 m, truth 0.150 m from it`.
pub fn describe_goal(g: &mission::GoalRecord) -> String {
    let mut s = format!(
        "goal {} ({}) at ({:.3}, {:.3}): {}",
        g.id, g.source, g.x_m, g.y_m, g.outcome
    );
    if let Some(why) = g.refusal {
        s += &format!(" ({why})");
    }
    s += &format!(" after {} cycles ({:.1} s)", g.cycles, g.time_s);
    if let Some(e) = g.estimated_error_m {
        s += &format!("; estimate {e:.3} m");
    }
    if let Some(t) = g.true_error_m {
        s += &format!(", truth {t:.3} m");
    }
    s + " from it"
}

fn plot_command(runs: &[PathBuf], scenario: Option<&Path>, out: Option<&Path>) -> i32 {
    let scenario_path = scenario
        .map(Path::to_path_buf)
        .unwrap_or_else(|| runs[0].join("scenario.toml"));
    let scenario = match Scenario::load(&scenario_path) {
        Ok((s, _)) => s,
        Err(e) => {
            runtime::say!("error: {e}");
            return 1;
        }
    };
    for run in runs {
        warn_if_cut_short(run);
    }
    // One run without --out: its own pictures. Otherwise only the trajectory picture asked for
    // (the overlay of several), and no run's pictures touched.
    if let ([run], None) = (runs, out) {
        match plots::plot_run(run, &scenario) {
            Ok(files) => {
                for f in files {
                    outln!("{}", f.display());
                }
            }
            Err(e) => {
                runtime::say!("error: {}: {e}", run.display());
                return 1;
            }
        }
    }
    if runs.len() > 1 || out.is_some() {
        let out = out.unwrap_or(Path::new("trajectories.svg"));
        let labelled: Vec<(String, &Path)> = runs
            .iter()
            .map(|r| {
                let label = r.file_name().map_or_else(
                    || r.display().to_string(),
                    |n| n.to_string_lossy().into_owned(),
                );
                (label, r.as_path())
            })
            .collect();
        let refs: Vec<(&str, &Path)> = labelled.iter().map(|(l, p)| (l.as_str(), *p)).collect();
        if let Err(e) = plots::trajectory_svg(&refs, &scenario, out) {
            runtime::say!("error: {}: {e}", out.display());
            return 1;
        }
        outln!("{}", out.display());
    }
    0
}

fn soak_command(opts: &crate::soak::SoakOptions) -> i32 {
    match crate::soak::soak(opts) {
        Ok(s) => {
            outln!("{}", crate::soak::report(&s));
            0
        }
        Err(e) => fail(&e),
    }
}

fn profile_command(opts: &crate::profile::ProfileOptions) -> i32 {
    match crate::profile::profile(opts) {
        Ok(p) => {
            outln!(
                "{}",
                crate::latency_table(&p.latency_us, p.budget_us, p.deadline_misses)
            );
            let f = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.1}"));
            let r = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.2}"));
            let e2e = p.latency_us.get("e2e").and_then(|e| e.p50);
            for (window, stats, samples) in [
                (
                    "interleaved with",
                    &p.bare_chain_interleaved_e2e_us,
                    p.bare_chain_interleaved_samples,
                ),
                (
                    "before",
                    &p.bare_chain_before_e2e_us,
                    p.bare_chain_before_samples,
                ),
                ("after", &p.bare_chain_e2e_us, p.bare_chain_samples),
            ] {
                outln!(
                    "bare iceoryx2 chain link -> odometry -> planner -> link, {window} the pipeline ({samples} cycles, wait {}, same cores, empty steps): e2e p50 {} us, p99 {} us, max {} us",
                    p.wait_strategy,
                    f(stats.p50),
                    f(stats.p99),
                    f(stats.max)
                );
            }
            outln!(
                "overhead: pipeline e2e p50 {} us / interleaved bare chain e2e p50 {} us = {}",
                f(e2e),
                f(p.bare_chain_interleaved_e2e_us.p50),
                r(p.overhead_ratio)
            );
            outln!(
                "separate windows: pipeline e2e p50 / mean bare chain e2e p50 {} us = {} (the two windows differ by {})",
                f(match (p.bare_chain_before_e2e_us.p50, p.bare_chain_e2e_us.p50) {
                    (Some(a), Some(b)) => Some((a + b) / 2.0),
                    _ => None,
                }),
                r(p.overhead_ratio_windows),
                r(p.bare_chain_spread)
            );
            outln!(
                "stage compute (odometry + planner p50) / pipeline e2e p50 = {}",
                r(p.stage_compute_share)
            );
            outln!(
                "bare iceoryx2 hop ({} samples, wait {}): p50 {} us, p99 {} us, max {} us",
                p.bare_hop_samples,
                p.wait_strategy,
                f(p.bare_hop_us.p50),
                f(p.bare_hop_us.p99),
                f(p.bare_hop_us.max)
            );
            outln!(
                "pipeline e2e p50 / ({} x bare hop p50) = {}",
                p.hops,
                r(p.overhead_ratio_vs_hops)
            );
            outln!(
                "cycles {}  deadline misses {}  peak RSS (KiB) {}",
                p.cycles.map_or("null".to_string(), |c| c.to_string()),
                p.deadline_misses,
                serde_json::to_string(&p.max_rss_kib).unwrap_or_default()
            );
            outln!("run directory: {}", p.run_dir);
            0
        }
        Err(e) => fail(&e),
    }
}

#[cfg(test)]
mod help_tests {
    use super::*;
    use clap::CommandFactory;

    /// Every flag and argument of every subcommand says what it is for in `--help`.
    #[test]
    fn every_flag_has_help_text() {
        fn check(cmd: &clap::Command, path: &str, missing: &mut Vec<String>) {
            for arg in cmd.get_arguments() {
                let id = arg.get_id().as_str();
                if id == "help" || id == "version" {
                    continue;
                }
                if arg.get_help().is_none() && arg.get_long_help().is_none() {
                    missing.push(format!("{path} {id}"));
                }
            }
            for sub in cmd.get_subcommands() {
                check(sub, &format!("{path} {}", sub.get_name()), missing);
            }
        }
        let mut missing = Vec::new();
        check(&Cli::command(), "apf-nav", &mut missing);
        assert!(missing.is_empty(), "no help text: {missing:?}");
    }
}
