//! Causal low-pass filtering of the uniform series (`shared_proto.imu.filters`): a second-order Butterworth
//! section (bilinear transform, cut-off pre-warped) run forward only, so a live phone and an offline replay
//! compute the same value from the same past, sample for sample.

use super::grid::{UniformImuSeries, SAMPLE_PERIOD_NS};

/// Hz: the default cut-off, measured on the real recordings (docs/phone_sdk.md, "Choosing the cut-off").
pub const DEFAULT_CUTOFF_HZ: f64 = 8.0;

/// Coefficients of `y[n] = b0 x[n] + b1 x[n-1] + b2 x[n-2] − a1 y[n-1] − a2 y[n-2]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Biquad {
    pub b0: f64,
    pub b1: f64,
    pub b2: f64,
    pub a1: f64,
    pub a2: f64,
}

/// A cut-off outside (0, Nyquist).
#[derive(Debug, Clone, PartialEq)]
pub struct CutoffError(pub String);

impl std::fmt::Display for CutoffError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for CutoffError {}

impl Biquad {
    /// Second-order Butterworth low-pass with unity gain at DC; `cutoff_hz` in (0, `sample_rate_hz` / 2).
    pub fn butterworth_low_pass(cutoff_hz: f64, sample_rate_hz: f64) -> Result<Biquad, CutoffError> {
        if !(0.0 < cutoff_hz && cutoff_hz < sample_rate_hz / 2.0) {
            return Err(CutoffError(format!("cut-off {cutoff_hz} Hz must lie in (0, {}) Hz", sample_rate_hz / 2.0)));
        }
        let k = (std::f64::consts::PI * cutoff_hz / sample_rate_hz).tan();
        let sqrt2 = 2.0_f64.sqrt();
        let norm = 1.0 / (1.0 + sqrt2 * k + k * k);
        let b0 = k * k * norm;
        Ok(Biquad { b0, b1: 2.0 * b0, b2: b0, a1: 2.0 * (k * k - 1.0) * norm, a2: (1.0 - sqrt2 * k + k * k) * norm })
    }
}

/// Streaming causal low-pass over the 6 channels (a_x, a_y, a_z, ω_x, ω_y, ω_z) of a series.
///
/// Gap points do not feed the filter and come out as the last filtered value; the first measured point after
/// a gap (or at the start) starts the filter in its steady state at that value, so no transient is invented.
#[derive(Debug, Clone)]
pub struct LowPassFilter {
    pub cutoff_hz: f64,
    pub coefficients: Biquad,
    // Transposed direct form II state (z0, z1) per channel.
    state: Option<([f64; 6], [f64; 6])>,
    held: [f64; 6],
}

impl LowPassFilter {
    /// A filter at `cutoff_hz` for a grid of `period_ns` (10 ms: 100 Hz).
    pub fn new(cutoff_hz: f64, period_ns: i64) -> Result<LowPassFilter, CutoffError> {
        Ok(LowPassFilter {
            cutoff_hz,
            coefficients: Biquad::butterworth_low_pass(cutoff_hz, 1e9 / period_ns as f64)?,
            state: None,
            held: [0.0; 6],
        })
    }

    /// Filter one chunk; state carries over to the next call.
    pub fn process(&mut self, series: &UniformImuSeries) -> UniformImuSeries {
        let Biquad { b0, b1, b2, a1, a2 } = self.coefficients;
        let mut acceleration = Vec::with_capacity(series.len());
        let mut rotation = Vec::with_capacity(series.len());
        for i in 0..series.len() {
            let output = if series.gap[i] {
                self.state = None;
                self.held
            } else {
                let (a, w) = (series.acceleration_mps2[i], series.rotation_rate_radps[i]);
                let x = [a[0], a[1], a[2], w[0], w[1], w[2]];
                // Steady state for a constant input equal to this sample (unity DC gain).
                let (z0, z1) = self.state.unwrap_or_else(|| (x.map(|v| v * (1.0 - b0)), x.map(|v| v * (b2 - a2))));
                let y: [f64; 6] = std::array::from_fn(|c| b0 * x[c] + z0[c]);
                self.state = Some((
                    std::array::from_fn(|c| b1 * x[c] - a1 * y[c] + z1[c]),
                    std::array::from_fn(|c| b2 * x[c] - a2 * y[c]),
                ));
                self.held = y;
                y
            };
            acceleration.push([output[0], output[1], output[2]]);
            rotation.push([output[3], output[4], output[5]]);
        }
        UniformImuSeries {
            start_utc_ns: series.start_utc_ns,
            period_ns: series.period_ns,
            acceleration_mps2: acceleration,
            rotation_rate_radps: rotation,
            gap: series.gap.clone(),
            clock_uncertainty_ns: series.clock_uncertainty_ns,
        }
    }
}

impl Default for LowPassFilter {
    fn default() -> LowPassFilter {
        LowPassFilter::new(DEFAULT_CUTOFF_HZ, SAMPLE_PERIOD_NS).expect("the default cut-off is valid")
    }
}
