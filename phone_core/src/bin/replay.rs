//! `replay RECORDING.csv --ride RIDE --vehicle-key rdzv-vehicle-v1:... --ride-key FILE --ticket rdzv-ticket-v1:...
//! [--speed X] [--connect EP]... [--listen EP]... [--mode peer|client] [--fields a,b] [--validity-minutes M]
//! [--cutoff-hz HZ] [--wait-for-vehicle S] [--linger S]`
//!
//! `python -m phone_sdk replay` with the Rust phone core: signs a grant, streams a recording CSV paced in real
//! time (or `--speed` times faster) as sealed batches over Zenoh, serves grant, history and clock, and prints
//! one JSON line per event on stdout: `grant` at the start, `match` for each verified result, `show` for each
//! gesture prompt, `done` at the
//! end (with `shift_ns`: the recording's receipt times were moved to now by that whole number of grid periods,
//! so the grid the vehicle gets holds exactly the offline pipeline's values).

use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use rendezvous_phone_core::consent::DeviceKey;
use rendezvous_phone_core::fields::Fields;
use rendezvous_phone_core::imu::grid::{ceil_div, SAMPLE_PERIOD_NS};
use rendezvous_phone_core::imu::recording::parse_recording_csv;
use rendezvous_phone_core::phone::{Phone, PhoneOptions};
use rendezvous_phone_core::proto::MatchResult;
use rendezvous_phone_core::show::ShowPrompt;
use rendezvous_phone_core::text::{ticket_from_text, unb64, vehicle_key_from_text};
use rendezvous_phone_core::transport::{now_utc_ns, Callbacks, PhoneSender, TransportOptions};
use serde_json::json;

const CHUNK_SAMPLES: usize = 10;
const RIDE_KEY_FORMAT: &str = "rendezvous-ride-key/1";

#[derive(Default)]
struct Args {
    file: Option<String>,
    ride: Option<String>,
    vehicle_key: Option<String>,
    ride_key: Option<String>,
    ticket: Option<String>,
    speed: f64,
    transport: TransportOptions,
    fields: String,
    validity_minutes: f64,
    cutoff_hz: Option<f64>,
    wait_for_vehicle_s: f64,
    linger_s: f64,
}

fn parse_args(argv: &[String]) -> Result<Args, String> {
    let mut args =
        Args { speed: 1.0, fields: "acceleration,rotation_rate".into(), validity_minutes: 10.0, ..Args::default() };
    let mut rest = argv.iter();
    while let Some(arg) = rest.next() {
        let (flag, inline) = match arg.split_once('=') {
            Some((flag, value)) if flag.starts_with("--") => (flag, Some(value.to_owned())),
            _ => (arg.as_str(), None),
        };
        if !flag.starts_with("--") {
            args.file = Some(arg.clone());
            continue;
        }
        let mut value = || inline.clone().or_else(|| rest.next().cloned()).ok_or(format!("{flag} needs a value"));
        let number = |text: String| text.parse::<f64>().map_err(|_| format!("{flag} {text:?} is not a number"));
        match flag {
            "--ride" => args.ride = Some(value()?),
            "--vehicle-key" => args.vehicle_key = Some(value()?),
            "--ride-key" => args.ride_key = Some(value()?),
            "--ticket" => args.ticket = Some(value()?),
            "--speed" => args.speed = number(value()?)?,
            "--connect" => args.transport.connect.push(value()?),
            "--listen" => args.transport.listen.push(value()?),
            "--mode" => args.transport.mode = value()?,
            "--fields" => args.fields = value()?,
            "--validity-minutes" => args.validity_minutes = number(value()?)?,
            "--cutoff-hz" => args.cutoff_hz = Some(number(value()?)?),
            "--wait-for-vehicle" => args.wait_for_vehicle_s = number(value()?)?,
            "--linger" => args.linger_s = number(value()?)?,
            other => return Err(format!("unknown option {other}")),
        }
    }
    if args.speed.is_nan() || args.speed <= 0.0 {
        return Err("--speed must be positive".into());
    }
    if !["peer", "client"].contains(&args.transport.mode.as_str()) {
        return Err("--mode is peer or client".into());
    }
    Ok(args)
}

/// The ride key of a `rendezvous-ride-key/1` file (`python -m phone_sdk ride-key`), refused when others may read it.
fn load_ride_key(path: &str) -> Result<DeviceKey, String> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(path).map_err(|error| format!("key file {path}: {error}"))?.permissions().mode();
        if mode & 0o077 != 0 {
            return Err(format!("key file {path} is open to others (mode {:o}): chmod 600 it", mode & 0o777));
        }
    }
    let text = std::fs::read_to_string(path).map_err(|error| format!("key file {path}: {error}"))?;
    let document: serde_json::Value =
        serde_json::from_str(&text).map_err(|error| format!("key file {path}: {error}"))?;
    if document["format"] != RIDE_KEY_FORMAT {
        return Err(format!("key file {path} is not a {RIDE_KEY_FORMAT} file"));
    }
    let raw = unb64(document["ed25519_private"].as_str().unwrap_or_default())
        .map_err(|error| format!("key file {path}: {error}"))?;
    DeviceKey::from_private_bytes(&raw).map_err(|error| format!("key file {path}: {error}"))
}

fn match_event(result: &MatchResult) -> serde_json::Value {
    json!({
        "event": "match",
        "decision": result.decision().as_str_name(),
        "track_id": result.track_id,
        "confidence": result.confidence,
        "sequence": result.sequence,
        "window_start_utc_ns": result.window_start_utc_ns,
        "window_end_utc_ns": result.window_end_utc_ns,
    })
}

fn show_event(prompt: &ShowPrompt) -> serde_json::Value {
    json!({
        "event": "show",
        "gesture": prompt.gesture.as_str_name(),
        "text": prompt.text(),
        "beat_offsets_ms": prompt.beat_offsets_ms,
        "start_utc_ns": prompt.start_utc_ns,
        "deadline_utc_ns": prompt.deadline_utc_ns,
        "sequence": prompt.sequence,
    })
}

static INTERRUPTED: AtomicBool = AtomicBool::new(false);

fn run(argv: &[String]) -> Result<(), String> {
    let args = parse_args(argv)?;
    let file = args
        .file
        .as_deref()
        .ok_or("usage: replay RECORDING.csv --ride RIDE --vehicle-key KEY --ride-key FILE --ticket TICKET")?;
    let need = |value: &Option<String>, flag: &str| value.clone().ok_or(format!("{flag} is required"));
    let text = std::fs::read_to_string(file).map_err(|error| format!("cannot read {file}: {error}"))?;
    let recording = parse_recording_csv(&text).map_err(|error| format!("cannot read {file}: {error}"))?;
    if recording.samples.is_empty() {
        return Err(format!("{file} holds no samples"));
    }
    let vehicle = vehicle_key_from_text(&need(&args.vehicle_key, "--vehicle-key")?)
        .map_err(|error| format!("--vehicle-key: {error}"))?;
    let ticket = ticket_from_text(&need(&args.ticket, "--ticket")?).map_err(|error| format!("--ticket: {error}"))?;
    let device_key = load_ride_key(&need(&args.ride_key, "--ride-key")?)?;
    let mut options = PhoneOptions::new(&need(&args.ride, "--ride")?, vehicle, device_key, ticket);
    options.fields = Fields::from_names(args.fields.split(',').map(str::trim).filter(|name| !name.is_empty()))
        .map_err(|error| error.0)?;
    options.validity_ns = (args.validity_minutes * 60e9).round() as i64;
    if let Some(cutoff_hz) = args.cutoff_hz {
        options.pipeline.cutoff_hz = cutoff_hz;
    }
    let phone = Phone::new(options, now_utc_ns()).map_err(|error| error.to_string())?;
    let callbacks = Callbacks {
        on_match: Some(Box::new(|result: MatchResult| println!("{}", match_event(&result)))),
        on_show: Some(Box::new(|prompt: ShowPrompt| println!("{}", show_event(&prompt)))),
    };
    let sender = PhoneSender::start(phone, &args.transport, callbacks).map_err(|error| format!("zenoh: {error}"))?;
    println!(
        "{}",
        json!({"event": "grant", "ride_id": args.ride, "grant_id": sender.grant_id_hex(), "imu_key": sender.imu_key()})
    );
    if args.wait_for_vehicle_s > 0.0 && !sender.wait_for_subscriber(Duration::from_secs_f64(args.wait_for_vehicle_s)) {
        eprintln!("warning: no subscriber yet; streaming anyway (history serves a late vehicle)");
    }
    // A whole number of grid periods: the replayed grid holds exactly the offline grid's values.
    let shift_ns = ceil_div(now_utc_ns() - recording.received_utc_ns[0], SAMPLE_PERIOD_NS) * SAMPLE_PERIOD_NS;
    let started = Instant::now();
    let first_s = recording.samples[0].seconds_since_boot;
    let mut streamed = Ok(());
    for start in (0..recording.samples.len()).step_by(CHUNK_SAMPLES) {
        if INTERRUPTED.load(Ordering::Relaxed) {
            eprintln!("interrupted");
            break;
        }
        let end = (start + CHUNK_SAMPLES).min(recording.samples.len());
        let due =
            Duration::from_secs_f64(((recording.samples[end - 1].seconds_since_boot - first_s) / args.speed).max(0.0));
        if let Some(delay) = due.checked_sub(started.elapsed()) {
            std::thread::sleep(delay);
        }
        let received: Vec<i64> = recording.received_utc_ns[start..end].iter().map(|t| t + shift_ns).collect();
        let gravity = recording.gravity_g.as_ref().map(|gravity| &gravity[start..end]);
        if let Err(error) = sender.push_core_motion(&recording.samples[start..end], Some(&received), gravity) {
            streamed = Err(error.to_string());
            break;
        }
    }
    // Keep serving grant, history and clock a while (a signal cuts it short).
    let linger_until = Instant::now() + Duration::from_secs_f64(args.linger_s.max(0.0));
    while streamed.is_ok() && Instant::now() < linger_until && !INTERRUPTED.load(Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(50));
    }
    let rejections = sender.rejections();
    let stats = sender.close().map_err(|error| format!("zenoh: {error}"))?;
    println!(
        "{}",
        json!({
            "event": "done",
            "samples": recording.samples.len(),
            "batches_sent": stats.batches_sent,
            "payload_bytes_sent": stats.payload_bytes_sent,
            "clock_replies": stats.clock_replies,
            "matches_delivered": stats.matches_delivered,
            "prompts_shown": stats.prompts_shown,
            "shift_ns": shift_ns,
            "rejections": rejections,
        })
    );
    streamed
}

extern "C" fn on_signal(_: i32) {
    INTERRUPTED.store(true, Ordering::Relaxed);
}

fn main() -> ExitCode {
    // SIGTERM and Ctrl-C end the stream cleanly (liveliness token withdrawn, session closed), as in Python.
    // libc's signal(2): std has no signal API, and the handler only stores to an atomic (async-signal-safe).
    extern "C" {
        fn signal(signum: i32, handler: extern "C" fn(i32)) -> usize;
    }
    const SIGINT: i32 = 2;
    const SIGTERM: i32 = 15;
    // SAFETY: installing a handler that does nothing but an atomic store.
    unsafe {
        signal(SIGINT, on_signal);
        signal(SIGTERM, on_signal);
    }
    let argv: Vec<String> = std::env::args().skip(1).collect();
    match run(&argv) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {error}");
            ExitCode::from(2)
        }
    }
}
