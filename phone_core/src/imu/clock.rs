//! Boot time to UTC (`shared_proto.imu.clock`): a lower-envelope estimate from (since-boot time, wall clock
//! at receipt) pairs.
//!
//! Every sample reaches the app some time after the sensor stamped it, so `received_utc_ns − since_boot_ns`
//! is the boot's UTC plus a delivery delay that is never negative: the estimate follows the lower envelope
//! of these offsets. Offsets are gathered into buckets (1 s of since-boot time); each closed bucket gives its
//! minimum; with enough of them a robust line through the recent minima follows the drift between the
//! sensor clock and the wall clock; before that, the lowest of the last five minima is used.
//!
//! The arithmetic follows the Python reference step for step, segment by segment (the samples of one
//! bucket within one call see one state), so a chunk gives the same UTC stamps in both.

use std::collections::VecDeque;

use super::stats::{line_fit, median};

const MAD_TO_SIGMA: f64 = 1.4826;
const RECENT_MINIMA: usize = 5;

/// Settings of [`BootClockEstimator`] (all times since-boot ns).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClockOptions {
    /// Since-boot span whose minimum offset becomes one envelope point.
    pub bucket_ns: i64,
    /// How many recent envelope points the drift line is fitted to.
    pub window_buckets: usize,
    /// Envelope points needed before a drift slope is fitted.
    pub min_buckets_for_drift: usize,
    /// The points must also span this long before a slope is fitted.
    pub min_drift_span_ns: i64,
    /// The fitted slope is clamped to ±this many ppm.
    pub max_drift_ppm: f64,
    /// An envelope point this far from the model means the wall clock was stepped: start over.
    pub step_threshold_ns: i64,
}

impl Default for ClockOptions {
    fn default() -> ClockOptions {
        ClockOptions {
            bucket_ns: 1_000_000_000,
            window_buckets: 60,
            min_buckets_for_drift: 10,
            min_drift_span_ns: 20_000_000_000,
            max_drift_ppm: 500.0,
            step_threshold_ns: 500_000_000,
        }
    }
}

/// offset(t) = intercept_ns + slope * (t − reference_ns), since-boot ns, relative to the estimator's base.
#[derive(Clone, Copy, Debug)]
struct Line {
    reference_ns: i64,
    intercept_ns: f64,
    slope: f64,
}

impl Line {
    fn offset_ns(&self, since_boot_ns: i64) -> f64 {
        self.intercept_ns + self.slope * (since_boot_ns - self.reference_ns) as f64
    }
}

/// Streaming boot-to-UTC estimator. [`update`](Self::update) returns each sample's UTC as the estimate stood
/// when it arrived; for increasing since-boot times the UTC it returns increases strictly.
#[derive(Debug, Clone)]
pub struct BootClockEstimator {
    pub options: ClockOptions,
    minima: VecDeque<(i64, i64)>,
    bucket: Option<i64>,
    bucket_min: Option<(i64, i64)>,
    bucket_range: Option<(i64, i64)>,
    line: Option<Line>,
    residual_sigma_ns: f64,
    last_utc_ns: Option<i64>,
    // Offsets are ~1.8e18 ns: kept relative to the first one seen so that f64 holds them exactly.
    base_ns: Option<i64>,
    /// Wall-clock steps seen (each restarted the estimate).
    pub steps_detected: u64,
}

impl BootClockEstimator {
    pub fn new(options: ClockOptions) -> BootClockEstimator {
        BootClockEstimator {
            options,
            minima: VecDeque::with_capacity(options.window_buckets),
            bucket: None,
            bucket_min: None,
            bucket_range: None,
            line: None,
            residual_sigma_ns: 0.0,
            last_utc_ns: None,
            base_ns: None,
            steps_detected: 0,
        }
    }

    /// Whether any pair has been seen (before that there is no estimate).
    pub fn ready(&self) -> bool {
        self.line.is_some() || self.bucket_min.is_some()
    }

    fn current_min(&self) -> f64 {
        self.bucket_min.map_or(f64::INFINITY, |(_, offset)| offset as f64)
    }

    /// One-sigma uncertainty of the current offset estimate, ns: the spread of the envelope about its line,
    /// or, with fewer than three envelope points, half the range of the current bucket's offsets.
    pub fn uncertainty_ns(&self) -> i64 {
        if self.minima.len() >= 3 {
            return self.residual_sigma_ns.round_ties_even() as i64;
        }
        match self.bucket_range {
            None => 0,
            Some((low, high)) => ((high - low) as f64 / 2.0).round_ties_even() as i64,
        }
    }

    /// Current estimate of UTC − since-boot time at `since_boot_ns`, ns; None before any pair.
    pub fn offset_ns(&self, since_boot_ns: i64) -> Option<i64> {
        let base = self.base_ns.filter(|_| self.ready())?;
        Some(base + self.offset_at(since_boot_ns, self.current_min()).round_ties_even() as i64)
    }

    /// Learn from pairs and return each sample's UTC ns.
    ///
    /// `since_boot_ns`: [N] sensor stamps, increasing; `received_utc_ns`: [N] wall clock at delivery.
    pub fn update(&mut self, since_boot_ns: &[i64], received_utc_ns: &[i64]) -> Vec<i64> {
        assert_eq!(since_boot_ns.len(), received_utc_ns.len(), "one receipt time per sample");
        let mut out = Vec::with_capacity(since_boot_ns.len());
        let mut start = 0;
        while start < since_boot_ns.len() {
            let bucket = since_boot_ns[start].div_euclid(self.options.bucket_ns);
            let mut end = start + 1;
            while end < since_boot_ns.len() && since_boot_ns[end].div_euclid(self.options.bucket_ns) == bucket {
                end += 1;
            }
            if self.bucket.is_some_and(|current| bucket > current) {
                self.close_bucket();
            }
            if self.bucket.map_or(true, |current| bucket > current) {
                self.bucket = Some(bucket);
            }
            self.update_segment(&since_boot_ns[start..end], &received_utc_ns[start..end], &mut out);
            start = end;
        }
        out
    }

    fn update_segment(&mut self, since_boot_ns: &[i64], received_utc_ns: &[i64], out: &mut Vec<i64>) {
        if since_boot_ns.is_empty() {
            return;
        }
        let base = *self.base_ns.get_or_insert(received_utc_ns[0] - since_boot_ns[0]);
        let offsets: Vec<i64> = since_boot_ns.iter().zip(received_utc_ns).map(|(t, r)| r - t - base).collect();
        if let Some(step) = self.first_backward_step(since_boot_ns, &offsets) {
            self.update_segment(&since_boot_ns[..step], &received_utc_ns[..step], out);
            self.restart();
            self.update_segment(&since_boot_ns[step..], &received_utc_ns[step..], out);
            return;
        }
        let current_min = self.current_min();
        let mut running_min = current_min;
        let mut floor = self.last_utc_ns.map_or(-i64::MAX, |last| last + 1);
        for (&t, &offset) in since_boot_ns.iter().zip(&offsets) {
            running_min = running_min.min(offset as f64);
            let mapped = t + base + self.offset_at(t, running_min).round_ties_even() as i64;
            // Never backwards: each stamp is at least the previous one + 1 ns.
            let monotonic = mapped.max(floor);
            out.push(monotonic);
            floor = monotonic + 1;
        }
        self.last_utc_ns = Some(floor - 1);
        // The first occurrence of the lowest offset, as numpy's argmin.
        let (lowest, &low) =
            offsets.iter().enumerate().fold((0, &offsets[0]), |best, (i, o)| if o < best.1 { (i, o) } else { best });
        if self.bucket_min.map_or(true, |(_, minimum)| low < minimum) {
            self.bucket_min = Some((since_boot_ns[lowest], low));
        }
        let high = *offsets.iter().max().expect("a segment is not empty");
        self.bucket_range = Some(match self.bucket_range {
            None => (low, high),
            Some((old_low, old_high)) => (low.min(old_low), high.max(old_high)),
        });
    }

    fn first_backward_step(&self, since_boot_ns: &[i64], offsets: &[i64]) -> Option<usize> {
        if !self.ready() {
            return None;
        }
        let current_min = self.current_min();
        let threshold = self.options.step_threshold_ns as f64;
        since_boot_ns
            .iter()
            .zip(offsets)
            .position(|(&t, &offset)| (offset as f64) < self.offset_at(t, current_min) - threshold)
    }

    fn restart(&mut self) {
        self.steps_detected += 1;
        self.minima.clear();
        self.bucket_min = None;
        self.bucket_range = None;
        self.line = None;
        self.last_utc_ns = None;
        self.base_ns = None;
    }

    /// The offset at `since_boot_ns`: the model where one exists, never above `running_min`.
    fn offset_at(&self, since_boot_ns: i64, running_min: f64) -> f64 {
        match self.line {
            None => running_min,
            Some(line) => line.offset_ns(since_boot_ns).min(running_min),
        }
    }

    fn close_bucket(&mut self) {
        let Some(point) = self.bucket_min else { return };
        if let Some(line) = self.line {
            if (point.1 as f64 - line.offset_ns(point.0)).abs() > self.options.step_threshold_ns as f64 {
                self.steps_detected += 1;
                self.minima.clear();
            }
        }
        if self.minima.len() == self.options.window_buckets {
            self.minima.pop_front();
        }
        self.minima.push_back(point);
        self.bucket_min = None;
        self.bucket_range = None;
        self.fit();
    }

    fn fit(&mut self) {
        let times: Vec<i64> = self.minima.iter().map(|&(t, _)| t).collect();
        let offsets: Vec<f64> = self.minima.iter().map(|&(_, o)| o as f64).collect();
        let reference = *times.last().expect("fit runs after a point was added");
        let options = self.options;
        if times.len() < options.min_buckets_for_drift || reference - times[0] < options.min_drift_span_ns {
            // The lowest of the last few minima: low enough to skip a stalled bucket, recent enough to
            // follow drift before a slope can be fitted.
            let recent = &offsets[offsets.len().saturating_sub(RECENT_MINIMA)..];
            self.line = Some(Line {
                reference_ns: reference,
                intercept_ns: recent.iter().copied().fold(f64::INFINITY, f64::min),
                slope: 0.0,
            });
            let middle = median(&offsets);
            let deviations: Vec<f64> = offsets.iter().map(|o| (o - middle).abs()).collect();
            self.residual_sigma_ns = MAD_TO_SIGMA * median(&deviations);
            return;
        }
        let x: Vec<f64> = times.iter().map(|&t| (t - reference) as f64).collect();
        let mut keep = vec![true; x.len()];
        let (mut slope, mut intercept, mut sigma) = (0.0, 0.0, 0.0);
        for _ in 0..2 {
            let kept_x: Vec<f64> = x.iter().zip(&keep).filter(|(_, &k)| k).map(|(v, _)| *v).collect();
            let kept_y: Vec<f64> = offsets.iter().zip(&keep).filter(|(_, &k)| k).map(|(v, _)| *v).collect();
            (slope, intercept) = line_fit(&kept_x, &kept_y);
            let residuals: Vec<f64> = offsets.iter().zip(&x).map(|(o, xi)| o - (intercept + slope * xi)).collect();
            let kept_residuals: Vec<f64> = residuals.iter().zip(&keep).filter(|(_, &k)| k).map(|(v, _)| *v).collect();
            let middle = median(&kept_residuals);
            let deviations: Vec<f64> = kept_residuals.iter().map(|r| (r - middle).abs()).collect();
            sigma = MAD_TO_SIGMA * median(&deviations);
            // Buckets in which every delivery was late (a stall) sit above the envelope: drop them.
            keep = residuals.iter().map(|&r| r <= 3.0 * sigma + 200_000.0).collect();
            if keep.iter().filter(|&&k| k).count() < options.min_buckets_for_drift / 2 {
                keep.iter_mut().for_each(|k| *k = true);
                break;
            }
        }
        let limit = options.max_drift_ppm * 1e-6;
        if slope.abs() > limit {
            slope = slope.clamp(-limit, limit);
            let shifted: Vec<f64> =
                offsets.iter().zip(&x).zip(&keep).filter(|(_, &k)| k).map(|((o, xi), _)| o - slope * xi).collect();
            intercept = median(&shifted);
        }
        self.line = Some(Line { reference_ns: reference, intercept_ns: intercept, slope });
        self.residual_sigma_ns = sigma;
    }
}
