//! The one IMU pipeline (`shared_proto.imu.pipeline`): raw phone samples to what a live phone sends
//! (uniform 100 Hz UTC grid, low-passed, gaps marked).
//!
//! raw samples -> units and sign -> checks -> boot clock to UTC -> 100 Hz UTC grid -> low-pass.

use super::checks::{InputError, Rejections, SampleChecker, MAX_CHUNK_SAMPLES};
use super::clock::{BootClockEstimator, ClockOptions};
use super::filter::{CutoffError, LowPassFilter, DEFAULT_CUTOFF_HZ};
use super::grid::{concatenate, GridOptions, GridResampler, UniformImuSeries};
use super::samples::{AndroidSample, CoreMotionSample, ImuSample, RawSample};

/// Settings of [`ImuPipeline`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PipelineOptions {
    /// Hz, the low-pass cut-off.
    pub cutoff_hz: f64,
    pub grid: GridOptions,
    /// Boot-to-UTC estimator settings (used when samples come with a receipt time).
    pub clock: ClockOptions,
    /// UTC ns of boot, for sources without a wall clock (replays of files without receipt times);
    /// ignored for samples that carry receipt times.
    pub boot_utc_ns: Option<i64>,
}

impl Default for PipelineOptions {
    fn default() -> PipelineOptions {
        PipelineOptions {
            cutoff_hz: DEFAULT_CUTOFF_HZ,
            grid: GridOptions::default(),
            clock: ClockOptions::default(),
            boot_utc_ns: None,
        }
    }
}

/// Streaming: push raw chunks, get the grid samples they complete (filtered, gaps marked).
#[derive(Debug, Clone)]
pub struct ImuPipeline {
    pub options: PipelineOptions,
    pub checker: SampleChecker,
    pub clock: BootClockEstimator,
    pub resampler: GridResampler,
    pub low_pass: LowPassFilter,
}

impl ImuPipeline {
    pub fn new(options: PipelineOptions) -> Result<ImuPipeline, CutoffError> {
        Ok(ImuPipeline {
            options,
            checker: SampleChecker::new(),
            clock: BootClockEstimator::new(options.clock),
            resampler: GridResampler::new(options.grid),
            low_pass: LowPassFilter::new(options.cutoff_hz, options.grid.period_ns)?,
        })
    }

    /// Samples rejected so far, by reason (checks and resampling together).
    pub fn rejections(&self) -> Rejections {
        let mut all = self.checker.rejections.clone();
        for (reason, count) in &self.resampler.rejections {
            *all.entry(reason).or_insert(0) += count;
        }
        all
    }

    /// One-sigma uncertainty of the boot-to-UTC mapping now, ns (0 with a fixed boot time).
    pub fn clock_uncertainty_ns(&self) -> i64 {
        if self.clock.ready() {
            self.clock.uncertainty_ns()
        } else {
            0
        }
    }

    /// Push CMDeviceMotion-like samples (one or many).
    ///
    /// `received_utc_ns`: [N] wall clock when the app received each sample, or None to use
    /// `options.boot_utc_ns`; `gravity_g`: optional [N] of `gravity` in g, used only to catch unit mistakes.
    pub fn push_core_motion(
        &mut self,
        samples: &[CoreMotionSample],
        received_utc_ns: Option<&[i64]>,
        gravity_g: Option<&[[f64; 3]]>,
    ) -> Result<Vec<UniformImuSeries>, InputError> {
        let user: Vec<[f64; 3]> = samples.iter().map(|s| s.user_acceleration_g).collect();
        self.checker.check_core_motion_units(&user, gravity_g)?;
        let raw: Vec<RawSample> = samples.iter().map(CoreMotionSample::to_raw).collect();
        self.push_raw(&raw, received_utc_ns)
    }

    /// Push Android-style samples (linear acceleration m/s², gyroscope rad/s, ns since boot).
    pub fn push_android(
        &mut self,
        samples: &[AndroidSample],
        received_utc_ns: Option<&[i64]>,
    ) -> Result<Vec<UniformImuSeries>, InputError> {
        let raw: Vec<RawSample> = samples.iter().map(AndroidSample::to_raw).collect();
        self.push_raw(&raw, received_utc_ns)
    }

    /// Push samples already in SI units and physical sign.
    pub fn push_raw(
        &mut self,
        samples: &[RawSample],
        received_utc_ns: Option<&[i64]>,
    ) -> Result<Vec<UniformImuSeries>, InputError> {
        if samples.len() > MAX_CHUNK_SAMPLES {
            return Err(InputError::Chunk(format!(
                "chunk of {} samples exceeds {MAX_CHUNK_SAMPLES}: split it",
                samples.len()
            )));
        }
        if received_utc_ns.is_some_and(|received| received.len() != samples.len()) {
            return Err(InputError::Chunk("one receipt time per sample is required".into()));
        }
        if received_utc_ns.is_none() && self.options.boot_utc_ns.is_none() {
            return Err(InputError::Clock(
                "samples carry no receipt time and PipelineOptions.boot_utc_ns is not set".into(),
            ));
        }
        let accepted = self.checker.accept(samples, received_utc_ns);
        if accepted.is_empty() {
            return Ok(Vec::new());
        }
        let since_boot: Vec<i64> = accepted.iter().map(|&i| samples[i].since_boot_ns).collect();
        let utc_ns = match (received_utc_ns, self.options.boot_utc_ns) {
            (Some(received), _) => {
                let received: Vec<i64> = accepted.iter().map(|&i| received[i]).collect();
                self.clock.update(&since_boot, &received)
            }
            (None, Some(boot_utc_ns)) => since_boot.iter().map(|t| t + boot_utc_ns).collect(),
            (None, None) => unreachable!("checked above"),
        };
        let stamped: Vec<ImuSample> = accepted
            .iter()
            .zip(utc_ns)
            .map(|(&i, utc_ns)| ImuSample {
                utc_ns,
                acceleration_mps2: samples[i].acceleration_mps2,
                rotation_rate_radps: samples[i].rotation_rate_radps,
            })
            .collect();
        let uncertainty = self.clock_uncertainty_ns();
        let runs = self.resampler.push(&stamped, uncertainty);
        Ok(runs.iter().map(|run| self.low_pass.process(run)).collect())
    }
}

/// One series from consecutive runs: the time between runs (after a restart) becomes gap points holding the
/// previous run's last values. Panics if runs overlap in time (a pipeline never makes such runs).
pub fn join_runs(runs: &[UniformImuSeries], period_ns: i64) -> UniformImuSeries {
    let runs = concatenate(runs);
    let Some(first) = runs.first() else { return UniformImuSeries::empty(0, period_ns) };
    let mut joined = first.clone();
    for run in &runs[1..] {
        assert!(run.start_utc_ns >= joined.end_utc_ns(), "runs overlap in time; they cannot form one series");
        let missing = ((run.start_utc_ns - joined.end_utc_ns()) / run.period_ns) as usize;
        let (a, w) = (
            *joined.acceleration_mps2.last().expect("not empty"),
            *joined.rotation_rate_radps.last().expect("not empty"),
        );
        joined.acceleration_mps2.extend(std::iter::repeat(a).take(missing));
        joined.rotation_rate_radps.extend(std::iter::repeat(w).take(missing));
        joined.gap.extend(std::iter::repeat(true).take(missing));
        joined.acceleration_mps2.extend_from_slice(&run.acceleration_mps2);
        joined.rotation_rate_radps.extend_from_slice(&run.rotation_rate_radps);
        joined.gap.extend_from_slice(&run.gap);
        joined.clock_uncertainty_ns = run.clock_uncertainty_ns;
    }
    joined
}

/// Samples a recording is fed in per call, as `shared_proto.imu.pipeline` feeds it (the result does not
/// depend on it much, but the clock estimator's per-call segments do: keeping it equal keeps parity exact).
pub const OFFLINE_CHUNK_SAMPLES: usize = 1000;

/// A whole recording through an [`ImuPipeline`], joined into one series: exactly what a live phone would
/// send from it (`shared_proto.imu.pipeline.process_csv`). Also returns the pipeline (for its rejections).
pub fn process_recording(
    recording: &super::recording::CoreMotionRecording,
    options: PipelineOptions,
) -> Result<(UniformImuSeries, ImuPipeline), InputError> {
    let mut pipeline = ImuPipeline::new(options).map_err(|error| InputError::Chunk(error.0))?;
    let mut runs = Vec::new();
    for start in (0..recording.samples.len()).step_by(OFFLINE_CHUNK_SAMPLES) {
        let end = (start + OFFLINE_CHUNK_SAMPLES).min(recording.samples.len());
        let gravity = recording.gravity_g.as_ref().map(|gravity| &gravity[start..end]);
        runs.extend(pipeline.push_core_motion(
            &recording.samples[start..end],
            Some(&recording.received_utc_ns[start..end]),
            gravity,
        )?);
    }
    Ok((join_runs(&runs, options.grid.period_ns), pipeline))
}
