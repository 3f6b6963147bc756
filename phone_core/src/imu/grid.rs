//! Irregular samples onto the protocol's uniform 100 Hz UTC grid (`shared_proto.imu.grid`).
//!
//! Grid point `g` lies at `g * period_ns` UTC, so grid indexes mean the same thing on every phone and across
//! app restarts. Each point is linearly interpolated from the two input samples around it; where those lie
//! more than `max_gap_ns` apart the point is a *gap*: marked, holding the previous value, never to be used.

use super::checks::{count, Rejections};
use super::samples::ImuSample;

/// ns: the protocol's grid period (10 ms, 100 Hz).
pub const SAMPLE_PERIOD_NS: i64 = 10_000_000;

/// `a.div_euclid(b)` rounded up: Python's `-(-a // b)`.
pub fn ceil_div(a: i64, b: i64) -> i64 {
    -((-a).div_euclid(b))
}

/// IMU samples on the uniform UTC grid, as the phone sends them.
///
/// Sample `i` lies at `start_utc_ns + i * period_ns`; `start_utc_ns` is a multiple of `period_ns`. The three
/// vectors have one row per sample.
#[derive(Clone, Debug, PartialEq)]
pub struct UniformImuSeries {
    /// UTC ns of the first sample.
    pub start_utc_ns: i64,
    /// Grid period, ns.
    pub period_ns: i64,
    /// [N] of [x, y, z], m/s², physical acceleration, gravity removed, device frame.
    pub acceleration_mps2: Vec<[f64; 3]>,
    /// [N] of [x, y, z], rad/s, device frame.
    pub rotation_rate_radps: Vec<[f64; 3]>,
    /// [N]: true marks a grid point with no measurement around it (values repeat the previous ones).
    pub gap: Vec<bool>,
    /// One-sigma uncertainty of the boot-to-UTC mapping, ns.
    pub clock_uncertainty_ns: i64,
}

impl UniformImuSeries {
    /// No samples, starting at `start_utc_ns`.
    pub fn empty(start_utc_ns: i64, period_ns: i64) -> UniformImuSeries {
        UniformImuSeries {
            start_utc_ns,
            period_ns,
            acceleration_mps2: Vec::new(),
            rotation_rate_radps: Vec::new(),
            gap: Vec::new(),
            clock_uncertainty_ns: 0,
        }
    }

    pub fn len(&self) -> usize {
        self.gap.len()
    }

    pub fn is_empty(&self) -> bool {
        self.gap.is_empty()
    }

    /// UTC ns of sample `i`.
    pub fn utc_ns_at(&self, i: usize) -> i64 {
        self.start_utc_ns + i as i64 * self.period_ns
    }

    /// UTC ns one period after the last sample (where a continuation would start).
    pub fn end_utc_ns(&self) -> i64 {
        self.utc_ns_at(self.len())
    }

    /// Samples `start..end` as their own series.
    pub fn slice(&self, start: usize, end: usize) -> UniformImuSeries {
        UniformImuSeries {
            start_utc_ns: self.utc_ns_at(start),
            period_ns: self.period_ns,
            acceleration_mps2: self.acceleration_mps2[start..end].to_vec(),
            rotation_rate_radps: self.rotation_rate_radps[start..end].to_vec(),
            gap: self.gap[start..end].to_vec(),
            clock_uncertainty_ns: self.clock_uncertainty_ns,
        }
    }

    fn extend(&mut self, other: &UniformImuSeries) {
        self.acceleration_mps2.extend_from_slice(&other.acceleration_mps2);
        self.rotation_rate_radps.extend_from_slice(&other.rotation_rate_radps);
        self.gap.extend_from_slice(&other.gap);
        self.clock_uncertainty_ns = other.clock_uncertainty_ns;
    }
}

/// Join consecutive series into as few as possible; a new run starts where the grid jumps. Empty parts are
/// dropped; each joined run keeps its last part's clock uncertainty.
pub fn concatenate(parts: &[UniformImuSeries]) -> Vec<UniformImuSeries> {
    let mut runs: Vec<UniformImuSeries> = Vec::new();
    for part in parts.iter().filter(|part| !part.is_empty()) {
        match runs.last_mut() {
            Some(run) if run.end_utc_ns() == part.start_utc_ns && run.period_ns == part.period_ns => run.extend(part),
            _ => runs.push(part.clone()),
        }
    }
    runs
}

/// Settings of [`GridResampler`], ns.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridOptions {
    /// Grid period (the protocol fixes 10 ms).
    pub period_ns: i64,
    /// Two input samples further apart leave the points between them as gaps (35 ms tolerates Core Motion's
    /// irregular ~10.6 ms spacing and one or two lost samples).
    pub max_gap_ns: i64,
    /// A jump in input time longer than this restarts the grid instead of filling it with gap points.
    pub restart_after_ns: i64,
}

impl Default for GridOptions {
    fn default() -> GridOptions {
        GridOptions { period_ns: SAMPLE_PERIOD_NS, max_gap_ns: 35_000_000, restart_after_ns: 2_000_000_000 }
    }
}

/// Streaming resampler onto the UTC grid. A grid point is emitted as soon as a sample at or after it has
/// arrived. Samples not later than the previous one are rejected and counted.
#[derive(Debug, Clone, Default)]
pub struct GridResampler {
    pub options: GridOptions,
    pub rejections: Rejections,
    last: Option<(i64, [f64; 6])>,
    next_index: Option<i64>,
    held: Option<[f64; 6]>,
}

fn row(sample: &ImuSample) -> [f64; 6] {
    let (a, w) = (sample.acceleration_mps2, sample.rotation_rate_radps);
    [a[0], a[1], a[2], w[0], w[1], w[2]]
}

impl GridResampler {
    pub fn new(options: GridOptions) -> GridResampler {
        GridResampler { options, ..GridResampler::default() }
    }

    /// Resample a chunk (UTC-stamped, in arrival order); returns the completed grid runs (usually one; more
    /// after a restart), each stamped with `clock_uncertainty_ns`.
    pub fn push(&mut self, samples: &[ImuSample], clock_uncertainty_ns: i64) -> Vec<UniformImuSeries> {
        let mut accepted: Vec<(i64, [f64; 6])> = Vec::with_capacity(samples.len());
        let mut latest = self.last.map_or(i64::MIN, |(t, _)| t);
        for sample in samples {
            if sample.utc_ns > latest {
                latest = sample.utc_ns;
                accepted.push((sample.utc_ns, row(sample)));
            } else if sample.utc_ns == latest {
                count(&mut self.rejections, "duplicate", 1);
            } else {
                count(&mut self.rejections, "out_of_order", 1);
            }
        }
        let mut runs = Vec::new();
        let mut start = 0;
        while start < accepted.len() {
            let mut end = start + 1;
            while end < accepted.len() && accepted[end].0 - accepted[end - 1].0 <= self.options.restart_after_ns {
                end += 1;
            }
            if let Some((last_utc_ns, _)) = self.last {
                if accepted[start].0 - last_utc_ns > self.options.restart_after_ns {
                    count(&mut self.rejections, "grid_restart", 1);
                    self.last = None;
                    self.next_index = None;
                }
            }
            runs.extend(self.resample(&accepted[start..end], clock_uncertainty_ns));
            start = end;
        }
        runs
    }

    fn resample(&mut self, piece: &[(i64, [f64; 6])], clock_uncertainty_ns: i64) -> Option<UniformImuSeries> {
        let period = self.options.period_ns;
        let mut points: Vec<(i64, [f64; 6])> = Vec::with_capacity(piece.len() + 1);
        points.extend(self.last);
        points.extend_from_slice(piece);
        let next_index = *self.next_index.get_or_insert(ceil_div(points[0].0, period));
        let (last_utc_ns, last_values) = *points.last().expect("a piece is not empty");
        let last_index = last_utc_ns.div_euclid(period);
        self.last = Some((last_utc_ns, last_values));
        if last_index < next_index {
            return None;
        }
        self.next_index = Some(last_index + 1);
        let count = (last_index - next_index + 1) as usize;
        let mut values: Vec<[f64; 6]> = Vec::with_capacity(count);
        let mut gap = Vec::with_capacity(count);
        let mut right = 0;
        for index in next_index..=last_index {
            let grid = index * period;
            // The first input at or after the grid point (numpy's searchsorted, side "left").
            while points[right].0 < grid {
                right += 1;
            }
            let left = right.saturating_sub(1);
            let (t_left, v_left) = points[left];
            let (t_right, v_right) = points[right];
            let exact = t_right == grid;
            let span = (t_right - t_left) as f64;
            gap.push(!exact && span > self.options.max_gap_ns as f64);
            let weight = if exact || span == 0.0 { 1.0 } else { (grid - t_left) as f64 / span };
            values.push(std::array::from_fn(|c| v_left[c] + weight * (v_right[c] - v_left[c])));
        }
        // Gap points repeat the last measured value before them (or the last emitted one, or zeros).
        let mut held = self.held.unwrap_or([0.0; 6]);
        for (value, &is_gap) in values.iter_mut().zip(&gap) {
            if is_gap {
                *value = held;
            } else {
                held = *value;
            }
        }
        self.held = values.last().copied();
        Some(UniformImuSeries {
            start_utc_ns: next_index * period,
            period_ns: period,
            acceleration_mps2: values.iter().map(|v| [v[0], v[1], v[2]]).collect(),
            rotation_rate_radps: values.iter().map(|v| [v[3], v[4], v[5]]).collect(),
            gap,
            clock_uncertainty_ns,
        })
    }
}
