//! Typed node settings from the launch file.
//!
//! Every node's settings are one struct (`apf::PlannerSettings`, `plant::SimSettings`, ...) that
//! derives `Deserialize` with `deny_unknown_fields` and `default`. A node reads its own section
//! of the launch file the launcher wrote into the run directory (`--launch`, default
//! `$APFNAV_LAUNCH`), with `--set KEY=VALUE` on top for a node started by hand:
//! defaults <- file section <- `--set`, strictly ([`load_section`]).
//!
//! The slot keys that sit beside a node's settings in the same table (`impl`, `command`, `core`,
//! `priority`, `wait`, `restart`, `max_restarts`) are [`Slot`]'s, written once for every slot.

use crate::WaitStrategy;
use serde::de::{self, DeserializeOwned, DeserializeSeed, IgnoredAny, MapAccess, Visitor};
use serde::{Deserialize, Deserializer};
use std::fmt;
use std::marker::PhantomData;
use std::path::{Path, PathBuf};

/// The environment variable that names the run's launch file (the launcher sets it for every
/// process it starts, external ones included).
pub const LAUNCH_ENV: &str = "APFNAV_LAUNCH";

/// What to do when a process dies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum RestartPolicy {
    /// Leave it dead; the link's fail-safe stops the robot and the run ends as a fault.
    #[default]
    Never,
    /// Start it again (up to `max_restarts`), with a short backoff.
    OnFailure,
    /// End the whole run at once.
    StopAll,
}

/// How a slot's process waits for its input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum WaitKind {
    #[default]
    Event,
    Spin,
    Hybrid,
}

impl WaitKind {
    pub fn strategy(self) -> WaitStrategy {
        match self {
            Self::Event => WaitStrategy::Event,
            Self::Spin => WaitStrategy::Spin,
            Self::Hybrid => WaitStrategy::Hybrid {
                spin: WaitStrategy::DEFAULT_HYBRID_SPIN,
            },
        }
    }
}

/// Which implementation fills a slot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Implementation {
    /// The project's own process (the only choice for odometry, planner, logger besides external).
    Builtin,
    /// The simulated microcontroller and robot (link slot).
    Sim,
    /// serial-io on a real port (link slot).
    Serial,
    /// serial-io against the virtual microcontroller on a pseudo-terminal (link slot).
    VirtualSerial,
    /// serial-io against the Arduino firmware running in simavr (link slot; needs
    /// `make -C firmware sim`).
    FirmwareEmulated,
    /// A recorded run's telemetry played back (link slot); see `[replay]`.
    Replay,
    /// A user's own program (`command`), speaking the same services.
    External,
    /// Not started at all (logger, zenoh).
    Off,
    /// Runs on another host, its samples carried by the Zenoh bridge (`[zenoh]`): link,
    /// odometry or planner.
    Remote,
}

impl Implementation {
    pub fn name(self) -> &'static str {
        match self {
            Self::Builtin => "builtin",
            Self::Sim => "sim",
            Self::Serial => "serial",
            Self::VirtualSerial => "virtual-serial",
            Self::Replay => "replay",
            Self::FirmwareEmulated => "firmware-emulated",
            Self::External => "external",
            Self::Off => "off",
            Self::Remote => "remote",
        }
    }
}

/// The keys every slot table has, besides its node's settings.
pub const SLOT_KEYS: &[&str] = &[
    "impl",
    "command",
    "core",
    "priority",
    "wait",
    "restart",
    "max_restarts",
];

/// A slot table of launch.toml: the keys every slot has, and the settings `S` of its node in
/// the same table (`[planner]` holds `impl`, `core`, ... and `vortex`). Unknown keys are refused
/// (by `S`, which denies unknown fields), with the key and its line named. Derefs to `S`.
#[derive(Debug, Clone, PartialEq)]
pub struct Slot<S> {
    pub implementation: Implementation,
    /// For `impl = "external"`: the program and its arguments.
    pub command: Vec<String>,
    /// CPU core to pin to (core_affinity).
    pub core: Option<usize>,
    /// SCHED_FIFO priority 1-99 (warned and ignored when not permitted).
    pub priority: Option<i32>,
    pub wait: WaitKind,
    pub restart: RestartPolicy,
    pub max_restarts: u32,
    pub settings: S,
}

impl<S: Default> Slot<S> {
    pub const DEFAULT_MAX_RESTARTS: u32 = 3;

    /// A slot with every key at its default and `implementation` in it.
    pub fn with_impl(implementation: Implementation) -> Self {
        Self {
            implementation,
            command: Vec::new(),
            core: None,
            priority: None,
            wait: WaitKind::default(),
            restart: RestartPolicy::default(),
            max_restarts: Self::DEFAULT_MAX_RESTARTS,
            settings: S::default(),
        }
    }
}

impl<S: Default> Default for Slot<S> {
    fn default() -> Self {
        Self::with_impl(Implementation::Builtin)
    }
}

impl<S> std::ops::Deref for Slot<S> {
    type Target = S;
    fn deref(&self) -> &S {
        &self.settings
    }
}

impl<S> std::ops::DerefMut for Slot<S> {
    fn deref_mut(&mut self) -> &mut S {
        &mut self.settings
    }
}

impl<'de, S: Deserialize<'de> + Default> Deserialize<'de> for Slot<S> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        Self::deserialize_with_impl(d, Implementation::Builtin)
    }
}

impl<S: Default> Slot<S> {
    /// Deserializes a slot whose `impl` defaults to `default_impl` (the link's is `sim`).
    ///
    /// Not `#[serde(flatten)]`: that buffers the table, and toml then reports an error at the
    /// table, not at the key. Here the slot keys are taken out of the table as it is read and
    /// everything else goes to `S` unbuffered, so errors keep the key's own line.
    pub fn deserialize_with_impl<'de, D: Deserializer<'de>>(
        d: D,
        default_impl: Implementation,
    ) -> Result<Self, D::Error>
    where
        S: Deserialize<'de>,
    {
        d.deserialize_map(SlotVisitor {
            default_impl,
            settings: PhantomData,
        })
    }
}

struct SlotVisitor<S> {
    default_impl: Implementation,
    settings: PhantomData<S>,
}

#[derive(Default)]
struct SlotKeys {
    implementation: Option<Implementation>,
    command: Option<Vec<String>>,
    core: Option<usize>,
    priority: Option<i32>,
    wait: Option<WaitKind>,
    restart: Option<RestartPolicy>,
    max_restarts: Option<u32>,
}

impl SlotKeys {
    fn read<'de, A: MapAccess<'de>>(&mut self, key: &str, map: &mut A) -> Result<(), A::Error> {
        match key {
            "impl" => self.implementation = Some(map.next_value()?),
            "command" => self.command = Some(map.next_value()?),
            "core" => self.core = Some(map.next_value()?),
            "priority" => self.priority = Some(map.next_value()?),
            "wait" => self.wait = Some(map.next_value()?),
            "restart" => self.restart = Some(map.next_value()?),
            "max_restarts" => self.max_restarts = Some(map.next_value()?),
            other => unreachable!("{other} is not in SLOT_KEYS"),
        }
        Ok(())
    }
}

impl<'de, S: Deserialize<'de> + Default> Visitor<'de> for SlotVisitor<S> {
    type Value = Slot<S>;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a slot table")
    }

    fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<Slot<S>, A::Error> {
        let mut keys = SlotKeys::default();
        let settings = S::deserialize(SettingsOfSlot {
            map,
            keys: &mut keys,
        })?;
        let d = Slot::<S>::with_impl(keys.implementation.unwrap_or(self.default_impl));
        Ok(Slot {
            command: keys.command.unwrap_or(d.command),
            core: keys.core.or(d.core),
            priority: keys.priority.or(d.priority),
            wait: keys.wait.unwrap_or(d.wait),
            restart: keys.restart.unwrap_or(d.restart),
            max_restarts: keys.max_restarts.unwrap_or(d.max_restarts),
            implementation: d.implementation,
            settings,
        })
    }
}

/// The slot table as `S` sees it: the same map, without the slot keys.
struct SettingsOfSlot<'k, A> {
    map: A,
    keys: &'k mut SlotKeys,
}

impl<'de, A: MapAccess<'de>> Deserializer<'de> for SettingsOfSlot<'_, A> {
    type Error = A::Error;

    fn deserialize_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, A::Error> {
        visitor.visit_map(self)
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes byte_buf
        option unit unit_struct newtype_struct seq tuple tuple_struct map struct enum
        identifier ignored_any
    }
}

impl<'de, A: MapAccess<'de>> MapAccess<'de> for SettingsOfSlot<'_, A> {
    type Error = A::Error;

    fn next_key_seed<K: DeserializeSeed<'de>>(
        &mut self,
        seed: K,
    ) -> Result<Option<K::Value>, A::Error> {
        let mut seed = Some(seed);
        loop {
            match self.map.next_key_seed(KeySeed { seed: &mut seed })? {
                None => return Ok(None),
                Some(Key::Settings(v)) => return Ok(Some(v)),
                Some(Key::Slot(k)) => self.keys.read(k, &mut self.map)?,
            }
        }
    }

    fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value, A::Error> {
        self.map.next_value_seed(seed)
    }
}

enum Key<T> {
    Slot(&'static str),
    Settings(T),
}

/// Reads a key; a slot key is kept for the slot, any other goes to `S`'s field seed, inside the
/// deserializer of the key itself (so an unknown key is reported at its own span).
struct KeySeed<'s, K> {
    seed: &'s mut Option<K>,
}

impl<'de, K: DeserializeSeed<'de>> DeserializeSeed<'de> for KeySeed<'_, K> {
    type Value = Key<K::Value>;

    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
        let key = String::deserialize(d)?;
        if let Some(k) = SLOT_KEYS.iter().find(|k| **k == key) {
            return Ok(Key::Slot(k));
        }
        let seed = self.seed.take().expect("one settings key per call");
        seed.deserialize(de::value::StringDeserializer::<D::Error>::new(key))
            .map(Key::Settings)
    }
}

/// The settings of a slot that has none of its own beside the slot keys (`[link]`, `[logger]`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoSettings {}

/// Sets `a.b.c=VALUE` in a TOML table. VALUE is read as TOML (`false`, `20`, `"x"`, `[1, 2]`);
/// anything that is not valid TOML is taken as a string (`10ms`). `flag` names the option in
/// errors (`--set`).
pub fn apply_set(table: &mut toml::Table, assignment: &str, flag: &str) -> Result<(), String> {
    let (key, raw) = assignment.split_once('=').ok_or_else(|| {
        format!("{flag} {assignment:?}: expected KEY=VALUE, e.g. planner.vortex=false")
    })?;
    let key = key.trim();
    let value = match toml::from_str::<toml::Table>(&format!("v = {raw}")) {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or(toml::Value::String(raw.to_string())),
        Err(_) => toml::Value::String(raw.trim().to_string()),
    };
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(format!("{flag} {assignment:?}: bad key {key:?}"));
    }
    let mut current = table;
    for p in &parts[..parts.len() - 1] {
        let entry = current
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        current = entry
            .as_table_mut()
            .ok_or_else(|| format!("{flag} {assignment:?}: `{p}` is not a table"))?;
    }
    current.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
}

/// Reads one section of a launch file's text as `T` (a missing section is `T::default()`),
/// straight from the text so that errors name the key and its line.
pub fn section_from_str<T: DeserializeOwned + Default>(
    text: &str,
    section: &str,
) -> Result<T, toml::de::Error> {
    let d = toml::de::Deserializer::parse(text)?;
    d.deserialize_map(SectionVisitor::<T> {
        section,
        value: PhantomData,
    })
}

struct SectionVisitor<'a, T> {
    section: &'a str,
    value: PhantomData<T>,
}

impl<'de, T: Deserialize<'de> + Default> Visitor<'de> for SectionVisitor<'_, T> {
    type Value = T;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a launch file")
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<T, A::Error> {
        let mut value = None;
        while let Some(key) = map.next_key::<String>()? {
            if key == self.section {
                value = Some(map.next_value::<T>()?);
            } else {
                map.next_value::<IgnoredAny>()?;
            }
        }
        Ok(value.unwrap_or_default())
    }
}

/// A node's settings: defaults <- the `section` of the launch file (if any) <- `sets`
/// (`KEY=VALUE`, keys relative to the section, values as the launcher's `--set`). Strict:
/// unknown keys and bad values are refused, naming the key (and, in the file, its line).
pub fn load_section<T: DeserializeOwned + Default>(
    launch: Option<&Path>,
    section: &str,
    sets: &[String],
) -> Result<T, String> {
    let text = match launch {
        Some(path) => std::fs::read_to_string(path)
            .map_err(|e| format!("cannot read the launch file {}: {e}", path.display()))?,
        None => String::new(),
    };
    let source = launch.map_or_else(|| "no launch file".to_string(), |p| p.display().to_string());
    // The file as written first, so errors carry its line numbers.
    let from_file: T =
        section_from_str(&text, section).map_err(|e| format!("{source}: [{section}]: {e}"))?;
    if sets.is_empty() {
        return Ok(from_file);
    }
    let mut table: toml::Table = toml::from_str(&text).map_err(|e| format!("{source}: {e}"))?;
    let mut sec = match table.remove(section) {
        Some(toml::Value::Table(t)) => t,
        Some(_) => return Err(format!("{source}: `{section}` is not a table")),
        None => toml::Table::new(),
    };
    for s in sets {
        apply_set(&mut sec, s, "--set")?;
    }
    T::deserialize(toml::Value::Table(sec)).map_err(|e| {
        let given: Vec<String> = sets.iter().map(|s| format!("--set {s}")).collect();
        format!(
            "{source}: [{section}] with overrides {}: {e}",
            given.join(" ")
        )
    })
}

/// Where a node's settings are in the launch file.
pub trait Section {
    /// The settings struct.
    type Settings: DeserializeOwned + Default + Clone + fmt::Debug;
    /// The table of launch.toml (`planner`, `sim`, ...).
    const NAME: &'static str;
    /// Whether the table also holds the slot keys ([`Slot`]): then those are accepted (and
    /// left to the launcher) beside the settings.
    const IN_SLOT: bool;
    /// A contradiction serde cannot see, refused when the settings are read.
    fn problem(_settings: &Self::Settings) -> Option<String> {
        None
    }
}

/// The `[planner]` table: [`apf::PlannerSettings`], read by the planner and by the route
/// process (which plans with its `route` settings, as the in-planner route variant does).
pub struct PlannerSection;

impl Section for PlannerSection {
    type Settings = apf::PlannerSettings;
    const NAME: &'static str = "planner";
    const IN_SLOT: bool = true;
}

/// The `[sim]` table: [`plant::SimSettings`], read by sim-robot and virtual-mcu.
pub struct SimSection;

impl Section for SimSection {
    type Settings = plant::SimSettings;
    const NAME: &'static str = "sim";
    const IN_SLOT: bool = false;
}

/// Reads a node's section for its argument parser: flatten it into the node's `clap` arguments
/// beside [`CommonArgs`](crate::CommonArgs), which holds `--launch` and `--set`. Parsing then
/// reads the section ([`load_section`]); an unreadable file, an unknown key or a bad value is a
/// usage error. Derefs to the settings.
///
/// Declare it **before** `common`: clap's derive takes each field's values out of the matches,
/// so a field after `common` would no longer see `--launch` and `--set`.
pub struct Settings<X: Section>(pub X::Settings);

impl<X: Section> Settings<X> {
    /// Defaults <- `launch`'s section <- `sets`.
    pub fn load(launch: Option<&Path>, sets: &[String]) -> Result<Self, String> {
        let settings = if X::IN_SLOT {
            load_section::<Slot<X::Settings>>(launch, X::NAME, sets)?.settings
        } else {
            load_section::<X::Settings>(launch, X::NAME, sets)?
        };
        if let Some(why) = X::problem(&settings) {
            return Err(format!("[{}] {why}", X::NAME));
        }
        Ok(Self(settings))
    }
}

impl<X: Section> Clone for Settings<X> {
    fn clone(&self) -> Self {
        Self(self.0.clone())
    }
}

impl<X: Section> fmt::Debug for Settings<X> {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        self.0.fmt(f)
    }
}

impl<X: Section> std::ops::Deref for Settings<X> {
    type Target = X::Settings;
    fn deref(&self) -> &X::Settings {
        &self.0
    }
}

/// The launch file given with `--launch`, or else in `$APFNAV_LAUNCH`.
pub fn launch_path(given: Option<&Path>) -> Option<PathBuf> {
    given
        .map(Path::to_path_buf)
        .or_else(|| std::env::var_os(LAUNCH_ENV).map(PathBuf::from))
}

impl<X: Section> clap::FromArgMatches for Settings<X> {
    fn from_arg_matches(m: &clap::ArgMatches) -> Result<Self, clap::Error> {
        let given = m.try_get_one::<PathBuf>("launch").ok().flatten();
        let launch = launch_path(given.map(PathBuf::as_path));
        let sets: Vec<String> = m
            .try_get_many::<String>("set")
            .ok()
            .flatten()
            .map(|v| v.cloned().collect())
            .unwrap_or_default();
        Self::load(launch.as_deref(), &sets).map_err(|e| {
            clap::Error::raw(
                clap::error::ErrorKind::ValueValidation,
                format!("{}\n", e.trim_end()),
            )
        })
    }

    fn update_from_arg_matches(&mut self, m: &clap::ArgMatches) -> Result<(), clap::Error> {
        *self = Self::from_arg_matches(m)?;
        Ok(())
    }
}

impl<X: Section> clap::Args for Settings<X> {
    fn augment_args(cmd: clap::Command) -> clap::Command {
        cmd
    }
    fn augment_args_for_update(cmd: clap::Command) -> clap::Command {
        cmd
    }
}

#[cfg(test)]
mod tests;
