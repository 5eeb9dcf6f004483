//! What the logger writes: a channel per service (JSON Lines file, MCAP channel, gap
//! counting), the MCAP file with its `/world`, `/log_gaps` and Foxglove channels, and the
//! logger as a `runtime::SampleSink`. No ports: `runtime::run_sink` feeds it.

use crate::mcap_sink::McapSink;
use crate::node::{mcap_path, publish_stamp, Args, GAPS_TOPIC, MAX_INSTANCES, WORLD_TOPIC};
use crate::{Gap, GapCounter, JsonLinesSink, Resumed};
use runtime::{Clock, SampleSink};
use shared_types::{services, Sample};
use std::any::Any;
use std::collections::BTreeMap;
use std::error::Error;
use std::path::Path;
use views::derived::{Derived, View};
use views::{foxglove, schema};

/// One service being recorded.
pub(crate) struct Channel {
    service: &'static str,
    pub(crate) sink: JsonLinesSink,
    mcap_channel: u16,
    gaps: GapCounter,
    /// The last sequence number an earlier logger instance wrote to the JSON Lines file.
    resumed_after: Option<u64>,
    resumed: Resumed,
}

/// The MCAP file, its `/log_gaps` channel and its Foxglove channels.
pub(crate) struct Recorder {
    pub(crate) mcap: McapSink,
    gaps_channel: u16,
    pub(crate) gap_messages: u32,
    /// The channel and message count of each Foxglove view, in the order of `View::ALL`.
    views: [(u16, u32); View::ALL.len()],
    /// Which Foxglove messages a sample gives (shared with the live bridge).
    derived: Derived,
}

impl Recorder {
    fn gap(&mut self, service: &str, gap: &Gap, now_ns: u64) -> Result<(), Box<dyn Error>> {
        let json = serde_json::to_vec(&schema::gap_message(service, gap.from_seq, gap.to_seq))
            .map_err(|e| format!("encoding a gap message: {e}"))?;
        self.gap_messages += 1;
        self.mcap
            .write(self.gaps_channel, self.gap_messages, now_ns, now_ns, &json)?;
        Ok(())
    }

    /// Writes one Foxglove message of `view` logged at `log_ns`.
    fn write_view(
        mcap: &mut McapSink,
        views: &mut [(u16, u32); View::ALL.len()],
        view: View,
        message: &serde_json::Value,
        log_ns: u64,
    ) -> Result<(), String> {
        let json = serde_json::to_vec(message)
            .map_err(|e| format!("encoding a {} message: {e}", view.topic()))?;
        let slot = View::ALL
            .iter()
            .position(|v| *v == view)
            .ok_or_else(|| format!("no channel for {}", view.topic()))?;
        let (channel, count) = &mut views[slot];
        *count += 1;
        mcap.write(*channel, *count, log_ns, log_ns, &json)
    }

    /// Writes the trail as it is to `/scene` (also at the end of the run).
    pub(crate) fn write_trail(&mut self, log_ns: u64) -> Result<(), String> {
        let update = self.derived.trail_message(self.mcap.unix_ns(log_ns));
        Self::write_view(
            &mut self.mcap,
            &mut self.views,
            View::Scene,
            &update,
            log_ns,
        )
    }

    /// The Foxglove messages of a sample (see `views::derived`), logged at its data's time.
    fn foxglove_poses(&mut self, sample: &dyn Any, log_ns: u64) -> Result<(), String> {
        let data_ns = views::derived::data_time_ns(sample, log_ns);
        let unix_ns = self.mcap.unix_ns(data_ns);
        let (mcap, views) = (&mut self.mcap, &mut self.views);
        self.derived
            .on_sample(sample, unix_ns, &mut |view, message| {
                Self::write_view(mcap, views, view, message, data_ns)
            })
    }
}

/// The sequence number of a logged line's sample.
fn logged_seq(line: &str) -> Result<u64, String> {
    let v: serde_json::Value = serde_json::from_str(line).map_err(|e| e.to_string())?;
    v["sample"]["header"]["seq"]
        .as_u64()
        .ok_or_else(|| "no sample.header.seq".to_string())
}

impl Channel {
    /// Opens the JSON Lines file and the MCAP channel of `service`.
    pub(crate) fn open(
        service: &'static str,
        dir: &Path,
        mcap: &mut McapSink,
    ) -> Result<Self, Box<dyn Error>> {
        let name = service.rsplit('/').next().unwrap_or(service);
        let path = dir.join(format!("{name}.jsonl"));
        let (schema_name, schema) = schema::for_service(service)
            .ok_or_else(|| format!("no JSON schema for service {service}"))?;
        let (sink, resumed) = JsonLinesSink::open_append(&path)
            .map_err(|e| format!("cannot open {} for appending: {e}", path.display()))?;
        if resumed.dropped_bytes > 0 {
            runtime::say!(
                "logger: {}: removed a cut last line ({} bytes) an earlier instance left",
                path.display(),
                resumed.dropped_bytes
            );
        }
        let kept = resumed.kept_bytes;
        let resumed_after = match resumed.last_line.as_deref().map(logged_seq) {
            Some(Ok(seq)) => Some(seq),
            Some(Err(e)) => {
                // Recording goes on; only the gap since the earlier instance is not known.
                runtime::say!(
                    "logger: {} ({kept} bytes kept): the last line is not a sample ({e}); \
                     counting gaps from scratch",
                    path.display()
                );
                None
            }
            None => None,
        };
        Ok(Self {
            service,
            sink,
            mcap_channel: mcap.add_json_channel(service, schema_name, &schema)?,
            gaps: resumed_after.map_or_else(GapCounter::default, GapCounter::resume_after),
            resumed_after,
            resumed,
        })
    }

    /// Writes one sample received at `log_ns`: JSON Lines, MCAP, a gap message if its
    /// sequence number jumped, the Foxglove poses.
    fn record<T: Sample + serde::Serialize>(
        &mut self,
        s: &T,
        log_ns: u64,
        recorder: &mut Recorder,
    ) -> Result<(), Box<dyn Error>> {
        let header = s.header();
        if let Some(gap) = self.gaps.observe(header.seq) {
            recorder.gap(T::SERVICE, &gap, log_ns)?;
        }
        let json =
            serde_json::to_vec(s).map_err(|e| format!("encoding a {} sample: {e}", T::SERVICE))?;
        self.sink
            .write_json(log_ns, &json)
            .map_err(|e| format!("writing {}: {e}", self.sink.path()))?;
        let publish_ns = publish_stamp(T::SERVICE)
            .map(|stamp| header.stamps.get(stamp))
            .filter(|&ns| ns != 0)
            .unwrap_or(log_ns);
        // The MCAP sequence field is 32 bits; the full seq is in the JSON.
        recorder.mcap.write(
            self.mcap_channel,
            header.seq as u32,
            log_ns,
            publish_ns,
            &json,
        )?;
        recorder.foxglove_poses(s as &dyn Any, log_ns)?;
        Ok(())
    }

    pub(crate) fn report(&self) -> runtime::ChannelCounters {
        runtime::ChannelCounters {
            received: self.gaps.received,
            missing: self.gaps.missing,
            gaps: self.gaps.gaps,
            publisher_restarts: self.gaps.restarts,
            resumed_after_seq: self.resumed_after,
            dropped_cut_line_bytes: self.resumed.dropped_bytes,
        }
    }
}

fn read_file(path: &Path, what: &str) -> Result<Vec<u8>, String> {
    std::fs::read(path).map_err(|e| format!("cannot read {what} {}: {e}", path.display()))
}

/// The CLI options, as the `run` metadata record.
fn run_metadata(args: &Args, instance: u32) -> BTreeMap<String, String> {
    let c = &args.common;
    let opt = |v: Option<String>| v.unwrap_or_default();
    let unix_s = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0);
    [
        ("process", "logger".to_string()),
        ("pid", std::process::id().to_string()),
        ("instance", instance.to_string()),
        ("started_unix_s", format!("{unix_s:.3}")),
        ("namespace", opt(c.namespace().ok())),
        ("scenario", c.scenario.display().to_string()),
        ("cycle", humantime::format_duration(c.cycle).to_string()),
        ("wait", c.wait.name().to_string()),
        ("core", opt(c.core.map(|v| v.to_string()))),
        ("fifo_priority", opt(c.fifo_priority.map(|v| v.to_string()))),
        (
            "facts",
            opt(c.facts.as_ref().map(|p| p.display().to_string())),
        ),
        ("out", args.out.display().to_string()),
        (
            "launch_file",
            opt(args.launch_file.as_ref().map(|p| p.display().to_string())),
        ),
        (
            "chunk_interval",
            humantime::format_duration(args.chunk_interval).to_string(),
        ),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect()
}

/// Starts the MCAP file at the first free name: the `/world` channel and message, the
/// `/log_gaps` channel, attachments, the `run` metadata.
pub(crate) fn start_mcap(args: &Args, clock: &impl Clock) -> Result<Recorder, Box<dyn Error>> {
    let now = clock.now_ns();
    let scenario_path = &args.common.scenario;
    let scenario_bytes = read_file(scenario_path, "the scenario file")?;
    let (scenario, _warnings) = scenario::Scenario::load(scenario_path)?;
    let launch = match &args.launch_file {
        Some(p) => Some((p, read_file(p, "the launch file")?)),
        None => None,
    };

    let interval_ns = args.chunk_interval.as_nanos().min(u64::MAX as u128) as u64;
    let mut found = None;
    for instance in 0..MAX_INSTANCES {
        let path = mcap_path(&args.out, instance);
        if let Some(sink) = McapSink::create_new(&path, interval_ns, now)? {
            found = Some((instance, sink));
            break;
        }
    }
    let (instance, mut mcap) = found.ok_or_else(|| {
        format!(
            "{} to {} all exist: no free MCAP file name",
            mcap_path(&args.out, 0).display(),
            mcap_path(&args.out, MAX_INSTANCES - 1).display()
        )
    })?;
    let world = mcap.add_json_channel(WORLD_TOPIC, schema::WORLD_SCHEMA_NAME, &schema::world())?;
    let gaps_channel =
        mcap.add_json_channel(GAPS_TOPIC, schema::GAP_SCHEMA_NAME, &schema::gap())?;
    let world_json = serde_json::to_vec(&schema::world_message(&scenario))
        .map_err(|e| format!("encoding the scenario: {e}"))?;
    mcap.write(world, 1, now, now, &world_json)?;
    let mut views = [(0u16, 0u32); View::ALL.len()];
    for (slot, view) in views.iter_mut().zip(View::ALL) {
        slot.0 = mcap.add_json_channel(view.topic(), view.schema_name(), &view.schema())?;
        if view == View::Scene {
            // The world at start, before any trail.
            let scene_json =
                serde_json::to_vec(&foxglove::scene_update(mcap.unix_ns(now), &scenario))
                    .map_err(|e| format!("encoding the scene: {e}"))?;
            mcap.write(slot.0, 1, now, now, &scene_json)?;
            slot.1 = 1;
        }
    }
    // Attachments are named as the run directory holds them (its copies of both files), not
    // by wherever the originals were.
    mcap.attach("scenario.toml", "application/toml", &scenario_bytes, now)?;
    if let Some((p, bytes)) = launch {
        let name = attachment_name(&args.out, p);
        mcap.attach(&name, "application/toml", &bytes, now)?;
    }
    mcap.metadata("run", run_metadata(args, instance))?;
    Ok(Recorder {
        mcap,
        gaps_channel,
        gap_messages: 0,
        views,
        derived: Derived::new(),
    })
}

/// A file's name as an attachment: its path relative to the run directory when it lies inside
/// it, else its file name.
fn attachment_name(run_dir: &Path, file: &Path) -> String {
    file.strip_prefix(run_dir)
        .ok()
        .or_else(|| file.file_name().map(Path::new))
        .unwrap_or(file)
        .display()
        .to_string()
}

/// A failed write of the log: the logger stops and exits with `runtime::EXIT_CANNOT_WRITE`,
/// which the launcher reads as "the log is lost from here, the run goes on".
fn cannot_write(e: Box<dyn Error>) -> Box<dyn Error> {
    Box::new(runtime::CannotWrite(e.to_string()))
}

/// Every service's channel and the MCAP file: the logger as a `runtime::SampleSink`.
pub(crate) struct Logger {
    pub(crate) recorder: Recorder,
    /// In the order of `shared_types::services::ALL`.
    pub(crate) channels: Vec<Channel>,
}

impl Logger {
    /// Opens a channel per service (JSON Lines file in `dir`, MCAP channel).
    pub(crate) fn open(mut recorder: Recorder, dir: &Path) -> Result<Self, Box<dyn Error>> {
        let mut channels = Vec::with_capacity(services::ALL.len());
        for service in services::ALL {
            channels.push(Channel::open(service, dir, &mut recorder.mcap)?);
        }
        Ok(Self { recorder, channels })
    }

    /// The counters of `service`'s channel.
    pub(crate) fn report(&self, service: &str) -> runtime::ChannelCounters {
        self.channels
            .iter()
            .find(|c| c.service == service)
            .map(Channel::report)
            .unwrap_or_default()
    }
}

impl SampleSink for Logger {
    fn record<T: Sample + serde::Serialize>(
        &mut self,
        sample: &T,
        now_ns: u64,
    ) -> Result<(), Box<dyn Error>> {
        let channel = self
            .channels
            .iter_mut()
            .find(|c| c.service == T::SERVICE)
            .ok_or_else(|| format!("no channel for service {}", T::SERVICE))?;
        channel
            .record(sample, now_ns, &mut self.recorder)
            .map_err(cannot_write)
    }

    fn after_wake(&mut self, now_ns: u64) -> Result<(), Box<dyn Error>> {
        for c in &mut self.channels {
            c.sink
                .flush()
                .map_err(|e| cannot_write(format!("flushing {}: {e}", c.sink.path()).into()))?;
        }
        self.recorder
            .mcap
            .maybe_flush(now_ns)
            .map_err(|e| cannot_write(e.into()))?;
        Ok(())
    }
}
