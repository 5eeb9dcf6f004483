//! `apf-nav profile`: the simulated pipeline at a fast cycle for many cycles, and in the same
//! invocation two bare iceoryx2 baselines with the same wait strategy and services:
//!
//! - the bare chain: the pipeline's ring of hops (link core -> odometry core -> planner core
//!   -> link core) with empty steps, once before the pipeline and once after it;
//!   `overhead_ratio` = pipeline e2e p50 / the mean of the two windows' bare chain e2e p50,
//!   what our code adds on top of iceoryx2, and `bare_chain_spread` = how far the two
//!   windows differ, the noise floor a ratio is read against;
//! - the bare hop: one hop from the link's core to odometry's, as before
//!   (`overhead_ratio_vs_hops` = e2e p50 / (3 x bare hop p50)).

use crate::barehop::{ChainCounters, HopCounters};
use crate::config::Launch;
use crate::error::RunError;
use crate::latency::{DeadlineMiss, LatencyStats, LatencyTable, HOPS};
use crate::run::resources::ResourceWatch;
use crate::run::{run, RunOptions};
use runtime::{Bus, LinkCounters};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::{Duration, Instant};

#[derive(Debug, Clone)]
pub struct ProfileOptions {
    pub run: FastRun,
    /// Samples of each bare baseline (at the same cycle).
    pub bare_samples: u64,
}

/// The fast run that `profile` and `soak` both make: the launch file, its cycle and length,
/// the wait every process uses, where the results go, and the overrides.
#[derive(Debug, Clone)]
pub struct FastRun {
    pub config: PathBuf,
    pub cycle: Duration,
    pub cycles: u64,
    pub wait: String,
    pub json: Option<PathBuf>,
    pub out: Option<PathBuf>,
    pub sets: Vec<String>,
}

/// What `apf-nav profile` reports (and writes with `--json`).
#[derive(Debug, Clone, Serialize)]
pub struct Profile {
    pub latency_us: LatencyTable,
    /// The bare chain's telemetry -> setpoint round trip, in the window after the pipeline.
    pub bare_chain_e2e_us: LatencyStats,
    /// Cycles of the bare chain whose setpoint came back (after the pipeline).
    pub bare_chain_samples: u64,
    /// The same bare chain in the window before the pipeline.
    pub bare_chain_before_e2e_us: LatencyStats,
    pub bare_chain_before_samples: u64,
    /// |before p50 - after p50| / their mean: how much the baseline moved between two windows
    /// of the same invocation. An `overhead_ratio` within this of 1 is not told apart from
    /// the bare chain.
    pub bare_chain_spread: Option<f64>,
    /// The same bare chain beside the pipeline, in the same time window: each of its cycles
    /// half a cycle after one of the pipeline's (the bare link takes the pipeline's phase from
    /// its cycle reports), so both see the same host.
    pub bare_chain_interleaved_e2e_us: LatencyStats,
    pub bare_chain_interleaved_samples: u64,
    /// Pipeline e2e p50 / the interleaved bare chain's e2e p50: what our code adds on top of
    /// iceoryx2, both measured in one window.
    pub overhead_ratio: Option<f64>,
    /// Pipeline e2e p50 / the mean of the two separate windows' bare chain e2e p50s.
    pub overhead_ratio_windows: Option<f64>,
    /// (odometry p50 + planner p50) / pipeline e2e p50: the share of the cycle's path that is
    /// the two stages' own compute (their steps and the runner around them), from the
    /// pipeline's own stamps, so no other window's noise is in it.
    pub stage_compute_share: Option<f64>,
    pub bare_hop_us: LatencyStats,
    pub bare_hop_samples: u64,
    pub hops: u32,
    /// Pipeline e2e p50 / (hops x bare hop p50).
    pub overhead_ratio_vs_hops: Option<f64>,
    pub cycles: Option<u64>,
    pub cycle_us: f64,
    pub budget_us: f64,
    pub deadline_misses: u64,
    pub deadline_misses_stage_compute: u64,
    pub deadline_misses_host_stall: u64,
    pub deadline_miss_log: Vec<DeadlineMiss>,
    pub wait_strategy: String,
    pub max_rss_kib: BTreeMap<String, Option<i64>>,
    pub resources: ResourceWatch,
    pub run_dir: String,
}

fn read_counters<C: serde::de::DeserializeOwned>(path: &Path) -> Option<C> {
    runtime::read_counters::<C>(path).map(|f| f.counters)
}

/// A baseline process (`apf-nav __process NAME ...`) in `namespace`, pinned to `core`.
fn helper(
    name: &str,
    namespace: &str,
    opts: &ProfileOptions,
    core: Option<usize>,
    facts: &Path,
) -> Result<Command, RunError> {
    helper_counting(name, namespace, opts, opts.bare_samples, core, facts)
}

/// [`helper`] for `count` samples.
fn helper_counting(
    name: &str,
    namespace: &str,
    opts: &ProfileOptions,
    count: u64,
    core: Option<usize>,
    facts: &Path,
) -> Result<Command, RunError> {
    let exe = std::env::current_exe().map_err(RunError::Exe)?;
    let cycle = humantime::format_duration(opts.run.cycle)
        .to_string()
        .replace(' ', "");
    let mut c = Command::new(exe);
    c.args(["__process", name])
        .args([
            "--namespace",
            namespace,
            "--cycle",
            &cycle,
            "--wait",
            &opts.run.wait,
        ])
        .arg("--count")
        .arg(count.to_string())
        .arg("--facts")
        .arg(facts);
    if let Some(core) = core {
        c.arg("--core").arg(core.to_string());
    }
    Ok(c)
}

fn spawn(mut c: Command, what: &str) -> Result<Child, RunError> {
    c.spawn().map_err(|source| RunError::Spawn {
        what: format!("cannot start the {what}"),
        source,
    })
}

/// Ends a helper: waits up to `grace` for it to end by itself, then SIGTERM.
fn end(mut child: Child, grace: Duration) {
    let deadline = Instant::now() + grace;
    while Instant::now() < deadline {
        if child.try_wait().ok().flatten().is_some() {
            return;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    // SAFETY: signalling our own child.
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let _ = child.wait();
}

/// Two processes, publisher pinned like the link and subscriber like odometry.
fn bare_hop(launch: &Launch, opts: &ProfileOptions, dir: &Path) -> Result<HopCounters, RunError> {
    let namespace = format!("bare{}", std::process::id());
    let sub_facts = dir.join("bare-hop-sub.json");
    let sub = spawn(
        helper(
            "bare-hop-sub",
            &namespace,
            opts,
            launch.config.odometry.core,
            &sub_facts,
        )?,
        "bare-hop subscriber",
    )?;
    let publisher = helper(
        "bare-hop-pub",
        &namespace,
        opts,
        launch.config.link.core,
        &dir.join("bare-hop-pub.json"),
    )?
    .status()
    .map_err(|source| RunError::Spawn {
        what: "cannot run the bare-hop publisher".into(),
        source,
    })?;
    // The subscriber stops when it has every sample; if some were lost it would wait forever.
    end(sub, Duration::from_secs(5));
    let _ = Bus::remove_namespace_segment(&namespace);
    if !publisher.success() {
        return Err(RunError::Profile(format!(
            "the bare-hop publisher failed ({publisher})"
        )));
    }
    Ok(read_counters(&sub_facts).unwrap_or_default())
}

/// One place of a bare chain (`--role`) in `namespace`, for `count` cycles, its facts in `dir`.
fn chain_place(
    role: &str,
    namespace: &str,
    opts: &ProfileOptions,
    count: u64,
    core: Option<usize>,
    dir: &Path,
) -> Result<Command, RunError> {
    let facts = dir.join(format!("bare-chain-{role}.json"));
    let mut cmd = helper_counting("bare-chain", namespace, opts, count, core, &facts)?;
    cmd.args(["--role", role]);
    Ok(cmd)
}

/// The pipeline's ring with empty steps, each place on its pipeline core.
fn bare_chain(
    launch: &Launch,
    opts: &ProfileOptions,
    dir: &Path,
) -> Result<ChainCounters, RunError> {
    let namespace = format!("chain{}", std::process::id());
    let c = &launch.config;
    let place =
        |role: &str, core| chain_place(role, &namespace, opts, opts.bare_samples, core, dir);
    let planner = spawn(place("planner", c.planner.core)?, "bare-chain planner")?;
    let odometry = match spawn(place("odometry", c.odometry.core)?, "bare-chain odometry") {
        Ok(o) => o,
        Err(e) => {
            end(planner, Duration::ZERO);
            return Err(e);
        }
    };
    let link = place("link", c.link.core)?.status();
    // Upstream first, as the launcher stops a run.
    end(odometry, Duration::ZERO);
    end(planner, Duration::ZERO);
    let _ = Bus::remove_namespace_segment(&namespace);
    let link = link.map_err(|source| RunError::Spawn {
        what: "cannot run the bare-chain link".into(),
        source,
    })?;
    if !link.success() {
        return Err(RunError::Profile(format!(
            "the bare-chain link failed ({link})"
        )));
    }
    Ok(read_counters(&dir.join("bare-chain-link.json")).unwrap_or_default())
}

/// The bare chain running beside the pipeline, half a cycle after each of its cycles
/// (`--interleave-with`): started before the pipeline, ended after it.
struct Interleaved {
    namespace: String,
    link: Child,
    relays: Vec<Child>,
}

impl Interleaved {
    fn start(
        launch: &Launch,
        opts: &ProfileOptions,
        pipeline_namespace: &str,
        dir: &Path,
    ) -> Result<Self, RunError> {
        let namespace = format!("ichain{}", std::process::id());
        let c = &launch.config;
        let place =
            |role: &str, core| chain_place(role, &namespace, opts, opts.run.cycles, core, dir);
        let mut relays = vec![spawn(
            place("planner", c.planner.core)?,
            "interleaved planner",
        )?];
        let started =
            spawn(place("odometry", c.odometry.core)?, "interleaved odometry").and_then(|o| {
                relays.push(o);
                let mut link = place("link", c.link.core)?;
                link.args(["--interleave-with", pipeline_namespace]);
                spawn(link, "interleaved bare-chain link")
            });
        match started {
            Ok(link) => Ok(Self {
                namespace,
                link,
                relays,
            }),
            Err(e) => {
                for r in relays {
                    end(r, Duration::ZERO);
                }
                let _ = Bus::remove_namespace_segment(&namespace);
                Err(e)
            }
        }
    }

    /// Waits for the link (it leaves before the pipeline's last cycles), then ends the relays.
    fn finish(self, grace: Duration) {
        end(self.link, grace);
        for r in self.relays {
            end(r, Duration::ZERO);
        }
        let _ = Bus::remove_namespace_segment(&self.namespace);
    }
}

/// Moves a bare chain's facts into the run's facts (as `<prefix>-*.json`), or drops them
/// when the run did not happen; `from` is removed either way.
fn move_facts(from: &Path, to: Option<&Path>, prefix: &str) {
    if let (Some(to), Ok(entries)) = (to, std::fs::read_dir(from)) {
        for e in entries.flatten() {
            let name = format!("{prefix}-{}", e.file_name().to_string_lossy());
            // A copy: the temporary directory may be on another file system.
            let _ = std::fs::copy(e.path(), to.join(name));
        }
    }
    let _ = std::fs::remove_dir_all(from);
}

fn ratio(num: Option<f64>, den: Option<f64>) -> Option<f64> {
    match (num, den) {
        (Some(n), Some(d)) if d > 0.0 => Some(n / d),
        _ => None,
    }
}

/// The launch file with the settings of a fast real-time run: `cycle`, no time scaling, no
/// lockstep, `cycles` cycles, and `wait` in every slot that waits, with `sets` first.
pub(crate) fn fast_launch(run: &FastRun) -> Result<Launch, RunError> {
    let FastRun {
        config,
        cycle,
        cycles,
        wait,
        sets,
        ..
    } = run;
    let (cycle, cycles) = (*cycle, *cycles);
    let cycle_text = humantime::format_duration(cycle)
        .to_string()
        .replace(' ', "");
    let mut sets = sets.to_vec();
    sets.extend([
        format!("cycle=\"{cycle_text}\""),
        "sim.time_scale=1".into(),
        "sim.lockstep=false".into(),
        format!("sim.max_cycles={cycles}"),
    ]);
    for slot in ["link", "odometry", "planner", "logger"] {
        sets.push(format!("{slot}.wait=\"{wait}\""));
    }
    Ok(Launch::load(config, &sets, &[])?)
}

/// Runs `launch` (from [`fast_launch`]) quietly until the link has done its `cycles`.
pub(crate) fn run_fast(
    launch: &Launch,
    cycle: Duration,
    cycles: u64,
    out: Option<PathBuf>,
    namespace: Option<String>,
) -> Result<crate::run::RunResult, RunError> {
    let wall = cycle.mul_f64(cycles as f64 * 1.5) + Duration::from_secs(60);
    run(
        launch,
        &RunOptions {
            out,
            max_duration: Some(wall),
            quiet: true,
            until_link_exits: true,
            namespace,
            report: false,
            force: false,
        },
    )
}

pub fn profile(opts: &ProfileOptions) -> Result<Profile, RunError> {
    let launch = fast_launch(&opts.run)?;
    // The run directory comes with the run: the facts of the chains that run before it or
    // beside it wait in temporary directories, then move into it.
    let temp = |what: &str| {
        let d = std::env::temp_dir().join(format!("apfnav-bare-{what}-{}", std::process::id()));
        std::fs::create_dir_all(&d).map_err(|source| RunError::Write {
            path: d.clone(),
            source,
        })?;
        Ok::<_, RunError>(d)
    };
    let (before_dir, beside_dir) = (temp("before")?, temp("interleaved")?);
    let pipeline_namespace = format!("prof{}", std::process::id());
    let before = bare_chain(&launch, opts, &before_dir);
    let result = before.and_then(|before| {
        let beside = Interleaved::start(&launch, opts, &pipeline_namespace, &beside_dir)?;
        let run = run_fast(
            &launch,
            opts.run.cycle,
            opts.run.cycles,
            opts.run.out.clone(),
            Some(pipeline_namespace.clone()),
        );
        beside.finish(Duration::from_secs(5));
        run.map(|r| (before, r))
    });
    let facts = result.as_ref().ok().map(|(_, r)| r.run_dir.join("facts"));
    move_facts(&before_dir, facts.as_deref(), "before");
    move_facts(&beside_dir, facts.as_deref(), "interleaved");
    let (before, result) = result?;
    let s = result.summary;
    let facts = result.run_dir.join("facts");
    let beside: ChainCounters =
        read_counters(&facts.join("interleaved-bare-chain-link.json")).unwrap_or_default();
    let chain = bare_chain(&launch, opts, &facts)?;
    let hop = bare_hop(&launch, opts, &facts)?;
    let e2e_p50 = s.latency_us.get("e2e").and_then(|e| e.p50);
    let bare_mean = match (before.e2e_us.p50, chain.e2e_us.p50) {
        (Some(a), Some(b)) => Some((a + b) / 2.0),
        _ => None,
    };
    let spread = match (before.e2e_us.p50, chain.e2e_us.p50) {
        (Some(a), Some(b)) => ratio(Some((a - b).abs()), bare_mean),
        _ => None,
    };
    let compute = ["odometry", "planner"]
        .iter()
        .map(|k| s.latency_us.get(*k).and_then(|e| e.p50))
        .sum::<Option<f64>>();
    let out = Profile {
        bare_chain_e2e_us: chain.e2e_us,
        bare_chain_samples: chain.answered,
        bare_chain_before_e2e_us: before.e2e_us,
        bare_chain_before_samples: before.answered,
        bare_chain_spread: spread,
        bare_chain_interleaved_e2e_us: beside.e2e_us,
        bare_chain_interleaved_samples: beside.answered,
        overhead_ratio: ratio(e2e_p50, beside.e2e_us.p50),
        overhead_ratio_windows: ratio(e2e_p50, bare_mean),
        stage_compute_share: ratio(compute, e2e_p50),
        bare_hop_us: hop.hop_us,
        bare_hop_samples: hop.received,
        hops: HOPS,
        overhead_ratio_vs_hops: ratio(e2e_p50, hop.hop_us.p50.map(|h| HOPS as f64 * h)),
        cycles: s
            .processes
            .get("link")
            .and_then(|p| p.counters::<LinkCounters>())
            .map(|c| c.cycles),
        cycle_us: opts.run.cycle.as_secs_f64() * 1e6,
        budget_us: s.budget_us,
        deadline_misses: s.deadline_misses,
        deadline_misses_stage_compute: s.deadline_misses_stage_compute,
        deadline_misses_host_stall: s.deadline_misses_host_stall,
        deadline_miss_log: s.deadline_miss_log,
        wait_strategy: opts.run.wait.clone(),
        max_rss_kib: s
            .processes
            .iter()
            .map(|(k, p)| (k.clone(), p.usage().map(|u| u.max_rss_kib)))
            .collect(),
        resources: s.resources,
        run_dir: result.run_dir.display().to_string(),
        latency_us: s.latency_us,
    };
    if let Some(path) = &opts.run.json {
        let bytes = serde_json::to_vec_pretty(&serde_json::to_value(&out)?)?;
        std::fs::write(path, bytes).map_err(|source| RunError::Write {
            path: path.clone(),
            source,
        })?;
    }
    Ok(out)
}
