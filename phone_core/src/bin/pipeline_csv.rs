//! `pipeline_csv RECORDING.csv [--cutoff-hz HZ] [--out FILE]`: a recording CSV (docs/contracts.md) through the
//! phone core's IMU pipeline, written as CSV `utc_ns,gap,acceleration_x_mps2,..,rotation_rate_z_radps` (one row
//! per 100 Hz grid point; floats in Rust's shortest round-trip form, so a reader gets the exact f64 back).
//! The rejections go to stderr as one JSON line.

use std::io::Write;
use std::process::ExitCode;

use rendezvous_phone_core::imu::pipeline::{process_recording, PipelineOptions};
use rendezvous_phone_core::imu::recording::parse_recording_csv;

fn run(args: &[String]) -> Result<(), String> {
    let mut input = None;
    let mut output = None;
    let mut options = PipelineOptions::default();
    let mut rest = args.iter();
    while let Some(arg) = rest.next() {
        match arg.as_str() {
            "--cutoff-hz" => {
                let value = rest.next().ok_or("--cutoff-hz needs a value")?;
                options.cutoff_hz = value.parse().map_err(|_| format!("--cutoff-hz {value:?} is not a number"))?;
            }
            "--out" => output = Some(rest.next().ok_or("--out needs a file")?.clone()),
            flag if flag.starts_with("--") => return Err(format!("unknown option {flag}")),
            path => input = Some(path.to_owned()),
        }
    }
    let input = input.ok_or("usage: pipeline_csv RECORDING.csv [--cutoff-hz HZ] [--out FILE]")?;
    let text = std::fs::read_to_string(&input).map_err(|error| format!("cannot read {input}: {error}"))?;
    let recording = parse_recording_csv(&text).map_err(|error| format!("{input}: {error}"))?;
    let (series, pipeline) = process_recording(&recording, options).map_err(|error| format!("{input}: {error}"))?;
    let mut out = String::with_capacity(series.len() * 120);
    out.push_str("utc_ns,gap,acceleration_x_mps2,acceleration_y_mps2,acceleration_z_mps2,rotation_rate_x_radps,rotation_rate_y_radps,rotation_rate_z_radps\n");
    for i in 0..series.len() {
        let (a, w) = (series.acceleration_mps2[i], series.rotation_rate_radps[i]);
        out.push_str(&format!(
            "{},{},{},{},{},{},{},{}\n",
            series.utc_ns_at(i),
            u8::from(series.gap[i]),
            a[0],
            a[1],
            a[2],
            w[0],
            w[1],
            w[2]
        ));
    }
    match output {
        Some(path) => std::fs::write(&path, out).map_err(|error| format!("cannot write {path}: {error}"))?,
        None => std::io::stdout().lock().write_all(out.as_bytes()).map_err(|error| error.to_string())?,
    }
    let rejections: Vec<String> =
        pipeline.rejections().iter().map(|(reason, count)| format!("\"{reason}\": {count}")).collect();
    eprintln!(
        "{{\"samples\": {}, \"malformed_rows\": {}, \"rejections\": {{{}}}}}",
        recording.samples.len(),
        recording.malformed_rows,
        rejections.join(", ")
    );
    Ok(())
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("pipeline_csv: error: {error}");
            ExitCode::from(2)
        }
    }
}
