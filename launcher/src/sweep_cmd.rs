//! `apf-nav sweep`: the CLI over the `sweep` engine, with a progress bar and the final
//! tables. Writes sweep.json, sweep.csv and (for random fields) sweep_success.svg.

use clap::Args;
use scenario::Scenario;
use std::path::PathBuf;
use std::time::Instant;
use sweep::{run_sweep, summarize, summary_table, SweepSpec};

#[derive(Debug, Clone, Args)]
pub struct SweepArgs {
    /// Random fields per density (or runs of --scenario, each with its own noise seed).
    #[arg(long, default_value_t = 200)]
    fields: u64,
    /// Obstacles per square metre of the 4 m x 4 m box.
    #[arg(long, value_delimiter = ',', default_value = "0.25,0.5,0.75,1,1.25")]
    densities: Vec<f64>,
    /// The first field seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Planner variants: paper, escape, route.
    #[arg(long, value_delimiter = ',', default_value = "paper,escape")]
    variants: Vec<String>,
    /// Control cycles in ms (the PI period stays 33 ms).
    #[arg(long, value_delimiter = ',', default_value = "480")]
    cycles_ms: Vec<f64>,
    /// Wheel-speed noise standard deviations (rad/s).
    #[arg(long, value_delimiter = ',', default_value = "0")]
    noises: Vec<f64>,
    /// Attraction factors xi (Eq. 3).
    #[arg(long, value_delimiter = ',', default_value = "2")]
    xis: Vec<f64>,
    /// Repulsion factors eta (Eq. 4).
    #[arg(long, value_delimiter = ',', default_value = "5")]
    etas: Vec<f64>,
    /// Run this scenario file instead of random fields.
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Only this field seed (a failed run's reproduction).
    #[arg(long)]
    only: Option<u64>,
    /// Where sweep.json, sweep.csv and sweep_success.svg go.
    #[arg(long, default_value = ".")]
    out: PathBuf,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

/// A curve's name: the variant, plus each parameter the grid varies.
fn curve_label(spec: &SweepSpec, s: &sweep::Summary) -> String {
    let mut label = s.variant.to_string();
    if spec.cycles_s.len() > 1 {
        label += &format!(" {} ms", s.cycle_s * 1000.0);
    }
    if spec.noises_rad_s.len() > 1 {
        label += &format!(" noise {}", s.noise_std_rad_s);
    }
    if spec.xis.len() > 1 {
        label += &format!(" xi {}", s.xi);
    }
    if spec.etas.len() > 1 {
        label += &format!(" eta {}", s.eta);
    }
    label
}

pub fn sweep_command(a: &SweepArgs) -> i32 {
    match sweep_inner(a) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("error: {e}");
            1
        }
    }
}

fn sweep_inner(a: &SweepArgs) -> Result<(), String> {
    let variants = a
        .variants
        .iter()
        .map(|v| apf::PlannerVariant::parse(v))
        .collect::<Result<Vec<_>, _>>()?;
    let scenario = match &a.scenario {
        Some(path) => Some(Scenario::load(path).map_err(|e| e.to_string())?.0),
        None => None,
    };
    if a.threads.is_some_and(|t| t > sweep::bounds::MAX_THREADS) {
        return Err(format!(
            "--threads: at most {} worker threads",
            sweep::bounds::MAX_THREADS
        ));
    }
    let spec = SweepSpec {
        seed: a.seed,
        fields: a.fields,
        densities: a.densities.clone(),
        variants,
        cycles_s: a.cycles_ms.iter().map(|c| c / 1000.0).collect(),
        noises_rad_s: a.noises.clone(),
        xis: a.xis.clone(),
        etas: a.etas.clone(),
        scenario,
        only: a.only,
    };
    spec.check().map_err(|e| e.to_string())?;
    let total = sweep::job_count(&spec).unwrap_or(0);
    let bar = if a.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(total)
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} runs ({per_sec}, eta {eta})",
        )
        .map_err(|e| e.to_string())?,
    );
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads.unwrap_or(0))
        .build()
        .map_err(|e| e.to_string())?;
    let started = Instant::now();
    let rows = pool.install(|| run_sweep(&spec, &|| bar.inc(1)));
    let wall_s = started.elapsed().as_secs_f64();
    bar.finish_and_clear();

    std::fs::create_dir_all(&a.out).map_err(|e| format!("{}: {e}", a.out.display()))?;
    let write = |name: &str, text: String| -> Result<PathBuf, String> {
        let p = a.out.join(name);
        std::fs::write(&p, text).map_err(|e| format!("{}: {e}", p.display()))?;
        Ok(p)
    };
    let mut written = vec![
        write(
            "sweep.json",
            sweep::to_json(&rows).map_err(|e| e.to_string())?,
        )?,
        write("sweep.csv", sweep::to_csv(&rows))?,
    ];
    println!("all runs (path, time and goal error: means over the runs each variant reached):");
    print!("{}", summary_table(&summarize(&rows, false, false)));
    if spec.variants.len() > 1 {
        println!(
            "like for like (path, time and goal error over the fields every variant reached):"
        );
        print!("{}", summary_table(&summarize(&rows, false, true)));
    }
    let solvable = rows.iter().filter(|r| r.solvable).count();
    println!(
        "over the solvable runs ({solvable} of {}: a path that clears the body leads to the goal on the route grid; reached = the verdict, on odometry's estimate; true_reached = the true final pose inside the precision circle; true_goal_err_m over the runs the verdict reached):",
        rows.len()
    );
    print!("{}", sweep::solvable_table(&rows));
    if spec.scenario.is_none() {
        let by_density = summarize(&rows, true, false);
        println!("by density:");
        print!("{}", summary_table(&by_density));
        let points: Vec<plots::SuccessPoint> = by_density
            .iter()
            .map(|s| plots::SuccessPoint {
                // One curve per variant, and per other parameter when the grid has several.
                variant: curve_label(&spec, s),
                density: s.density.unwrap_or(f64::NAN),
                success_rate: s.success_rate,
                runs: s.runs,
            })
            .collect();
        let svg = a.out.join("sweep_success.svg");
        plots::success_rate_svg(&points, &svg).map_err(|e| e.to_string())?;
        written.push(svg);
    }
    let failed: Vec<&sweep::Row> = rows.iter().filter(|r| !r.reached || r.collided).collect();
    let scenario_arg = a.scenario.as_ref().map(|p| p.display().to_string());
    if !failed.is_empty() {
        println!(
            "{} of {} runs failed (not reached, or collided); reproduce one with:",
            failed.len(),
            rows.len()
        );
        for r in failed.iter().take(5) {
            println!(
                "  {}    # {}{}",
                sweep::repro_command(r, scenario_arg.as_deref()),
                r.outcome,
                if r.collided { ", collided" } else { "" }
            );
        }
    }
    println!(
        "{} runs in {:.2} s wall ({:.0} runs/s, {} threads)",
        rows.len(),
        wall_s,
        rows.len() as f64 / wall_s.max(1e-9),
        pool.current_num_threads()
    );
    for p in written {
        println!("{}", p.display());
    }
    Ok(())
}
