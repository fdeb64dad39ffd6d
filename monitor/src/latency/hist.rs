//! Stage histograms (`hdrhistogram`, three significant digits, 1 ns to an hour) and the
//! percentiles they report.

use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};

use super::stages::{Mode, STAGE_COUNT, STAGES, StageId};

/// Largest value a histogram holds (ns): an hour; longer ones count as an hour (the exact max
/// is kept beside).
const HIGHEST_NS: u64 = 3_600_000_000_000;

/// One stage's samples.
#[derive(Debug, Clone)]
pub struct StageHistogram {
    histogram: Histogram<u64>,
    count: u64,
    max: u64,
}

impl Default for StageHistogram {
    fn default() -> Self {
        Self {
            histogram: Histogram::new_with_bounds(1, HIGHEST_NS, 3).expect("valid bounds"),
            count: 0,
            max: 0,
        }
    }
}

/// A stage's figures (µs): what `latency.json`, `/swarm/latency` and the show's summary say.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct StageStat {
    /// The stage's name.
    pub name: String,
    /// Samples measured (before any correction for coordinated omission).
    pub count: u64,
    /// Median.
    pub p50_us: f64,
    /// 90th percentile.
    pub p90_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
    /// 99.9th percentile.
    pub p999_us: f64,
    /// The largest sample, exact.
    pub max_us: f64,
}

impl StageHistogram {
    /// Adds `ns`; with `interval`, corrected for coordinated omission against it.
    pub fn record(&mut self, ns: u64, interval: Option<u64>) {
        self.count += 1;
        self.max = self.max.max(ns);
        let v = ns.clamp(1, HIGHEST_NS);
        let _ = match interval {
            Some(i) => self.histogram.record_correct(v, i),
            None => self.histogram.record(v),
        };
    }

    /// Samples measured.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// The value (ns) at quantile `q`: the smallest sample at or below which a share `q` of
    /// the samples lie (nearest rank), to the histogram's three significant digits.
    pub fn quantile_ns(&self, q: f64) -> u64 {
        if self.count == 0 {
            return 0;
        }
        self.histogram.value_at_quantile(q).min(self.max)
    }

    /// The largest sample (ns), exact.
    pub fn max_ns(&self) -> u64 {
        self.max
    }

    /// The underlying histogram (corrected samples included), for the figures.
    pub fn histogram(&self) -> &Histogram<u64> {
        &self.histogram
    }

    /// Forgets every sample.
    pub fn reset(&mut self) {
        self.histogram.reset();
        self.count = 0;
        self.max = 0;
    }

    /// The figures of the stage `name`.
    pub fn stat(&self, name: &str) -> StageStat {
        let us = |ns: u64| ns as f64 / 1e3;
        StageStat {
            name: name.to_string(),
            count: self.count,
            p50_us: us(self.quantile_ns(0.5)),
            p90_us: us(self.quantile_ns(0.9)),
            p99_us: us(self.quantile_ns(0.99)),
            p999_us: us(self.quantile_ns(0.999)),
            max_us: us(self.max),
        }
    }
}

/// A histogram per stage of one show.
#[derive(Debug, Clone)]
pub struct StageSet {
    mode: Mode,
    stages: Vec<StageHistogram>,
}

impl StageSet {
    /// Empty histograms for a show of `mode`.
    pub fn new(mode: Mode) -> Self {
        Self {
            mode,
            stages: vec![StageHistogram::default(); STAGE_COUNT],
        }
    }

    /// Adds a sample of `stage`, corrected for coordinated omission where the stage says.
    pub fn record(&mut self, stage: StageId, ns: u64) {
        let interval = match self.mode {
            Mode::Realtime { period_ns } if STAGES[stage as usize].corrected => Some(period_ns),
            _ => None,
        };
        self.stages[stage as usize].record(ns, interval);
    }

    /// One stage's histogram.
    pub fn stage(&self, stage: StageId) -> &StageHistogram {
        &self.stages[stage as usize]
    }

    /// The figures of every stage that applies to the show and has samples, in tick order.
    pub fn stats(&self) -> Vec<StageStat> {
        STAGES
            .iter()
            .filter(|d| d.applies_to(self.mode) && self.stages[d.id as usize].count() > 0)
            .map(|d| self.stages[d.id as usize].stat(d.name))
            .collect()
    }

    /// Forgets every sample.
    pub fn reset(&mut self) {
        self.stages.iter_mut().for_each(StageHistogram::reset);
    }
}
