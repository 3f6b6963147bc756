//! Motion sufficiency and the still-phone rule (`shared_proto.imu.motion`, `phone_sdk.motion`): is the phone
//! moving enough for its motion to be matched? Two thresholds on the std of |acceleration| over a window.

use std::collections::VecDeque;

use super::grid::UniformImuSeries;
use super::stats::{norm3, std};

/// m/s²: below this std of |a| a window is insufficient motion (never a match).
pub const LOW_MOTION_STD_MPS2: f64 = 0.02;
/// m/s²: below this std of |a| a phone is still: the vehicle never says "match" from it among several
/// people, and the phone asks its rider to move the phone.
pub const STILL_PHONE_STD_MPS2: f64 = 0.1;
/// Measured grid points the phone's motion hint judges: 5 s at 100 Hz.
pub const MOTION_WINDOW_SAMPLES: usize = 500;

/// Std of |a| over a window of [x, y, z] accelerations in m/s² (non-finite rows ignored); 0 for none.
pub fn acceleration_magnitude_std(acceleration_mps2: &[[f64; 3]]) -> f64 {
    let magnitudes: Vec<f64> = acceleration_mps2.iter().map(norm3).filter(|m| m.is_finite()).collect();
    std(&magnitudes)
}

/// The still-phone rule on a window's |a| std (m/s²): still when under the threshold.
pub fn is_still_phone(acceleration_std_mps2: f64, threshold_mps2: f64) -> bool {
    acceleration_std_mps2 < threshold_mps2
}

/// Whether a window's |a| std (m/s²) is enough motion to be matched at all.
pub fn is_sufficient_motion(acceleration_std_mps2: f64, threshold_mps2: f64) -> bool {
    acceleration_std_mps2 >= threshold_mps2
}

/// What the app hears: whether the last window moved enough, and by how much.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotionStatus {
    /// False: ask the rider to move the phone (the still-phone rule holds).
    pub sufficient: bool,
    /// Std of |a| over the window, m/s².
    pub acceleration_std_mps2: f64,
    /// UTC ns of the window's last sample.
    pub window_end_utc_ns: i64,
}

/// Streams grid series and reports when the recent window's sufficiency changes. The window is the last
/// `window_samples` measured (non-gap) points; nothing is said until it is full; the std is computed at most
/// once per `every_samples` points.
#[derive(Debug, Clone)]
pub struct MotionMonitor {
    pub threshold_mps2: f64,
    window_samples: usize,
    every_samples: usize,
    magnitudes: VecDeque<f64>,
    since_check: usize,
    /// The last status computed.
    pub status: Option<MotionStatus>,
}

impl Default for MotionMonitor {
    fn default() -> MotionMonitor {
        MotionMonitor::new(STILL_PHONE_STD_MPS2, MOTION_WINDOW_SAMPLES, 10)
    }
}

impl MotionMonitor {
    pub fn new(threshold_mps2: f64, window_samples: usize, every_samples: usize) -> MotionMonitor {
        MotionMonitor {
            threshold_mps2,
            window_samples,
            every_samples,
            magnitudes: VecDeque::with_capacity(window_samples),
            since_check: 0,
            status: None,
        }
    }

    /// Add grid samples; returns the new status when sufficiency changed (or was first judged), else None.
    pub fn push(&mut self, series: &UniformImuSeries) -> Option<MotionStatus> {
        for (a, _) in series.acceleration_mps2.iter().zip(&series.gap).filter(|(_, &gap)| !gap) {
            if self.magnitudes.len() == self.window_samples {
                self.magnitudes.pop_front();
            }
            self.magnitudes.push_back(norm3(a));
            self.since_check += 1;
        }
        if self.magnitudes.len() < self.window_samples || self.since_check < self.every_samples || series.is_empty() {
            return None;
        }
        self.since_check = 0;
        let spread = std(self.magnitudes.make_contiguous());
        let status = MotionStatus {
            sufficient: !is_still_phone(spread, self.threshold_mps2),
            acceleration_std_mps2: spread,
            window_end_utc_ns: series.utc_ns_at(series.len() - 1),
        };
        let changed = self.status.map_or(true, |old| old.sufficient != status.sufficient);
        self.status = Some(status);
        changed.then_some(status)
    }
}
