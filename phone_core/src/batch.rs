//! The one ImuBatch codec (`shared_proto.batch`): values as integer counts of a fixed scale, interleaved
//! per sample (x0, y0, z0, x1, ...), delta-coded along time per axis, sent as zig-zag varints (`sint32`);
//! and the [`Batcher`] that cuts the grid stream into batches aligned on the grant's sequence numbers.

use crate::fields::Fields;
use crate::imu::grid::{ceil_div, concatenate, UniformImuSeries};
use crate::proto::ImuBatch;

/// m/s² per count, as the proto's float32 carries it (the encoder uses exactly what the decoder reads):
/// ±65.5 m/s² in int16, quantisation noise 0.6 mm/s² rms.
pub const ACCELERATION_SCALE_MPS2: f32 = 0.002;
/// rad/s per count: ±32.8 rad/s in int16.
pub const ROTATION_RATE_SCALE_RADPS: f32 = 0.001;
/// Samples per batch: 400 ms at 100 Hz (docs/protocol.md), `shared_proto.batch.BATCH_SAMPLES`; the interop test
/// (`tests/phone_core/test_interop.py`) holds the two equal.
pub const BATCH_SAMPLES: usize = 40;
/// A decoder refuses batches claiming more samples.
pub const MAX_BATCH_SAMPLES: u32 = 1000;

/// Bytes or an ImuBatch that do not decode into a valid batch.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BatchDecodeError(pub String);

impl std::fmt::Display for BatchDecodeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for BatchDecodeError {}

/// docs/protocol.md: `first_sample_utc_ns // period − not_before_utc_ns // period` (floor divisions).
pub fn sequence_of(first_sample_utc_ns: i64, not_before_utc_ns: i64, period_ns: i64) -> i64 {
    first_sample_utc_ns.div_euclid(period_ns) - not_before_utc_ns.div_euclid(period_ns)
}

/// Delta-coded interleaved counts of [N] x [x, y, z] values; also how many counts saturated int16.
fn delta_counts(values: &[[f64; 3]], scale: f32, gap: &[bool]) -> (Vec<i32>, u64) {
    let scale = f64::from(scale);
    let mut saturated = 0;
    let mut counts: Vec<[i64; 3]> = values
        .iter()
        .map(|row| {
            row.map(|v| {
                let count = (v / scale).round_ties_even();
                if count.abs() > 32767.0 {
                    saturated += 1;
                }
                count.clamp(-32768.0, 32767.0) as i64
            })
        })
        .collect();
    // Gap samples repeat the previous sample's counts (the proto says so): their delta is zero.
    for i in 0..counts.len() {
        if gap[i] {
            counts[i] = if i > 0 { counts[i - 1] } else { [0; 3] };
        }
    }
    let mut deltas = Vec::with_capacity(3 * counts.len());
    let mut previous = [0i64; 3];
    for row in &counts {
        deltas.extend(row.iter().zip(&previous).map(|(count, before)| (count - before) as i32));
        previous = *row;
    }
    (deltas, saturated)
}

/// Bit i (little-endian within each byte) set: sample i is a gap. Empty when there is none.
fn gap_mask(gap: &[bool]) -> Vec<u8> {
    if !gap.contains(&true) {
        return Vec::new();
    }
    let mut mask = vec![0u8; gap.len().div_ceil(8)];
    for (i, _) in gap.iter().enumerate().filter(|(_, &g)| g) {
        mask[i / 8] |= 1 << (i % 8);
    }
    mask
}

/// One ImuBatch of every sample of a non-empty `series`, carrying only `fields`; also the number of counts
/// that saturated int16 (clipped). A field not in `fields` is never computed into the message.
pub fn encode_batch(series: &UniformImuSeries, sequence: u64, fields: Fields) -> (ImuBatch, u64) {
    assert!(!series.is_empty(), "an ImuBatch holds at least one sample");
    let mut batch = ImuBatch {
        sequence,
        first_sample_utc_ns: series.start_utc_ns,
        sample_period_ns: series.period_ns,
        sample_count: series.len() as u32,
        fields: fields.to_wire(),
        gap_mask: gap_mask(&series.gap),
        clock_uncertainty_ns: series.clock_uncertainty_ns,
        ..ImuBatch::default()
    };
    let mut saturated = 0;
    if fields.acceleration {
        batch.acceleration_scale = ACCELERATION_SCALE_MPS2;
        let (deltas, clipped) = delta_counts(&series.acceleration_mps2, ACCELERATION_SCALE_MPS2, &series.gap);
        batch.acceleration_delta_counts = deltas;
        saturated += clipped;
    }
    if fields.rotation_rate {
        batch.rotation_rate_scale = ROTATION_RATE_SCALE_RADPS;
        let (deltas, clipped) = delta_counts(&series.rotation_rate_radps, ROTATION_RATE_SCALE_RADPS, &series.gap);
        batch.rotation_rate_delta_counts = deltas;
        saturated += clipped;
    }
    (batch, saturated)
}

/// One decoded ImuBatch.
#[derive(Clone, Debug, PartialEq)]
pub struct DecodedBatch {
    /// Grid index of the first sample counted from the grant's not-before point.
    pub sequence: u64,
    /// UTC ns of the first sample.
    pub start_utc_ns: i64,
    /// Sample period, ns.
    pub period_ns: i64,
    /// [N] of [x, y, z] in m/s², or None when the field is absent.
    pub acceleration_mps2: Option<Vec<[f64; 3]>>,
    /// [N] of [x, y, z] in rad/s, or None when the field is absent.
    pub rotation_rate_radps: Option<Vec<[f64; 3]>>,
    /// [N], true where the sample is a gap (values unusable).
    pub gap: Vec<bool>,
    /// One-sigma uncertainty of the phone's UTC estimate, ns.
    pub clock_uncertainty_ns: i64,
}

fn values(deltas: &[i32], count: usize, scale: f32, name: &str) -> Result<Vec<[f64; 3]>, BatchDecodeError> {
    if deltas.len() != 3 * count {
        return Err(BatchDecodeError(format!("{name}: {} counts for {count} samples", deltas.len())));
    }
    if !(scale.is_finite() && scale > 0.0) {
        return Err(BatchDecodeError(format!("{name}: scale {scale} is not a positive number")));
    }
    let mut running = [0i64; 3];
    Ok(deltas
        .chunks_exact(3)
        .map(|delta| {
            std::array::from_fn(|axis| {
                running[axis] += i64::from(delta[axis]);
                running[axis] as f64 * f64::from(scale)
            })
        })
        .collect())
}

/// Decode a parsed ImuBatch, checking what the Python decoder checks.
pub fn decode_batch(batch: &ImuBatch) -> Result<DecodedBatch, BatchDecodeError> {
    let count = batch.sample_count;
    if !(1..=MAX_BATCH_SAMPLES).contains(&count) {
        return Err(BatchDecodeError(format!("sample_count {count} outside 1..{MAX_BATCH_SAMPLES}")));
    }
    let count = count as usize;
    if batch.sample_period_ns <= 0 {
        return Err(BatchDecodeError(format!("sample_period_ns {} is not positive", batch.sample_period_ns)));
    }
    let fields = Fields::from_wire(&batch.fields)
        .map_err(|_| BatchDecodeError(format!("fields {:?} are not a set of known fields", batch.fields)))?;
    if fields.acceleration == batch.acceleration_delta_counts.is_empty()
        || fields.rotation_rate == batch.rotation_rate_delta_counts.is_empty()
    {
        return Err(BatchDecodeError("the counts present disagree with the fields listed".into()));
    }
    if batch.gap_mask.len() > count.div_ceil(8) {
        return Err(BatchDecodeError("gap_mask is longer than the batch".into()));
    }
    let gap = (0..count).map(|i| batch.gap_mask.get(i / 8).is_some_and(|byte| byte >> (i % 8) & 1 == 1)).collect();
    let acceleration = fields
        .acceleration
        .then(|| values(&batch.acceleration_delta_counts, count, batch.acceleration_scale, "acceleration"))
        .transpose()?;
    let rotation = fields
        .rotation_rate
        .then(|| values(&batch.rotation_rate_delta_counts, count, batch.rotation_rate_scale, "rotation rate"))
        .transpose()?;
    Ok(DecodedBatch {
        sequence: batch.sequence,
        start_utc_ns: batch.first_sample_utc_ns,
        period_ns: batch.sample_period_ns,
        acceleration_mps2: acceleration,
        rotation_rate_radps: rotation,
        gap,
        clock_uncertainty_ns: batch.clock_uncertainty_ns,
    })
}

/// Cuts a stream of grid series into batches aligned on the grant's sequence numbers.
///
/// Boundaries fall where `sequence % batch_samples == 0`, so batches of one grant line up across app
/// restarts. A batch goes out when full, or early when the grid jumps. Samples before the grant's not-before
/// instant or after its not-after instant are never batched (counted).
#[derive(Debug, Clone)]
pub struct Batcher {
    /// UTC ns: the grant's validity.
    pub not_before_utc_ns: i64,
    pub not_after_utc_ns: Option<i64>,
    pub fields: Fields,
    pub batch_samples: usize,
    /// Grid samples before the grant's start, not sent.
    pub early_samples: u64,
    /// Grid samples after the grant's end, not sent.
    pub expired_samples: u64,
    /// Counts clipped to int16.
    pub saturated_counts: u64,
    pending: Vec<UniformImuSeries>,
    next_start: Option<(i64, i64)>,
}

impl Batcher {
    /// A batcher for a grant valid from `not_before_utc_ns` (to `not_after_utc_ns`), `batch_samples` ≥ 1.
    pub fn new(not_before_utc_ns: i64, fields: Fields, batch_samples: usize, not_after_utc_ns: Option<i64>) -> Batcher {
        assert!(batch_samples >= 1, "batch_samples must be at least 1");
        Batcher {
            not_before_utc_ns,
            not_after_utc_ns,
            fields,
            batch_samples,
            early_samples: 0,
            expired_samples: 0,
            saturated_counts: 0,
            pending: Vec::new(),
            next_start: None,
        }
    }

    /// Add grid samples; returns the batches they complete.
    pub fn push(&mut self, series: &UniformImuSeries) -> Vec<ImuBatch> {
        let period = series.period_ns;
        let first_allowed = ceil_div(self.not_before_utc_ns, period) * period;
        if series.end_utc_ns() <= first_allowed {
            self.early_samples += series.len() as u64;
            return Vec::new();
        }
        let mut series = series.clone();
        if series.start_utc_ns < first_allowed {
            let early = ((first_allowed - series.start_utc_ns) / period) as usize;
            self.early_samples += early as u64;
            series = series.slice(early, series.len());
        }
        if let Some(not_after) = self.not_after_utc_ns {
            if series.utc_ns_at(series.len() - 1) > not_after {
                let allowed = ((not_after - series.start_utc_ns).div_euclid(period) + 1).max(0) as usize;
                self.expired_samples += (series.len() - allowed) as u64;
                series = series.slice(0, allowed);
                if series.is_empty() {
                    return Vec::new();
                }
            }
        }
        let mut out = Vec::new();
        if self.pending.last().is_some_and(|last| last.end_utc_ns() != series.start_utc_ns) {
            out.extend(self.flush());
        }
        self.pending.push(series);
        let run = concatenate(&self.pending).remove(0);
        let sequence = sequence_of(run.start_utc_ns, self.not_before_utc_ns, run.period_ns);
        let size = self.batch_samples as i64;
        let mut offset = 0;
        loop {
            let end = offset + (size - (sequence + offset as i64).rem_euclid(size)) as usize;
            if end > run.len() {
                break;
            }
            out.push(self.encode(&run.slice(offset, end)));
            offset = end;
        }
        self.pending = if offset < run.len() { vec![run.slice(offset, run.len())] } else { Vec::new() };
        self.next_start = Some((run.end_utc_ns(), run.period_ns));
        out
    }

    /// UTC ns of the grid sample that will complete the batch being filled (None: nothing pending). A live
    /// sender runs the pipeline only once an input sample reaches this instant.
    pub fn next_completion_utc_ns(&self) -> Option<i64> {
        let (start, period) = match self.pending.first() {
            Some(first) => (first.start_utc_ns, first.period_ns),
            None => self.next_start?,
        };
        let size = self.batch_samples as i64;
        let sequence = sequence_of(start, self.not_before_utc_ns, period);
        let last_sequence = (sequence.div_euclid(size) + 1) * size - 1;
        Some((self.not_before_utc_ns.div_euclid(period) + last_sequence) * period)
    }

    /// Emit the partial batch now (end of stream, or a jump in the grid).
    pub fn flush(&mut self) -> Vec<ImuBatch> {
        let runs = concatenate(&std::mem::take(&mut self.pending));
        runs.iter().map(|run| self.encode(run)).collect()
    }

    fn encode(&mut self, series: &UniformImuSeries) -> ImuBatch {
        let sequence = sequence_of(series.start_utc_ns, self.not_before_utc_ns, series.period_ns);
        let (batch, saturated) = encode_batch(series, sequence as u64, self.fields);
        self.saturated_counts += saturated;
        batch
    }
}
