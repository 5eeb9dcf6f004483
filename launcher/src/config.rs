//! launch.toml: the cycle, the scenario, and one table per process slot. Parsed strictly
//! (unknown keys and bad values are errors naming the key and line), then `--set` / `--swap`
//! overrides are applied on the parsed table and checked again.
//!
//! The tables are the nodes' own settings structs (`[sim]` is `plant::SimSettings`, `[planner]`
//! is a `runtime::Slot` of `apf::PlannerSettings`, ...), so a setting is declared once, where
//! its node reads it. [`Launch::write_resolved`] writes the result into the run directory, and
//! each process reads its own section from there.

use apf::PlannerSettings;
use foxglove_bridge::FoxgloveSettings;
use logger::LoggerSettings;
use plant::SimSettings;
use replay::ReplaySettings;
use runtime::{NoSettings, Slot};
use serde::Deserialize;
use serial_io::SerialSettings;
use std::path::{Path, PathBuf};
use std::time::Duration;
use wheel_odometry::OdometrySettings;
use zenoh_bridge::ZenohSettings;

pub use runtime::{Implementation, RestartPolicy, WaitKind};

/// `[link]`: the slot keys only; its process's settings are in `[sim]`, `[serial]` or
/// `[replay]`, by `impl`.
pub type LinkSlot = Slot<NoSettings>;
/// `[odometry]`: the slot keys and [`OdometrySettings`].
pub type OdometrySlot = Slot<OdometrySettings>;
/// `[planner]`: the slot keys and [`PlannerSettings`].
pub type PlannerSlot = Slot<PlannerSettings>;
/// `[logger]`: the slot keys and [`LoggerSettings`].
pub type LoggerSlot = Slot<LoggerSettings>;
/// `[sensor]`: the range sensor's slot keys only; the scanner's settings (beams, field of view,
/// range, noise, seed) are the scenario's `[sensor]`, beside the world it scans.
pub type SensorSlot = Slot<NoSettings>;

/// `[route]`: the route process's slot keys only; it plans with the planner's route settings
/// (`[planner.route]`). Off unless asked for: the route variant then plans in the planner.
pub type RouteSlot = Slot<NoSettings>;

fn default_route() -> RouteSlot {
    Slot::with_impl(Implementation::Off)
}

fn route_slot<'de, D: serde::Deserializer<'de>>(d: D) -> Result<RouteSlot, D::Error> {
    Slot::deserialize_with_impl(d, Implementation::Off)
}

/// `[foxglove]`: the slot keys and [`FoxgloveSettings`]; off unless asked for.
pub type FoxgloveSlot = Slot<FoxgloveSettings>;

fn default_foxglove() -> FoxgloveSlot {
    Slot::with_impl(Implementation::Off)
}

fn foxglove_slot<'de, D: serde::Deserializer<'de>>(d: D) -> Result<FoxgloveSlot, D::Error> {
    Slot::deserialize_with_impl(d, Implementation::Off)
}

/// `[zenoh]`: the slot keys and [`ZenohSettings`] (the bridge; off unless asked for).
pub type ZenohSlot = Slot<ZenohSettings>;

fn default_zenoh() -> ZenohSlot {
    Slot::with_impl(Implementation::Off)
}

fn zenoh_slot<'de, D: serde::Deserializer<'de>>(d: D) -> Result<ZenohSlot, D::Error> {
    Slot::deserialize_with_impl(d, Implementation::Off)
}

fn default_link() -> LinkSlot {
    Slot::with_impl(Implementation::Sim)
}

fn link_slot<'de, D: serde::Deserializer<'de>>(d: D) -> Result<LinkSlot, D::Error> {
    Slot::deserialize_with_impl(d, Implementation::Sim)
}

fn default_cycle() -> Duration {
    Duration::from_millis(480)
}

fn default_runs_dir() -> PathBuf {
    PathBuf::from("runs")
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LaunchConfig {
    /// The control cycle (the paper's 480 ms), in robot time.
    #[serde(with = "humantime_serde", default = "default_cycle")]
    pub cycle: Duration,
    /// The scenario file, relative to the launch file.
    pub scenario: PathBuf,
    /// Wall-clock limit of a run.
    #[serde(with = "humantime_serde", default)]
    pub max_duration: Option<Duration>,
    /// Where run directories go when `--out` is not given.
    #[serde(default = "default_runs_dir")]
    pub runs_dir: PathBuf,
    #[serde(default = "default_link", deserialize_with = "link_slot")]
    pub link: LinkSlot,
    /// The simulated robot (link `sim` and `virtual-serial`): sim-robot and virtual-mcu read it.
    #[serde(default)]
    pub sim: SimSettings,
    /// The serial link (link `serial`, `virtual-serial`, `firmware-emulated`): serial-io reads it.
    #[serde(default)]
    pub serial: SerialSettings,
    /// The replay link (link `replay`): replay reads it.
    #[serde(default)]
    pub replay: ReplaySettings,
    /// The virtual microcontroller's scheduled faults (`link.impl = "virtual-serial"`).
    #[serde(default)]
    pub mcu: virtual_mcu::McuSettings,
    #[serde(default)]
    pub odometry: OdometrySlot,
    #[serde(default)]
    pub planner: PlannerSlot,
    #[serde(default)]
    pub logger: LoggerSlot,
    /// The live Foxglove WebSocket bridge (`impl = "builtin"` to serve the run).
    #[serde(default = "default_foxglove", deserialize_with = "foxglove_slot")]
    pub foxglove: FoxgloveSlot,
    /// The range sensor. Without an `impl` it follows the scenario
    /// ([`Launch::sensor_implementation`]): "builtin" when its perception is "sensed", "off"
    /// otherwise.
    #[serde(default)]
    pub sensor: SensorSlot,
    /// The Zenoh bridge: the run's samples on Zenoh, and the samples of slots with
    /// `impl = "remote"` from the other host.
    #[serde(default = "default_zenoh", deserialize_with = "zenoh_slot")]
    pub zenoh: ZenohSlot,
    /// The route as a process of its own (`impl = "builtin"`): it owns the map and the
    /// replans, and the planner follows the routes it hands over with each pose. Switching it
    /// on makes the planner's variant "route" (an explicit other variant is an error).
    #[serde(default = "default_route", deserialize_with = "route_slot")]
    pub route: RouteSlot,
    /// What the run does with its goals (`[mission]`).
    #[serde(default)]
    pub mission: MissionSettings,
}

/// The `[mission]` table: the launcher's own handling of the goals.
#[derive(Debug, Clone, Copy, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MissionSettings {
    /// Keep the run alive after its last goal, the robot stopped, until a new goal comes
    /// (service `goal`: `apf-nav goal`, a bridge), SIGINT or `max_duration`. Off: the run ends
    /// with its last goal.
    pub hold: bool,
}

impl LaunchConfig {
    /// The slots whose process runs on the other host, as the bridge's `--remote` names them.
    pub fn remote_slots(&self) -> Vec<&'static str> {
        [
            ("link", self.link.implementation),
            ("odometry", self.odometry.implementation),
            ("planner", self.planner.implementation),
        ]
        .into_iter()
        .filter(|(_, imp)| *imp == Implementation::Remote)
        .map(|(slot, _)| slot)
        .collect()
    }

    /// Whether the planner follows the routes of a route process (`[route]` on).
    pub fn route_on(&self) -> bool {
        self.route.implementation != Implementation::Off
    }

    pub fn zenoh_on(&self) -> bool {
        self.zenoh.implementation != Implementation::Off
    }

    /// A stage (or sensor, or bridge) whose output lags the telemetry by more than this many
    /// cycles is hung: two more than the link's watchdog tolerates, so the robot has stopped
    /// by itself first.
    pub fn hang_cycles(&self) -> u64 {
        u64::from(self.sim.watchdog_cycles) + 2
    }
}

/// The shortest control cycle a launch file may ask for.
pub const MIN_CYCLE: Duration = scenario::MIN_CYCLE;
/// The longest.
pub const MAX_CYCLE: Duration = scenario::MAX_CYCLE;

/// A launch file that cannot be used, with where and why.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigError(pub String);

impl std::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ConfigError {}

/// A parsed, overridden and checked launch file, and the directory its paths are relative to.
#[derive(Debug, Clone)]
pub struct Launch {
    pub config: LaunchConfig,
    pub base_dir: PathBuf,
    pub source: String,
    /// The file as written.
    pub text: String,
    /// The file with the overrides applied (what `config` was read from).
    pub table: toml::Table,
    /// The overrides, as given (`--set K=V`, `--swap S=I`).
    pub overrides: Vec<String>,
    /// Whether `sensor.impl` was given (in the file or by an override); if not, the scenario
    /// decides.
    pub sensor_impl_given: bool,
}

impl Launch {
    pub fn load(path: &Path, sets: &[String], swaps: &[String]) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| ConfigError(format!("cannot read {}: {e}", path.display())))?;
        let base_dir = path
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_else(|| PathBuf::from("."));
        Self::parse(&text, &path.display().to_string(), base_dir, sets, swaps)
    }

    pub fn parse(
        text: &str,
        source: &str,
        base_dir: PathBuf,
        sets: &[String],
        swaps: &[String],
    ) -> Result<Self, ConfigError> {
        // First the file as written, so errors carry its line numbers.
        let _: LaunchConfig =
            toml::from_str(text).map_err(|e| ConfigError(format!("{source}: {e}")))?;
        let mut table: toml::Table =
            toml::from_str(text).map_err(|e| ConfigError(format!("{source}: {e}")))?;
        for s in sets {
            apply_set(&mut table, s, "--set")?;
        }
        for s in swaps {
            let (slot, imp) = s.split_once('=').ok_or_else(|| {
                ConfigError(format!("--swap {s:?}: expected SLOT=IMPL, e.g. link=sim"))
            })?;
            if !matches!(
                slot,
                "link"
                    | "odometry"
                    | "planner"
                    | "logger"
                    | "sensor"
                    | "route"
                    | "foxglove"
                    | "zenoh"
            ) {
                return Err(ConfigError(format!(
                    "--swap {s:?}: unknown slot {slot:?} (link, odometry, planner, logger, sensor, route, foxglove, zenoh)"
                )));
            }
            apply_set(&mut table, &format!("{slot}.impl=\"{imp}\""), "--swap")?;
        }
        let overrides: Vec<String> = sets
            .iter()
            .map(|s| format!("--set {s}"))
            .chain(swaps.iter().map(|s| format!("--swap {s}")))
            .collect();
        let mut config: LaunchConfig =
            toml::Value::Table(table.clone()).try_into().map_err(|e| {
                ConfigError(format!(
                    "{source} with overrides {}: {e}",
                    overrides.join(" ")
                ))
            })?;
        let sensor_impl_given = table
            .get("sensor")
            .and_then(toml::Value::as_table)
            .is_some_and(|t| t.contains_key("impl"));
        // A bridge that only publishes (no remote slot) carries nothing the robot needs: by
        // default it is started again when it dies (or is found hung), as the logger is.
        let zenoh_restart_given = table
            .get("zenoh")
            .and_then(toml::Value::as_table)
            .is_some_and(|t| t.contains_key("restart"));
        if !zenoh_restart_given && config.remote_slots().is_empty() {
            config.zenoh.restart = RestartPolicy::OnFailure;
        }
        // The route slot on: the planner follows its routes, so it runs the route variant. Left
        // out, the variant follows the slot (the resolved file says so); given as another, the
        // two keys contradict each other.
        if config.route_on() {
            let given = table
                .get("planner")
                .and_then(toml::Value::as_table)
                .and_then(|t| t.get("variant"))
                .is_some();
            let variant = config.planner.settings.variant;
            if given && variant != apf::PlannerVariant::Route {
                return Err(ConfigError(format!(
                    "{source}: `planner.variant` is {:?}, but route.impl is {:?}: the planner \
                     follows the route process's routes only as the \"route\" variant (leave \
                     planner.variant out, set it to \"route\", or set route.impl = \"off\")",
                    variant.name(),
                    config.route.implementation.name()
                )));
            }
            if !given {
                apply_set(&mut table, "planner.variant=\"route\"", "the route slot")?;
                config.planner.settings.variant = apf::PlannerVariant::Route;
            }
        }
        let launch = Self {
            config,
            base_dir,
            source: source.to_string(),
            text: text.to_string(),
            table,
            overrides,
            sensor_impl_given,
        };
        launch.check()?;
        Ok(launch)
    }

    pub fn scenario_path(&self) -> PathBuf {
        self.base_dir.join(&self.config.scenario)
    }

    /// The range sensor this run starts, for this scenario: `sensor.impl` when given, else
    /// "builtin" if the scenario's perception is "sensed" and "off" if it is "known". The
    /// builtin sensor scans from the simulated robot's true pose, so it needs `link.impl =
    /// "sim"`; any other link is refused here (a real scanner is `sensor.impl = "external"`).
    pub fn sensor_implementation(
        &self,
        scenario: &scenario::Scenario,
    ) -> Result<Implementation, ConfigError> {
        let imp = if self.sensor_impl_given {
            self.config.sensor.implementation
        } else if scenario.perception == scenario::Perception::Sensed {
            Implementation::Builtin
        } else {
            Implementation::Off
        };
        let link = self.config.link.implementation;
        if imp == Implementation::Builtin && link != Implementation::Sim {
            let why = if self.sensor_impl_given {
                "is \"builtin\"".to_string()
            } else {
                "defaults to \"builtin\" (the scenario's perception is \"sensed\")".to_string()
            };
            return Err(ConfigError(format!(
                "{}: `sensor.impl` {why}, but the builtin range sensor scans from the simulated \
                 robot's true pose and link {:?} has none (only link \"sim\" does): use \
                 sensor.impl = \"external\" for a real scanner, or \"off\"",
                self.source,
                link.name()
            )));
        }
        Ok(imp)
    }

    /// The launch file as this run uses it: the file with the overrides applied, its paths
    /// (`scenario`, `runs_dir`, `replay.run`) made absolute so that it works from any directory,
    /// under a comment naming the source and the overrides. Every process reads its own section
    /// of it.
    pub fn resolved_text(&self) -> String {
        let mut table = self.table.clone();
        let absolute = |p: &Path| {
            let p = self.base_dir.join(p);
            std::path::absolute(&p).unwrap_or(p).display().to_string()
        };
        table.insert(
            "scenario".into(),
            toml::Value::String(absolute(&self.config.scenario)),
        );
        table.insert(
            "runs_dir".into(),
            toml::Value::String(absolute(&self.config.runs_dir)),
        );
        if let Some(toml::Value::Table(replay)) = table.get_mut("replay") {
            if replay.contains_key("run") {
                replay.insert(
                    "run".into(),
                    toml::Value::String(absolute(&self.config.replay.run)),
                );
            }
        }
        let source = std::path::absolute(&self.source)
            .map(|p| p.display().to_string())
            .unwrap_or_else(|_| self.source.clone());
        let overrides = if self.overrides.is_empty() {
            "none".to_string()
        } else {
            self.overrides.join(" ")
        };
        let body = toml::to_string(&table).unwrap_or_default();
        format!(
            "# The launch file of this run, resolved by apf-nav; each process reads its own section.\n\
             # source: {source}\n\
             # overrides: {overrides}\n\
             # Paths are absolute.\n\n{body}"
        )
    }

    /// Writes [`resolved_text`](Self::resolved_text) to `path` (the run directory's
    /// `launch.toml`).
    pub fn write_resolved(&self, path: &Path) -> std::io::Result<()> {
        // A new file: a link planted under the name is replaced, not written through.
        shared_types::run_files::write_new(path, self.resolved_text().as_bytes())
    }

    /// Contradictions and bounds serde cannot see.
    fn check(&self) -> Result<(), ConfigError> {
        let c = &self.config;
        let err =
            |key: &str, why: String| Err(ConfigError(format!("{}: `{key}` {why}", self.source)));
        // A cycle outside these bounds cannot be a control cycle of this robot: below 1 ms no
        // timer paces it, above 10 s every wait of the run would be hours (a `1000000h` cycle
        // once left the launcher waiting forever).
        if c.cycle < MIN_CYCLE || c.cycle > MAX_CYCLE {
            return err(
                "cycle",
                format!(
                    "is {}: it must be between {} and {}",
                    humantime::format_duration(c.cycle),
                    humantime::format_duration(MIN_CYCLE),
                    humantime::format_duration(MAX_CYCLE)
                ),
            );
        }
        if let Some((key, why)) = c.sim.problem() {
            return err(&format!("sim.{key}"), why);
        }
        // A bridge a lean build left out is refused here, before anything starts, rather than
        // by a child that cannot exist.
        for (part, imp) in [
            (crate::features::FOXGLOVE, c.foxglove.implementation),
            (crate::features::ZENOH, c.zenoh.implementation),
        ] {
            if imp == Implementation::Builtin && !part.built {
                return err(
                    &format!("{}.impl", part.slot),
                    format!("is \"builtin\": {}", part.not_built()),
                );
            }
        }
        if c.zenoh_on() {
            if let Some((key, why)) = c.zenoh.problem() {
                return err(&format!("zenoh.{key}"), why);
            }
        }
        // The route process hands the planner its poses on this host's bus, which the Zenoh
        // bridge does not carry.
        if c.route_on() && c.planner.implementation == Implementation::Remote {
            return err(
                "route.impl",
                format!(
                    "is {:?} but planner.impl is \"remote\": the route process hands the planner \
                     each pose on this host's bus, which the Zenoh bridge does not carry",
                    c.route.implementation.name()
                ),
            );
        }
        if c.remote_slots().len() == 3 {
            return err(
                "planner.impl",
                "is \"remote\" like link and odometry: nothing would run here".into(),
            );
        }
        // On a serial line one cycle must carry a Telemetry and a Setpoint frame; a shorter
        // (wall-time) cycle cannot work whatever the hosts do.
        let wire_ns = link_protocol::max_cycle_wire_us() * 1e3;
        let wall_cycle_ns = |time_scale: f64| c.cycle.as_secs_f64() / time_scale * 1e9;
        match c.link.implementation {
            Implementation::VirtualSerial if wall_cycle_ns(c.sim.time_scale) <= wire_ns => {
                return err(
                    "sim.time_scale",
                    format!(
                        "is {}: with link virtual-serial a {} cycle then lasts {:.2} ms, not more \
                         than the {:.2} ms one cycle's frames take at {} baud; at most {:.0}",
                        c.sim.time_scale,
                        humantime::format_duration(c.cycle),
                        wall_cycle_ns(c.sim.time_scale) / 1e6,
                        wire_ns / 1e6,
                        link_protocol::BAUD_RATE,
                        (wall_cycle_ns(1.0) / wire_ns).ceil() - 1.0
                    ),
                );
            }
            Implementation::Serial | Implementation::FirmwareEmulated
                if wall_cycle_ns(1.0) <= wire_ns =>
            {
                return err(
                    "cycle",
                    format!(
                        "is {}: on a serial link it must exceed the {:.2} ms one cycle's frames \
                         take at {} baud",
                        humantime::format_duration(c.cycle),
                        wire_ns / 1e6,
                        link_protocol::BAUD_RATE
                    ),
                );
            }
            _ => {}
        }
        if c.foxglove.implementation != Implementation::Off {
            if let Err(why) = c.foxglove.check() {
                return Err(ConfigError(format!("{}: {why}", self.source)));
            }
        }
        match c.link.implementation {
            Implementation::Sim
            | Implementation::External
            | Implementation::Serial
            | Implementation::VirtualSerial
            | Implementation::FirmwareEmulated
            | Implementation::Remote => {}
            Implementation::Replay => {
                if let Some((key, why)) = c.replay.problem() {
                    return err(&format!("replay.{key}"), why);
                }
            }
            other => {
                return err(
                    "link.impl",
                    format!("is {:?}: the link slot takes \"sim\", \"serial\", \"virtual-serial\", \"firmware-emulated\", \"replay\", \"remote\" or \"external\"", other.name()),
                )
            }
        }
        for (slot, imp, command, priority) in [
            (
                "link",
                c.link.implementation,
                &c.link.command,
                c.link.priority,
            ),
            (
                "odometry",
                c.odometry.implementation,
                &c.odometry.command,
                c.odometry.priority,
            ),
            (
                "planner",
                c.planner.implementation,
                &c.planner.command,
                c.planner.priority,
            ),
            (
                "logger",
                c.logger.implementation,
                &c.logger.command,
                c.logger.priority,
            ),
            (
                "sensor",
                c.sensor.implementation,
                &c.sensor.command,
                c.sensor.priority,
            ),
            (
                "route",
                c.route.implementation,
                &c.route.command,
                c.route.priority,
            ),
            (
                "foxglove",
                c.foxglove.implementation,
                &c.foxglove.command,
                c.foxglove.priority,
            ),
            (
                "zenoh",
                c.zenoh.implementation,
                &c.zenoh.command,
                c.zenoh.priority,
            ),
        ] {
            let allowed = match slot {
                "link" => true,
                "odometry" | "planner" => matches!(
                    imp,
                    Implementation::Builtin | Implementation::External | Implementation::Remote
                ),
                _ => matches!(
                    imp,
                    Implementation::Builtin | Implementation::External | Implementation::Off
                ),
            };
            if !allowed {
                let takes = match slot {
                    "odometry" | "planner" => "\"builtin\", \"external\" or \"remote\"",
                    _ => "\"builtin\", \"external\" or \"off\"",
                };
                return err(
                    &format!("{slot}.impl"),
                    format!("is {:?}: this slot takes {takes}", imp.name()),
                );
            }
            // A remote slot's samples come only through our own bridge, which knows which
            // services it may let in.
            if imp == Implementation::Remote && c.zenoh.implementation != Implementation::Builtin {
                return err(
                    &format!("{slot}.impl"),
                    format!(
                        "is \"remote\" but zenoh.impl is {:?}: a remote slot needs the builtin Zenoh bridge (zenoh.impl = \"builtin\")",
                        c.zenoh.implementation.name()
                    ),
                );
            }
            if imp == Implementation::External && command.is_empty() {
                return err(
                    &format!("{slot}.command"),
                    "is empty: an external process needs a command".into(),
                );
            }
            if imp != Implementation::External && !command.is_empty() {
                return err(
                    &format!("{slot}.command"),
                    format!(
                        "is set but {slot}.impl is {:?}, not \"external\"",
                        imp.name()
                    ),
                );
            }
            if let Some(p) = priority {
                if !(1..=99).contains(&p) {
                    return err(
                        &format!("{slot}.priority"),
                        format!("is {p}: SCHED_FIFO priorities are 1-99"),
                    );
                }
            }
        }
        Ok(())
    }
}

/// `--set` and `--swap` on the launch table: the runtime's (a node's own `--set` reads values the
/// same way).
fn apply_set(table: &mut toml::Table, assignment: &str, flag: &str) -> Result<(), ConfigError> {
    runtime::apply_set(table, assignment, flag).map_err(ConfigError)
}

#[cfg(test)]
mod tests;

#[cfg(test)]
mod resolved_tests {
    use super::*;

    #[test]
    fn the_resolved_file_has_the_overrides_absolute_paths_and_each_nodes_section() {
        let text = "scenario = \"scenarios/paper.toml\"\n[planner]\ncore = 1\n";
        let sets = [
            "planner.vortex=false".to_string(),
            "replay.run=\"runs/x\"".to_string(),
            "replay.lockstep=true".to_string(),
        ];
        let swaps = ["link=replay".to_string()];
        let l = Launch::parse(text, "launch.toml", PathBuf::from("/base"), &sets, &swaps)
            .expect("valid");
        let resolved = l.resolved_text();
        assert!(resolved.starts_with('#'), "{resolved}");
        assert!(resolved.contains("launch.toml"), "{resolved}");
        assert!(
            resolved.contains("--set planner.vortex=false")
                && resolved.contains("--swap link=replay"),
            "{resolved}"
        );
        let again = Launch::parse(&resolved, "resolved", PathBuf::from("/elsewhere"), &[], &[])
            .expect("the resolved file is a valid launch file");
        assert_eq!(
            again.scenario_path(),
            PathBuf::from("/base/scenarios/paper.toml")
        );
        assert_eq!(again.config.replay.run, PathBuf::from("/base/runs/x"));
        assert_eq!(again.config.runs_dir, PathBuf::from("/base/runs"));
        assert_eq!(again.config.link.implementation, Implementation::Replay);
        assert_eq!(
            (again.config.planner.core, again.config.planner.vortex),
            (Some(1), false)
        );
        // What the nodes read: their own section, slot keys accepted beside the settings.
        let planner: Slot<PlannerSettings> =
            runtime::section_from_str(&resolved, "planner").expect("planner section");
        assert!(!planner.vortex);
        let replay: ReplaySettings =
            runtime::section_from_str(&resolved, "replay").expect("replay section");
        assert!(replay.lockstep);
        let sim: SimSettings = runtime::section_from_str(&resolved, "sim").expect("defaults");
        assert_eq!(sim, SimSettings::DEFAULT);
    }
}
