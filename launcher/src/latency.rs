//! Per-stage and end-to-end latency from the stamps each cycle carries (all CLOCK_MONOTONIC of
//! one machine), in hdrhistograms at nanosecond resolution, reported in microseconds.

use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use shared_types::{CycleReport, ScanSample, Stamp};
use std::collections::BTreeMap;

/// (name, from, to): the hops between processes and the compute inside each stage.
pub fn stage_spans() -> &'static [(&'static str, Stamp, Stamp)] {
    &shared_types::SPANS[..shared_types::STAGE_SPAN_COUNT]
}

/// The iceoryx2 hops a cycle crosses (link -> odometry -> planner -> link).
pub const HOPS: u32 = 3;

const HIGHEST_NS: u64 = 60_000_000_000;

/// A cycle that missed its deadline, and where its time went.
#[derive(Debug, Clone, serde::Serialize)]
pub struct DeadlineMiss {
    pub cycle: u64,
    pub e2e_us: f64,
    pub slowest_stage: &'static str,
    pub slowest_stage_us: f64,
    /// `stage_compute` when a stage's own step took the time (our code); `host_stall` when a
    /// hop between processes did: the message was there, the receiver was not scheduled. The
    /// stall is `slowest_stage_us`.
    pub cause: &'static str,
}

/// The spans that are a stage's own compute; the others are waits on the host (hops, wake-ups).
const COMPUTE_SPANS: [&str; 4] = ["link_publish", "odometry", "planner", "link_apply"];

/// The range sensor's spans, from each scan's own times (the sensor is beside the ring, not in
/// the cycle's stamp trail): the hop from the link's telemetry publish to the sensor, and the
/// sensor's scan. Only in the table when a sensor ran.
pub const SENSOR_SPANS: [&str; 2] = ["hop_link_sensor", "sensor"];

pub struct LatencyBook {
    spans: Vec<Histogram<u64>>,
    /// [`SENSOR_SPANS`], in that order.
    sensor: [Histogram<u64>; 2],
    e2e: Histogram<u64>,
    budget_ns: u64,
    misses: u64,
    misses_by_compute: u64,
    miss_log: Vec<DeadlineMiss>,
    last_e2e_ns: u64,
    worst_e2e_ns: u64,
}

const MISS_LOG_MAX: usize = 1000;

fn histogram() -> Histogram<u64> {
    match Histogram::new_with_bounds(1, HIGHEST_NS, 3) {
        Ok(h) => h,
        Err(e) => unreachable!("constant histogram bounds are valid: {e}"),
    }
}

fn us(ns: u64) -> f64 {
    ns as f64 / 1000.0
}

/// `{count, p50, p90, p99, p999, max}` in microseconds (`null`s when nothing was recorded).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct LatencyStats {
    pub count: u64,
    pub p50: Option<f64>,
    pub p90: Option<f64>,
    pub p99: Option<f64>,
    pub p999: Option<f64>,
    pub max: Option<f64>,
}

/// The `latency_us` object of summary.json: one entry per span and `e2e`.
pub type LatencyTable = BTreeMap<String, LatencyStats>;

/// The histogram's count and percentiles in microseconds.
pub fn summarize(h: &Histogram<u64>) -> LatencyStats {
    if h.is_empty() {
        return LatencyStats::default();
    }
    LatencyStats {
        count: h.len(),
        p50: Some(us(h.value_at_quantile(0.50))),
        p90: Some(us(h.value_at_quantile(0.90))),
        p99: Some(us(h.value_at_quantile(0.99))),
        p999: Some(us(h.value_at_quantile(0.999))),
        max: Some(us(h.max())),
    }
}

impl LatencyBook {
    pub fn new(budget_ns: u64) -> Self {
        Self {
            spans: stage_spans().iter().map(|_| histogram()).collect(),
            sensor: [histogram(), histogram()],
            e2e: histogram(),
            budget_ns,
            misses: 0,
            misses_by_compute: 0,
            miss_log: Vec::new(),
            last_e2e_ns: 0,
            worst_e2e_ns: 0,
        }
    }

    pub fn record(&mut self, report: &CycleReport) {
        let s = &report.header.stamps;
        let mut slowest = ("", 0u64);
        for ((name, from, to), h) in stage_spans().iter().zip(self.spans.iter_mut()) {
            if let Some(ns) = s.span_ns(*from, *to) {
                h.saturating_record(ns.max(1));
                if ns > slowest.1 {
                    slowest = (name, ns);
                }
            }
        }
        let Some(e2e) = s.span_ns(Stamp::TelemetryArrived, Stamp::SetpointApplied) else {
            return;
        };
        let total = e2e + report.wire_time_ns;
        self.e2e.saturating_record(total.max(1));
        self.last_e2e_ns = total;
        self.worst_e2e_ns = self.worst_e2e_ns.max(total);
        if total > self.budget_ns {
            self.misses += 1;
            if self.miss_log.len() < MISS_LOG_MAX {
                self.miss_log.push(DeadlineMiss {
                    cycle: report.header.cycle,
                    e2e_us: us(total),
                    slowest_stage: slowest.0,
                    slowest_stage_us: us(slowest.1),
                    cause: if COMPUTE_SPANS.contains(&slowest.0) {
                        "stage_compute"
                    } else {
                        "host_stall"
                    },
                });
            }
            if COMPUTE_SPANS.contains(&slowest.0) {
                self.misses_by_compute += 1;
            }
        }
    }

    /// A scan's hop and compute (from the telemetry's publish stamp, which the scan carries,
    /// and the sensor's own times).
    pub fn record_scan(&mut self, scan: &ScanSample) {
        let published = scan.header.stamps.get(Stamp::TelemetryPublished);
        let (received, done) = (scan.sensor_received_ns, scan.sensor_published_ns);
        if published != 0 && received >= published {
            self.sensor[0].saturating_record((received - published).max(1));
        }
        if received != 0 && done >= received {
            self.sensor[1].saturating_record((done - received).max(1));
        }
    }

    pub fn misses(&self) -> u64 {
        self.misses
    }

    /// Misses whose time went into a stage's own compute (our code), not into a hop.
    pub fn misses_by_compute(&self) -> u64 {
        self.misses_by_compute
    }

    pub fn miss_log(&self) -> &[DeadlineMiss] {
        &self.miss_log
    }

    pub fn last_e2e_us(&self) -> f64 {
        us(self.last_e2e_ns)
    }

    pub fn worst_e2e_us(&self) -> f64 {
        us(self.worst_e2e_ns)
    }

    pub fn budget_us(&self) -> f64 {
        us(self.budget_ns)
    }

    pub fn e2e(&self) -> &Histogram<u64> {
        &self.e2e
    }

    pub fn span(&self, name: &str) -> Option<&Histogram<u64>> {
        stage_spans()
            .iter()
            .position(|(n, _, _)| *n == name)
            .map(|i| &self.spans[i])
            .or_else(|| {
                SENSOR_SPANS
                    .iter()
                    .position(|n| *n == name)
                    .map(|i| &self.sensor[i])
            })
    }

    /// The `latency_us` object of summary.json: one entry per span and `e2e`.
    pub fn table(&self) -> LatencyTable {
        let mut m: LatencyTable = stage_spans()
            .iter()
            .zip(&self.spans)
            .map(|((name, _, _), h)| (name.to_string(), summarize(h)))
            .collect();
        for (name, h) in SENSOR_SPANS.iter().zip(&self.sensor) {
            if !h.is_empty() {
                m.insert(name.to_string(), summarize(h));
            }
        }
        m.insert("e2e".into(), summarize(&self.e2e));
        m
    }

    /// [`Self::table`] as JSON.
    pub fn json(&self) -> Value {
        serde_json::to_value(self.table()).unwrap_or(Value::Null)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report(cycle: u64, stamps_us: [u64; 8]) -> CycleReport {
        let mut r = CycleReport::default();
        r.header.cycle = cycle;
        for (i, t) in stamps_us.iter().enumerate() {
            r.header.stamps.ns[i] = t * 1000;
        }
        r
    }

    #[test]
    fn spans_e2e_and_misses() {
        let mut b = LatencyBook::new(1_000_000); // 1 ms budget
        b.record(&report(0, [100, 101, 141, 143, 183, 184, 224, 225]));
        assert_eq!(b.misses(), 0);
        // 3 significant figures: within 0.1 % of the 40 us hop.
        let hop = b.span("hop_link_odometry").map_or(0, |h| h.max());
        assert!((39_960..=40_040).contains(&hop), "{hop}");
        assert!((b.last_e2e_us() - 125.0).abs() < 0.2);
        // A cycle whose planner took 2 ms misses and names the planner.
        b.record(&report(1, [100, 101, 141, 143, 183, 2183, 2224, 2225]));
        assert_eq!(b.misses(), 1);
        assert_eq!(b.miss_log()[0].cycle, 1);
        assert_eq!(b.miss_log()[0].slowest_stage, "planner");
        assert_eq!(b.miss_log()[0].cause, "stage_compute");
        assert_eq!(b.misses_by_compute(), 1);
        // A cycle whose hop to odometry took 2 ms is a host stall, not our code.
        b.record(&report(2, [100, 101, 2101, 2103, 2143, 2144, 2184, 2185]));
        assert_eq!(b.miss_log()[1].cause, "host_stall");
        assert_eq!(b.misses_by_compute(), 1);
        let j = b.json();
        assert_eq!(j["e2e"]["count"], 3);
        assert!(j["planner"]["max"].as_f64().unwrap_or(0.0) > 1990.0);
    }

    #[test]
    fn the_sensor_spans_come_from_the_scans_and_only_when_there_are_scans() {
        let mut b = LatencyBook::new(1_000_000);
        assert!(b.json().get("sensor").is_none(), "no sensor, no row");
        let mut scan = ScanSample::default();
        scan.header.stamps.set(Stamp::TelemetryPublished, 1_000_000);
        scan.sensor_received_ns = 1_050_000;
        scan.sensor_published_ns = 1_080_000;
        b.record_scan(&scan);
        let hop = b.span("hop_link_sensor").map_or(0, |h| h.max());
        assert!((49_950..=50_050).contains(&hop), "{hop}");
        let compute = b.span("sensor").map_or(0, |h| h.max());
        assert!((29_970..=30_030).contains(&compute), "{compute}");
        assert_eq!(b.json()["sensor"]["count"], 1);
        // An unstamped scan (an external sensor that leaves the times 0) is not counted.
        b.record_scan(&ScanSample::default());
        assert_eq!(b.json()["sensor"]["count"], 1);
    }

    #[test]
    fn unstamped_cycles_are_not_counted() {
        let mut b = LatencyBook::new(1_000_000);
        b.record(&CycleReport::default());
        assert_eq!(b.e2e().len(), 0);
    }
}
