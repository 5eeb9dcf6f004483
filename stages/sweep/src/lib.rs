//! Many in-process missions: random obstacle fields crossed with a grid of planner
//! parameters, each run with [`mission::simulate`] (no iceoryx2), on all cores with rayon.
//!
//! - [`field`]: the random field generator (deterministic per seed; documented there);
//! - [`cycle`]: the robot timing of a cycle that keeps the 33 ms PI period, and the serial wire
//!   time that bounds the cycle;
//! - this module: the sweep's grid ([`SweepSpec`]), one run ([`run_job`]), all of them
//!   ([`run_sweep`]), the rows ([`Row`], [`to_csv`]), the summaries ([`summarize`]) and the command
//!   that reproduces one row ([`repro_command`]).
//!
//! The robot's body radius is the constant [`BODY_RADIUS_M`] (0.1 m) here: the scenario crate's
//! `robot.body_radius_m` is being added in parallel and will replace it after the merge.

pub mod bounds;
pub mod cycle;
pub mod field;

use apf::PlannerVariant;
use mission::{simulate, MissionOptions};
use rayon::prelude::*;
use scenario::Scenario;
use serde::Serialize;

/// The robot's body radius: a run whose true path comes closer than this to an obstacle's surface
/// collided; the generator keeps obstacles away from start and goal by twice this.
pub const BODY_RADIUS_M: f64 = 0.1;

/// The planner parameters of one run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunParams {
    pub variant: PlannerVariant,
    pub cycle_s: f64,
    pub noise_std_rad_s: f64,
    pub xi: f64,
    pub eta: f64,
}

/// What a sweep runs: fields (random, or one given scenario repeated with other noise seeds)
/// crossed with every combination of the parameter lists.
#[derive(Debug, Clone)]
pub struct SweepSpec {
    /// The first field seed; field `i` of density `d` has seed `seed + d * fields + i`.
    pub seed: u64,
    /// Random fields per density (or repeats of the given scenario).
    pub fields: u64,
    /// Obstacles per square metre of the generator's box.
    pub densities: Vec<f64>,
    pub variants: Vec<PlannerVariant>,
    pub cycles_s: Vec<f64>,
    pub noises_rad_s: Vec<f64>,
    pub xis: Vec<f64>,
    pub etas: Vec<f64>,
    /// Run this scenario instead of random fields (densities ignored; the seed is the noise's).
    pub scenario: Option<Scenario>,
    /// Only this field seed (reproduces one row with the rest of the grid narrowed to it).
    pub only: Option<u64>,
}

impl SweepSpec {
    /// 1,000 fields (5 densities x 200), both variants, the paper's other settings.
    pub fn default_fields() -> Self {
        let p = Scenario::paper();
        Self {
            seed: 1,
            fields: 200,
            densities: vec![0.25, 0.5, 0.75, 1.0, 1.25],
            variants: vec![PlannerVariant::Paper, PlannerVariant::Escape],
            cycles_s: vec![MissionOptions::EXPERIMENT_2.cycle_s],
            noises_rad_s: vec![0.0],
            xis: vec![p.apf.xi],
            etas: vec![p.apf.eta],
            scenario: None,
            only: None,
        }
    }
}

/// One run to do: a field and the parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Job {
    pub field_seed: u64,
    /// NaN for a given scenario.
    pub density: f64,
    pub params: RunParams,
}

/// The fields of a sweep, in order: (seed, density), density NaN for a given scenario.
fn field_count(spec: &SweepSpec) -> Option<u64> {
    let per_density = if spec.only.is_some() { 1 } else { spec.fields };
    if spec.scenario.is_some() {
        Some(per_density)
    } else {
        per_density.checked_mul(spec.densities.len() as u64)
    }
}

/// How many runs a sweep has (fields times the grid), or None past u64.
pub fn job_count(spec: &SweepSpec) -> Option<u64> {
    [
        spec.variants.len(),
        spec.cycles_s.len(),
        spec.noises_rad_s.len(),
        spec.xis.len(),
        spec.etas.len(),
    ]
    .into_iter()
    .try_fold(field_count(spec)?, |n, len| n.checked_mul(len as u64))
}

/// Run `index` of a sweep (below [`job_count`]), in a fixed order: fields outermost, then
/// variant, cycle, noise, xi, eta. Computed from the index alone, so no list of every run is
/// ever built.
pub fn job_at(spec: &SweepSpec, index: u64) -> Job {
    let mut rest = index;
    let mut digit = |len: usize| {
        let len = len.max(1) as u64;
        let d = rest % len;
        rest /= len;
        d as usize
    };
    let eta = spec.etas[digit(spec.etas.len())];
    let xi = spec.xis[digit(spec.xis.len())];
    let noise_std_rad_s = spec.noises_rad_s[digit(spec.noises_rad_s.len())];
    let cycle_s = spec.cycles_s[digit(spec.cycles_s.len())];
    let variant = spec.variants[digit(spec.variants.len())];
    let field = rest;
    let per_density = if spec.only.is_some() {
        1
    } else {
        spec.fields.max(1)
    };
    let (d_index, i) = (field / per_density, field % per_density);
    let density = if spec.scenario.is_some() {
        f64::NAN
    } else {
        spec.densities[d_index as usize]
    };
    let field_seed = match spec.only {
        Some(s) => s,
        None if spec.scenario.is_some() => spec.seed.wrapping_add(i),
        None => spec
            .seed
            .wrapping_add(d_index.wrapping_mul(spec.fields))
            .wrapping_add(i),
    };
    Job {
        field_seed,
        density,
        params: RunParams {
            variant,
            cycle_s,
            noise_std_rad_s,
            xi,
            eta,
        },
    }
}

/// Every run of a sweep, in the order of [`job_at`], made one at a time.
pub fn jobs(spec: &SweepSpec) -> impl Iterator<Item = Job> + '_ {
    (0..job_count(spec).unwrap_or(u64::MAX)).map(move |i| job_at(spec, i))
}

/// One row of `sweep.json` / `sweep.csv`: a run's field, parameters and outcome.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Row {
    pub field_seed: u64,
    /// Obstacles per square metre (null for a given scenario).
    pub density: Option<f64>,
    pub n_obstacles: usize,
    pub variant: &'static str,
    pub cycle_s: f64,
    pub pi_periods: u32,
    pub pi_period_s: f64,
    pub noise_std_rad_s: f64,
    pub xi: f64,
    pub eta: f64,
    /// `goal_reached`, `stalled`, `timeout`, `fault` or `collision`.
    pub outcome: &'static str,
    /// The verdict: the planner reported the goal reached, on odometry's estimate.
    pub reached: bool,
    /// The true final pose is inside the goal's precision circle (what happened, whatever the
    /// verdict).
    pub true_reached: bool,
    /// Distance from the true final pose to the goal.
    pub goal_error_m: f64,
    /// Distance from odometry's final estimate to the goal.
    pub estimate_goal_error_m: f64,
    /// Smallest distance from the robot's centre to an obstacle's surface over the true path
    /// (every integration step's segment, as the simulated robot measured it).
    pub min_clearance_m: f64,
    /// Length of the true path, cycle to cycle.
    pub path_length_m: f64,
    /// Robot time until the planner's verdict.
    pub time_s: f64,
    pub cycles: u64,
    pub vortex_cycles: u64,
    /// The simulated body touched an obstacle (the run ended as `collision`).
    pub collided: bool,
    /// A path that clears the body leads from the start to the goal on the route layer's grid
    /// (`stages::plan_known_route`, whatever the variant): the goal can be reached at all.
    pub solvable: bool,
}

/// The scenario a job runs on, with the job's gains and the robot timing of its cycle.
pub fn job_scenario(spec: &SweepSpec, job: &Job) -> Scenario {
    let mut s = match &spec.scenario {
        Some(s) => s.clone(),
        None => field::generate(job.field_seed, job.density),
    };
    s.apf.xi = job.params.xi;
    s.apf.eta = job.params.eta;
    s.robot = cycle::robot_for_cycle(&s.robot, job.params.cycle_s);
    s
}

/// Runs one job.
pub fn run_job(spec: &SweepSpec, job: &Job) -> Row {
    let scenario = job_scenario(spec, job);
    let base = MissionOptions::EXPERIMENT_2;
    let options = MissionOptions {
        cycle_s: job.params.cycle_s,
        planner: apf::PlannerSettings {
            variant: job.params.variant,
            ..base.planner
        },
        sim: plant::SimSettings {
            noise: job.params.noise_std_rad_s,
            seed: job.field_seed,
            ..base.sim
        },
        ..base
    };
    let (o, records) = simulate(&scenario, &options);
    // On the world as it is, also for a sensed scenario (the sweep knows what the robot does not).
    let known = stages::PlannerConfig {
        sensed: None,
        ..options.planner_config(&scenario)
    };
    let solvable = stages::plan_known_route(&known, &scenario).is_ok();
    let mut path_length_m = 0.0;
    let mut last = scenario.start_pose();
    for r in &records {
        let p = r.true_pose();
        if p.x_m.is_finite() && p.y_m.is_finite() {
            path_length_m += (p.x_m - last.x_m).hypot(p.y_m - last.y_m);
            last = p;
        }
    }
    Row {
        field_seed: job.field_seed,
        density: (!job.density.is_nan()).then_some(job.density),
        n_obstacles: scenario.obstacles.len(),
        variant: job.params.variant.name(),
        cycle_s: job.params.cycle_s,
        pi_periods: scenario.robot.pi_periods_per_cycle,
        pi_period_s: scenario.robot.pi_period_s(job.params.cycle_s),
        noise_std_rad_s: job.params.noise_std_rad_s,
        xi: job.params.xi,
        eta: job.params.eta,
        outcome: o.end_reason.name(),
        reached: o.reached,
        true_reached: o.truth.is_some_and(|t| t.inside_precision_circle),
        goal_error_m: o.goal_error_m,
        estimate_goal_error_m: o.estimate.goal_error_m,
        min_clearance_m: o.min_clearance_m,
        path_length_m,
        time_s: o.duration_s,
        cycles: o.cycles,
        vortex_cycles: o.vortex_cycles,
        collided: o.collision.is_some(),
        solvable,
    }
}

/// Runs every job on all cores; `progress` is called once per finished run (from any thread).
/// The rows come back in the order of [`jobs`], whatever the scheduling.
/// A spec past [`SweepSpec::check`]'s bounds runs nothing.
pub fn run_sweep(spec: &SweepSpec, progress: &(dyn Fn() + Sync)) -> Vec<Row> {
    if spec.check().is_err() {
        return Vec::new();
    }
    let n = job_count(spec).unwrap_or(0);
    (0..n)
        .into_par_iter()
        .map(|i| {
            let row = run_job(spec, &job_at(spec, i));
            progress();
            row
        })
        .collect()
}

/// The CSV columns, in the order of [`Row`]'s fields.
pub const CSV_HEADER: &str = "field_seed,density,n_obstacles,variant,cycle_s,pi_periods,pi_period_s,noise_std_rad_s,xi,eta,outcome,reached,true_reached,goal_error_m,estimate_goal_error_m,min_clearance_m,path_length_m,time_s,cycles,vortex_cycles,collided,solvable";

/// `sweep.csv`: a header and one line per row (an empty density for a given scenario).
pub fn to_csv(rows: &[Row]) -> String {
    let mut out = String::from(CSV_HEADER);
    out.push('\n');
    for r in rows {
        out.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            r.field_seed,
            r.density.map_or(String::new(), |d| d.to_string()),
            r.n_obstacles,
            r.variant,
            r.cycle_s,
            r.pi_periods,
            r.pi_period_s,
            r.noise_std_rad_s,
            r.xi,
            r.eta,
            r.outcome,
            r.reached,
            r.true_reached,
            r.goal_error_m,
            r.estimate_goal_error_m,
            r.min_clearance_m,
            r.path_length_m,
            r.time_s,
            r.cycles,
            r.vortex_cycles,
            r.collided,
            r.solvable
        ));
    }
    out
}

/// `sweep.json`: the rows as a JSON array.
pub fn to_json(rows: &[Row]) -> Result<String, serde_json::Error> {
    serde_json::to_string_pretty(rows)
}

/// Per variant, over the fields a path leads through (`solvable`): how many runs, the verdict's
/// successes, the true poses inside the precision circle, collisions, and the mean true goal
/// error of the runs the verdict calls reached.
pub fn solvable_table(rows: &[Row]) -> String {
    let mut variants: Vec<&str> = Vec::new();
    for r in rows {
        if !variants.contains(&r.variant) {
            variants.push(r.variant);
        }
    }
    let mut out = String::from(
        "variant  solvable_runs  reached  success  true_reached  true_success  true_goal_err_m  collisions\n",
    );
    for v in variants {
        let g: Vec<&Row> = rows
            .iter()
            .filter(|r| r.variant == v && r.solvable)
            .collect();
        let n = g.len();
        let reached: Vec<&&Row> = g.iter().filter(|r| r.reached).collect();
        let true_reached = g.iter().filter(|r| r.true_reached).count();
        let collisions = g.iter().filter(|r| r.collided).count();
        let pct = |k: usize| {
            if n == 0 {
                f64::NAN
            } else {
                100.0 * k as f64 / n as f64
            }
        };
        let mean_err = if reached.is_empty() {
            f64::NAN
        } else {
            reached.iter().map(|r| r.goal_error_m).sum::<f64>() / reached.len() as f64
        };
        out.push_str(&format!(
            "{v:<8} {n:>13}  {:>7}  {:>6.1}%  {true_reached:>12}  {:>11.1}%  {mean_err:>15.3}  {collisions:>10}\n",
            reached.len(),
            pct(reached.len()),
            pct(true_reached),
        ));
    }
    out
}

/// One line of the final table: a group of runs with the same parameters (and density when
/// grouped by it).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    pub variant: &'static str,
    pub cycle_s: f64,
    pub noise_std_rad_s: f64,
    pub xi: f64,
    pub eta: f64,
    pub density: Option<f64>,
    pub runs: usize,
    /// Runs the planner reported the goal reached (the verdict, on its estimate).
    pub reached: usize,
    /// Runs whose true final pose is inside the precision circle.
    pub true_reached: usize,
    /// `reached` over `runs`: the verdict's success rate.
    pub success_rate: f64,
    /// Means over the group's reached runs (NaN if none); the goal error is the true one.
    pub mean_goal_error_m: f64,
    pub mean_path_length_m: f64,
    pub mean_time_s: f64,
    /// Mean over all runs of each run's minimum clearance, and the smallest of them.
    pub mean_min_clearance_m: f64,
    pub min_clearance_m: f64,
    pub collisions: usize,
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 {
        f64::NAN
    } else {
        s / n as f64
    }
}

/// Groups rows by parameters (and by density when `by_density`), in order of first appearance.
/// With `common_successes`, the path/time/goal-error means only count fields that every variant
/// in the rows reached with the same other parameters (a like-for-like comparison).
pub fn summarize(rows: &[Row], by_density: bool, common_successes: bool) -> Vec<Summary> {
    type Key = (&'static str, u64, u64, u64, u64, Option<u64>);
    let key = |r: &Row| -> Key {
        (
            r.variant,
            r.cycle_s.to_bits(),
            r.noise_std_rad_s.to_bits(),
            r.xi.to_bits(),
            r.eta.to_bits(),
            if by_density {
                r.density.map(f64::to_bits)
            } else {
                None
            },
        )
    };
    // A field and its other parameters, without the variant: which variants reached it.
    let field_key = |r: &Row| {
        (
            r.field_seed,
            r.density.map(f64::to_bits),
            r.cycle_s.to_bits(),
            r.noise_std_rad_s.to_bits(),
            r.xi.to_bits(),
            r.eta.to_bits(),
        )
    };
    let variants: std::collections::BTreeSet<&str> = rows.iter().map(|r| r.variant).collect();
    let mut reached_by: std::collections::HashMap<_, usize> = std::collections::HashMap::new();
    for r in rows.iter().filter(|r| r.reached) {
        *reached_by.entry(field_key(r)).or_default() += 1;
    }
    let counts = |r: &Row| {
        r.reached
            && (!common_successes
                || reached_by.get(&field_key(r)).copied().unwrap_or(0) >= variants.len())
    };
    let mut order: Vec<Key> = Vec::new();
    let mut groups: std::collections::HashMap<Key, Vec<&Row>> = std::collections::HashMap::new();
    for r in rows {
        let k = key(r);
        if !groups.contains_key(&k) {
            order.push(k);
        }
        groups.entry(k).or_default().push(r);
    }
    order
        .iter()
        .filter_map(|k| groups.get(k))
        .filter_map(|g| {
            let first = g.first()?;
            let reached = g.iter().filter(|r| r.reached).count();
            let counted = || g.iter().filter(|r| counts(r));
            Some(Summary {
                variant: first.variant,
                cycle_s: first.cycle_s,
                noise_std_rad_s: first.noise_std_rad_s,
                xi: first.xi,
                eta: first.eta,
                density: if by_density { first.density } else { None },
                runs: g.len(),
                reached,
                true_reached: g.iter().filter(|r| r.true_reached).count(),
                success_rate: reached as f64 / g.len() as f64,
                mean_goal_error_m: mean(counted().map(|r| r.goal_error_m)),
                mean_path_length_m: mean(counted().map(|r| r.path_length_m)),
                mean_time_s: mean(counted().map(|r| r.time_s)),
                mean_min_clearance_m: mean(g.iter().map(|r| r.min_clearance_m)),
                min_clearance_m: g
                    .iter()
                    .map(|r| r.min_clearance_m)
                    .fold(f64::INFINITY, f64::min),
                collisions: g.iter().filter(|r| r.collided).count(),
            })
        })
        .collect()
}

/// The final table, as text.
pub fn summary_table(summaries: &[Summary]) -> String {
    let mut out = String::from(
        "variant  cycle_ms  noise  xi    eta   density  runs  reached  true_reached  success  goal_err_m  path_m  time_s  mean_clear_m  min_clear_m  collisions\n",
    );
    for s in summaries {
        out.push_str(&format!(
            "{:<8} {:>8.0}  {:>5.2}  {:<4}  {:<4}  {:>7}  {:>4}  {:>7}  {:>12}  {:>6.1}%  {:>10.3}  {:>6.2}  {:>6.1}  {:>12.3}  {:>11.3}  {:>10}\n",
            s.variant,
            s.cycle_s * 1000.0,
            s.noise_std_rad_s,
            s.xi,
            s.eta,
            s.density.map_or("-".to_string(), |d| format!("{d}")),
            s.runs,
            s.reached,
            s.true_reached,
            100.0 * s.success_rate,
            s.mean_goal_error_m,
            s.mean_path_length_m,
            s.mean_time_s,
            s.mean_min_clearance_m,
            s.min_clearance_m,
            s.collisions
        ));
    }
    out
}

/// The command that reproduces one row (`scenario_arg`: the `--scenario FILE` the sweep was given,
/// if any).
pub fn repro_command(row: &Row, scenario_arg: Option<&str>) -> String {
    let field = match (scenario_arg, row.density) {
        (Some(path), _) => format!("--scenario {path}"),
        (None, Some(d)) => format!("--densities {d}"),
        (None, None) => String::new(),
    };
    format!(
        "apf-nav sweep --only {} {} --variants {} --cycles-ms {} --noises {} --xis {} --etas {}",
        row.field_seed,
        field,
        row.variant,
        row.cycle_s * 1000.0,
        row.noise_std_rad_s,
        row.xi,
        row.eta
    )
}

#[cfg(test)]
mod tests;
