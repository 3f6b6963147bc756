//! `cargo run --release --example cpu_per_minute [RECORDING.csv]`: the phone core's CPU per minute of live
//! streaming, without the network: every sample pushed one at a time as Core Motion delivers it (100 Hz), through
//! the pipeline, the batcher and the sealing, with the history kept. Without a file, 10 minutes of a synthetic
//! swinging phone. Prints one JSON line: CPU ms per minute of stream, the share of one core, and the payload
//! bytes per second that would go on the wire.

use std::time::Instant;

use prost::Message;
use rendezvous_phone_core::consent::DeviceKey;
use rendezvous_phone_core::contract::TICKET_CONTEXT;
use rendezvous_phone_core::imu::recording::{parse_recording_csv, CoreMotionRecording};
use rendezvous_phone_core::imu::samples::CoreMotionSample;
use rendezvous_phone_core::phone::{Phone, PhoneOptions};
use rendezvous_phone_core::proto::{RideTicket, SignedRideTicket, VehiclePublicKey};

const RIDE: &str = "ride-bench";
const BOOT_UTC_NS: i64 = 1_796_000_000_000_000_000;

fn synthetic(minutes: usize) -> CoreMotionRecording {
    let count = minutes * 60 * 100;
    let samples: Vec<CoreMotionSample> = (0..count)
        .map(|i| {
            let t = 10.0 + i as f64 * 0.01;
            CoreMotionSample {
                seconds_since_boot: t,
                user_acceleration_g: [0.08 * (t * 9.0).sin(), 0.03 * (t * 4.0).cos(), 0.02 * (t * 2.0).sin()],
                rotation_rate_radps: [0.4 * (t * 7.0).cos(), 0.1 * t.sin(), 0.05],
            }
        })
        .collect();
    let received = samples
        .iter()
        .enumerate()
        .map(|(i, s)| BOOT_UTC_NS + (s.seconds_since_boot * 1e9) as i64 + 300_000 + (i as i64 * 7919 % 2_000_000))
        .collect();
    CoreMotionRecording { samples, received_utc_ns: received, gravity_g: None, malformed_rows: 0 }
}

fn main() {
    let recording = match std::env::args().nth(1) {
        Some(path) => {
            parse_recording_csv(&std::fs::read_to_string(&path).expect("a readable file")).expect("a recording CSV")
        }
        None => synthetic(10),
    };
    let rider = DeviceKey::generate();
    let vehicle = VehiclePublicKey {
        vehicle_id: "vehicle-bench".into(),
        encryption_key_x25519: x25519_dalek::PublicKey::from(&x25519_dalek::StaticSecret::from([5u8; 32]))
            .as_bytes()
            .to_vec(),
        signing_key_ed25519: ed25519_dalek::SigningKey::from_bytes(&[6u8; 32]).verifying_key().to_bytes().to_vec(),
    };
    let body = RideTicket {
        ride_id: RIDE.into(),
        rider_public_key_ed25519: rider.public_bytes().to_vec(),
        vehicle_id: "vehicle-bench".into(),
        not_before_utc_ns: 0,
        not_after_utc_ns: i64::MAX / 2,
    }
    .encode_to_vec();
    let booking = DeviceKey::from_private_bytes(&[7u8; 32]).expect("32 bytes");
    let ticket = SignedRideTicket { signature: booking.sign(TICKET_CONTEXT, &body), ticket: body };
    let first_utc = recording.received_utc_ns[0];
    let mut options = PhoneOptions::new(RIDE, vehicle, rider, ticket);
    options.validity_ns = 30 * 60 * 1_000_000_000;
    let mut phone = Phone::new(options, first_utc - 1_000_000_000).expect("a grant");
    let started = Instant::now();
    let mut bytes = 0usize;
    for (sample, received) in recording.samples.iter().zip(&recording.received_utc_ns) {
        let pushed = phone
            .push_core_motion(std::slice::from_ref(sample), Some(std::slice::from_ref(received)), None)
            .expect("valid samples");
        bytes += pushed.batches.iter().map(Vec::len).sum::<usize>();
    }
    let elapsed = started.elapsed().as_secs_f64();
    let stream_s = recording.samples.last().unwrap().seconds_since_boot - recording.samples[0].seconds_since_boot;
    println!(
        "{{\"stream_s\": {:.1}, \"cpu_ms_per_minute\": {:.2}, \"share_of_one_core_percent\": {:.4}, \"payload_bytes_per_s\": {:.0}, \"batches\": {}}}",
        stream_s,
        elapsed * 1e3 * 60.0 / stream_s,
        100.0 * elapsed / stream_s,
        bytes as f64 / stream_s,
        phone.stats.batches_sent
    );
}
