//! The bounds of a sweep's numbers, the same as a scenario's and the launcher's where they
//! exist: a cycle between [`scenario::MIN_CYCLE`] and [`scenario::MAX_CYCLE`], gains within the
//! scenario's validation (`apf.xi`, `apf.eta`), wheel-speed noise finite, 0 or more and at most
//! the fastest wheel, densities that give at most [`scenario::MAX_POINTS`] obstacles a field,
//! and at most [`MAX_RUNS`] runs in all. A spec past one is refused with the bound named
//! (each error names the `apf-nav sweep` option the number came from).

use crate::{field, job_count, SweepSpec};
use scenario::{MAX_CYCLE, MAX_POINTS, MIN_CYCLE, WHEEL_SPEED_MAX_RAD_S};

/// The most runs one sweep makes (fields times the grid): 50 times the default sweep; its rows
/// stay in memory until they are written.
pub const MAX_RUNS: u64 = 100_000;
/// The most worker threads.
pub const MAX_THREADS: usize = 256;

/// A number of a sweep out of its bounds: the option and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{option}: {reason}")]
pub struct BoundError {
    pub option: &'static str,
    pub reason: String,
}

fn refuse(option: &'static str, reason: String) -> Result<(), BoundError> {
    Err(BoundError { option, reason })
}

impl SweepSpec {
    /// The first number out of its bounds, if any.
    pub fn check(&self) -> Result<(), BoundError> {
        let (min_s, max_s) = (MIN_CYCLE.as_secs_f64(), MAX_CYCLE.as_secs_f64());
        for &c in &self.cycles_s {
            if !(c.is_finite() && (min_s..=max_s).contains(&c)) {
                return refuse(
                    "--cycles-ms",
                    format!(
                        "{} ms: a cycle must lie between {} ms and {} ms",
                        c * 1000.0,
                        min_s * 1000.0,
                        max_s * 1000.0
                    ),
                );
            }
        }
        for &n in &self.noises_rad_s {
            if !(n.is_finite() && (0.0..=WHEEL_SPEED_MAX_RAD_S).contains(&n)) {
                return refuse(
                    "--noises",
                    format!(
                        "{n} rad/s: a noise must be 0 or more and at most {WHEEL_SPEED_MAX_RAD_S}"
                    ),
                );
            }
        }
        let max_density = MAX_POINTS as f64 / (field::BOX_M * field::BOX_M);
        for &d in &self.densities {
            if !(d.is_finite() && d >= 0.0 && field::obstacle_count(d) <= MAX_POINTS) {
                return refuse(
                    "--densities",
                    format!(
                        "{d}: a density must be 0 or more and give at most {MAX_POINTS} obstacles \
                         a field (at most {max_density} per m²)"
                    ),
                );
            }
        }
        // The gains as the scenario's validation bounds them, on the sweep's own base.
        let base = self
            .scenario
            .clone()
            .unwrap_or_else(scenario::Scenario::paper);
        for (option, values, set) in [
            (
                "--xis",
                &self.xis,
                (|s, v| s.apf.xi = v) as fn(&mut scenario::Scenario, f64),
            ),
            ("--etas", &self.etas, |s, v| s.apf.eta = v),
        ] {
            for &v in values {
                let mut s = base.clone();
                set(&mut s, v);
                if let Err(e) = s.validate("of the sweep") {
                    return refuse(option, e.to_string());
                }
            }
        }
        match job_count(self) {
            Some(n) if n <= MAX_RUNS => Ok(()),
            n => refuse(
                "--fields",
                format!(
                    "{} runs (fields x densities x variants x cycles x noises x xis x etas): \
                     at most {MAX_RUNS}",
                    n.map_or("more than 2^64".to_string(), |n| n.to_string())
                ),
            ),
        }
    }
}
