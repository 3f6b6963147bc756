//! The recording CSV of docs/contracts.md (`imu/<device>.csv`, `shared_proto.imu.recording`), parsed from
//! text (the caller reads the file: this module does no I/O). Core Motion's units and sign, as recorded.
//!
//! Columns `timestamp` (s since boot), `received_utc_ns` (wall clock at receipt), `user_acceleration_x/_y/_z`
//! (g), `rotation_rate_x/_y/_z` (rad/s), optional `gravity_x/_y/_z` (g). Rows with the wrong number of
//! fields or an unparsable time are skipped and counted; unparsable sensor values become NaN (the pipeline
//! rejects and counts those samples). Plain comma-separated fields (no quoting), as the writer makes them.

use super::samples::CoreMotionSample;

const REQUIRED_COLUMNS: [&str; 8] = [
    "timestamp",
    "received_utc_ns",
    "user_acceleration_x",
    "user_acceleration_y",
    "user_acceleration_z",
    "rotation_rate_x",
    "rotation_rate_y",
    "rotation_rate_z",
];
const GRAVITY_COLUMNS: [&str; 3] = ["gravity_x", "gravity_y", "gravity_z"];

/// A recording as the phone delivered it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CoreMotionRecording {
    /// [N] samples, Core Motion's units and sign.
    pub samples: Vec<CoreMotionSample>,
    /// [N] wall clock when the app got each sample, UTC ns.
    pub received_utc_ns: Vec<i64>,
    /// [N] `gravity` in g, when the file has the columns.
    pub gravity_g: Option<Vec<[f64; 3]>>,
    /// Rows that could not be parsed (skipped).
    pub malformed_rows: usize,
}

/// A file that is not a recording CSV at all.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecordingFormatError(pub String);

impl std::fmt::Display for RecordingFormatError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for RecordingFormatError {}

fn parse_float(text: &str) -> f64 {
    text.trim().parse().unwrap_or(f64::NAN)
}

/// Parse a recording CSV's text.
pub fn parse_recording_csv(text: &str) -> Result<CoreMotionRecording, RecordingFormatError> {
    let mut lines = text.split('\n').map(|line| line.strip_suffix('\r').unwrap_or(line));
    let header: Vec<&str> = lines
        .next()
        .filter(|line| !line.is_empty())
        .ok_or_else(|| RecordingFormatError("the recording is empty".into()))?
        .split(',')
        .map(str::trim)
        .collect();
    let position = |name: &str| header.iter().position(|column| *column == name);
    let missing: Vec<&str> = REQUIRED_COLUMNS.iter().copied().filter(|name| position(name).is_none()).collect();
    if !missing.is_empty() {
        return Err(RecordingFormatError(format!("the recording lacks columns {missing:?}")));
    }
    let at = |name: &str| position(name).expect("checked above");
    let values: Vec<usize> = REQUIRED_COLUMNS[2..].iter().map(|name| at(name)).collect();
    let gravity: Option<Vec<usize>> = GRAVITY_COLUMNS.iter().map(|name| position(name)).collect();
    let (time_at, received_at) = (at("timestamp"), at("received_utc_ns"));
    let mut recording = CoreMotionRecording { gravity_g: gravity.as_ref().map(|_| Vec::new()), ..Default::default() };
    let mut rows: Vec<&str> = lines.collect();
    // The text's final newline ends the last row; it does not start an empty one.
    if rows.last() == Some(&"") {
        rows.pop();
    }
    for line in rows {
        let fields: Vec<&str> = line.split(',').collect();
        if fields.len() != header.len() {
            recording.malformed_rows += 1;
            continue;
        }
        let (Ok(time), Ok(receipt)) =
            (fields[time_at].trim().parse::<f64>(), fields[received_at].trim().parse::<i64>())
        else {
            recording.malformed_rows += 1;
            continue;
        };
        if !time.is_finite() {
            recording.malformed_rows += 1;
            continue;
        }
        let v: Vec<f64> = values.iter().map(|&i| parse_float(fields[i])).collect();
        recording.samples.push(CoreMotionSample {
            seconds_since_boot: time,
            user_acceleration_g: [v[0], v[1], v[2]],
            rotation_rate_radps: [v[3], v[4], v[5]],
        });
        recording.received_utc_ns.push(receipt);
        if let (Some(columns), Some(out)) = (&gravity, recording.gravity_g.as_mut()) {
            out.push([
                parse_float(fields[columns[0]]),
                parse_float(fields[columns[1]]),
                parse_float(fields[columns[2]]),
            ]);
        }
    }
    Ok(recording)
}
