//! Input checks (`shared_proto.imu.checks`): which raw samples are usable, which are rejected and why,
//! and unit mistakes. Rejections are per sample and counted by reason; a mistake that makes a whole
//! chunk meaningless (m/s² passed as g, an oversized chunk) is an error instead.

use std::collections::{BTreeMap, VecDeque};

use super::samples::{RawSample, STANDARD_GRAVITY_MPS2};
use super::stats::{median, norm3};

/// m/s²: phone accelerometers saturate at ±8 g or ±16 g; beyond 16 g is not a measurement.
pub const MAX_ACCELERATION_MPS2: f64 = 16.0 * STANDARD_GRAVITY_MPS2;
/// rad/s: phone gyroscopes saturate at ±2000 °/s (34.9 rad/s).
pub const MAX_ROTATION_RATE_RADPS: f64 = 35.0;
/// Largest chunk accepted in one call (1000 s at 100 Hz).
pub const MAX_CHUNK_SAMPLES: usize = 100_000;
/// UTC ns of 2000-01-01: a wall clock before it is unset or garbage.
pub const EARLIEST_UTC_NS: i64 = 946_684_800_000_000_000;
const UNITS_WINDOW_SAMPLES: usize = 200;
const UNITS_CHECK_SAMPLES: usize = 20;
/// g: a hand-held phone's user acceleration has a median magnitude of 0.03-0.4 g; over 2 g means m/s² passed as g.
const UNITS_MEDIAN_LIMIT_G: f64 = 2.0;

/// Rejected samples by reason (`non_finite`, `impossible_magnitude`, `bad_receipt_time`, `duplicate_time`,
/// `time_backwards`, and the grid's `duplicate`, `out_of_order`, `grid_restart`).
pub type Rejections = BTreeMap<&'static str, u64>;

/// Add `count` to `reason` (nothing for 0, as Python's Counter shows no zero entries).
pub fn count(rejections: &mut Rejections, reason: &'static str, count: u64) {
    if count > 0 {
        *rejections.entry(reason).or_insert(0) += count;
    }
}

/// Input that makes a whole chunk unusable.
#[derive(Debug, Clone, PartialEq)]
pub enum InputError {
    /// Values look like m/s² (or gravity included) passed as g.
    LikelyUnits(String),
    /// Lengths disagree, or the chunk is over [`MAX_CHUNK_SAMPLES`].
    Chunk(String),
    /// No boot-to-UTC mapping is available (no receipt times and no known boot time).
    Clock(String),
}

impl std::fmt::Display for InputError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            InputError::LikelyUnits(text) | InputError::Chunk(text) | InputError::Clock(text) => f.write_str(text),
        }
    }
}

impl std::error::Error for InputError {}

/// Streaming per-sample checks; remembers the last accepted sensor time across chunks.
#[derive(Debug, Default, Clone)]
pub struct SampleChecker {
    pub rejections: Rejections,
    last_since_boot_ns: Option<i64>,
    recent_magnitude_g: VecDeque<f64>,
    unchecked_g: Vec<f64>,
    unchecked_gravity_g: Vec<f64>,
}

impl SampleChecker {
    pub fn new() -> SampleChecker {
        SampleChecker::default()
    }

    /// `Err(LikelyUnits)` when g-valued Core Motion inputs look like m/s². Judged once at least 20 new samples
    /// have come in, over the last 200, so a phone pushing one sample at a time pays for it a few times a second.
    ///
    /// `user_acceleration_g`: [N] of [x, y, z] in g; `gravity_g`: optional [N] of [x, y, z] in g.
    pub fn check_core_motion_units(
        &mut self,
        user_acceleration_g: &[[f64; 3]],
        gravity_g: Option<&[[f64; 3]]>,
    ) -> Result<(), InputError> {
        self.unchecked_g.extend(user_acceleration_g.iter().map(norm3).filter(|m| m.is_finite()));
        if let Some(gravity) = gravity_g {
            self.unchecked_gravity_g.extend(gravity.iter().map(norm3).filter(|m| m.is_finite()));
        }
        if self.unchecked_g.len() < UNITS_CHECK_SAMPLES && self.unchecked_gravity_g.len() < UNITS_CHECK_SAMPLES {
            return Ok(());
        }
        let gravity = std::mem::take(&mut self.unchecked_gravity_g);
        if !gravity.is_empty() && median(&gravity) > 2.0 {
            self.unchecked_g.clear();
            return Err(InputError::LikelyUnits(format!(
                "gravity has magnitude {:.2}: Core Motion gravity is in g (≈1), not m/s²",
                median(&gravity)
            )));
        }
        let fresh = std::mem::take(&mut self.unchecked_g);
        let recent: Vec<f64> = self.recent_magnitude_g.iter().chain(&fresh).copied().collect();
        let recent = &recent[recent.len().saturating_sub(UNITS_WINDOW_SAMPLES)..];
        if recent.is_empty() {
            return Ok(());
        }
        let middle = median(recent);
        if middle > UNITS_MEDIAN_LIMIT_G {
            return Err(InputError::LikelyUnits(format!(
                "user acceleration has a median magnitude of {middle:.1} g over the last {} samples: \
                 that is m/s² (or gravity included) passed as g",
                recent.len()
            )));
        }
        for magnitude in fresh {
            if self.recent_magnitude_g.len() == UNITS_WINDOW_SAMPLES {
                self.recent_magnitude_g.pop_front();
            }
            self.recent_magnitude_g.push_back(magnitude);
        }
        Ok(())
    }

    /// The indexes of `samples` that pass every check, in order; the others are counted.
    ///
    /// `received_utc_ns`: the wall clock at delivery of each sample (same length), if the source has one.
    pub fn accept(&mut self, samples: &[RawSample], received_utc_ns: Option<&[i64]>) -> Vec<usize> {
        let mut accepted = Vec::with_capacity(samples.len());
        let mut latest = self.last_since_boot_ns.unwrap_or(i64::MIN);
        for (i, sample) in samples.iter().enumerate() {
            let (a, w) = (&sample.acceleration_mps2, &sample.rotation_rate_radps);
            if !(a.iter().all(|v| v.is_finite()) && w.iter().all(|v| v.is_finite())) {
                count(&mut self.rejections, "non_finite", 1);
                continue;
            }
            if !(a.iter().all(|v| v.abs() <= MAX_ACCELERATION_MPS2)
                && w.iter().all(|v| v.abs() <= MAX_ROTATION_RATE_RADPS))
            {
                count(&mut self.rejections, "impossible_magnitude", 1);
                continue;
            }
            if received_utc_ns.is_some_and(|received| received[i] < EARLIEST_UTC_NS) {
                count(&mut self.rejections, "bad_receipt_time", 1);
                continue;
            }
            // Sensor time must increase: compared with the latest accepted sample before it.
            if sample.since_boot_ns > latest {
                latest = sample.since_boot_ns;
                accepted.push(i);
            } else if sample.since_boot_ns == latest {
                count(&mut self.rejections, "duplicate_time", 1);
            } else {
                count(&mut self.rejections, "time_backwards", 1);
            }
        }
        if !accepted.is_empty() {
            self.last_since_boot_ns = Some(latest);
        }
        accepted
    }
}
