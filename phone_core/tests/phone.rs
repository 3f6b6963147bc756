//! The pure phone end of a grant: grant, sealed stream, history, clock replies, results, revocation.

use ed25519_dalek::{Signer, SigningKey};
use prost::Message;
use rendezvous_phone_core::batch::BATCH_SAMPLES;
use rendezvous_phone_core::consent::DeviceKey;
use rendezvous_phone_core::contract::{signing_input, SealKind, MATCH_CONTEXT, TICKET_CONTEXT};
use rendezvous_phone_core::imu::samples::CoreMotionSample;
use rendezvous_phone_core::keys::ride_tag;
use rendezvous_phone_core::match_gate::MatchRejection;
use rendezvous_phone_core::phone::{Phone, PhoneError, PhoneOptions};
use rendezvous_phone_core::proto::{self, consent_message::Body};
use rendezvous_phone_core::sealing::{open_grant, open_sealed, open_sealed_batch, seal};
use rendezvous_phone_core::show::ShowRejection;

const RIDE: &str = "ride-phone-1";
const NOW: i64 = 1_796_000_000_000_000_000;

struct Vehicle {
    encryption: [u8; 32],
    signing: SigningKey,
    public: proto::VehiclePublicKey,
}

fn vehicle() -> Vehicle {
    let encryption = [0x31; 32];
    let signing = SigningKey::from_bytes(&[0x32; 32]);
    let public = proto::VehiclePublicKey {
        vehicle_id: "vehicle-9".into(),
        encryption_key_x25519: x25519_dalek::PublicKey::from(&x25519_dalek::StaticSecret::from(encryption))
            .as_bytes()
            .to_vec(),
        signing_key_ed25519: signing.verifying_key().to_bytes().to_vec(),
    };
    Vehicle { encryption, signing, public }
}

fn ticket(rider: &DeviceKey, vehicle_id: &str, not_after: i64) -> proto::SignedRideTicket {
    let body = proto::RideTicket {
        ride_id: RIDE.into(),
        rider_public_key_ed25519: rider.public_bytes().to_vec(),
        vehicle_id: vehicle_id.into(),
        not_before_utc_ns: NOW - 1,
        not_after_utc_ns: not_after,
    }
    .encode_to_vec();
    let booking = SigningKey::from_bytes(&[0x33; 32]);
    let signature = booking.sign(&signing_input(TICKET_CONTEXT, &body)).to_bytes().to_vec();
    proto::SignedRideTicket { ticket: body, signature }
}

fn phone(vehicle: &Vehicle) -> Phone {
    let rider = DeviceKey::generate();
    let ticket = ticket(&rider, &vehicle.public.vehicle_id, NOW + 3_600_000_000_000);
    Phone::new(PhoneOptions::new(RIDE, vehicle.public.clone(), rider, ticket), NOW).unwrap()
}

fn samples(count: usize) -> (Vec<CoreMotionSample>, Vec<i64>) {
    let samples: Vec<CoreMotionSample> = (0..count)
        .map(|i| CoreMotionSample {
            seconds_since_boot: 50.0 + i as f64 * 0.01,
            user_acceleration_g: [0.05 * (i as f64 * 0.2).sin(), 0.0, 0.01],
            rotation_rate_radps: [0.1, 0.0, 0.0],
        })
        .collect();
    let received = samples.iter().map(|s| NOW + (s.seconds_since_boot * 1e9) as i64 - 49_000_000_000).collect();
    (samples, received)
}

#[test]
fn the_grant_is_sealed_to_the_vehicle_and_the_keys_name_the_ride_tag() {
    let vehicle = vehicle();
    let phone = phone(&vehicle);
    assert!(phone.keys.imu.starts_with(&format!("rendezvous/v1/ride/{}/imu/", ride_tag(RIDE).unwrap())));
    assert!(phone.keys.imu.ends_with(&phone.grant.grant_id.hex()));
    let message = proto::ConsentMessage::decode(phone.consent_replies()[0]).unwrap();
    let Some(Body::SealedGrant(sealed)) = message.body else { panic!("not a sealed grant") };
    let signed = open_grant(&sealed, &vehicle.encryption, RIDE, phone.grant.grant_id.as_bytes()).unwrap();
    let grant =
        proto::ConsentGrant::decode(proto::SignedGrant::decode(signed.as_slice()).unwrap().grant.as_slice()).unwrap();
    assert_eq!((grant.not_before_utc_ns, grant.not_after_utc_ns), (NOW, NOW + 600_000_000_000));
    assert_eq!(grant.batch_key, phone.grant.batch_key);
}

#[test]
fn a_grant_never_outlives_its_ticket_and_a_ticket_for_another_key_is_refused() {
    let vehicle = vehicle();
    let rider = DeviceKey::generate();
    let short = ticket(&rider, "vehicle-9", NOW + 60_000_000_000);
    let phone = Phone::new(PhoneOptions::new(RIDE, vehicle.public.clone(), rider.clone(), short.clone()), NOW).unwrap();
    assert_eq!(phone.grant.not_after_utc_ns, NOW + 60_000_000_000);
    let other = Phone::new(PhoneOptions::new(RIDE, vehicle.public.clone(), DeviceKey::generate(), short), NOW);
    assert!(matches!(other, Err(PhoneError::Consent(_))));
    let expired = ticket(&rider, "vehicle-9", NOW - 1);
    assert!(Phone::new(PhoneOptions::new(RIDE, vehicle.public, rider, expired), NOW).is_err());
}

#[test]
fn pushed_samples_become_sealed_batches_kept_in_the_history_until_revoked() {
    let vehicle = vehicle();
    let mut phone = phone(&vehicle);
    let (pushed, received) = samples(300);
    let mut sealed = Vec::new();
    for (chunk, receipts) in pushed.chunks(10).zip(received.chunks(10)) {
        sealed.extend(phone.push_core_motion(chunk, Some(receipts), None).unwrap().batches);
    }
    sealed.extend(phone.finish());
    assert!(sealed.len() >= 300 / BATCH_SAMPLES - 1, "3 s of samples: about 300 / BATCH_SAMPLES batches");
    let sequences: Vec<u64> = sealed
        .iter()
        .map(|payload| open_sealed_batch(payload, &phone.grant.batch_key, RIDE).unwrap().sequence)
        .collect();
    assert!(sequences.windows(2).all(|pair| pair[1] > pair[0]));
    assert_eq!(phone.history(), sealed, "3 s of stream: all of it is within the 10 s history");
    assert_eq!(phone.stats.batches_sent, sealed.len() as u64);
    let revocation = phone.revoke(NOW + 5).unwrap().expect("a first revocation");
    assert_eq!(phone.consent_replies().len(), 2);
    assert!(matches!(
        proto::ConsentMessage::decode(revocation.as_slice()).unwrap().body,
        Some(Body::SealedRevocation(_))
    ));
    assert!(phone.history().is_empty());
    let (more, receipts) = samples(100);
    assert!(phone.push_core_motion(&more[..], Some(&receipts), None).unwrap().batches.is_empty());
    assert_eq!(phone.revoke(NOW + 6).unwrap(), None);
    assert_eq!(
        phone.accept_show(b"anything", NOW),
        Err(ShowRejection::Revoked),
        "nothing is prompted after a revocation"
    );
    assert_eq!(phone.rejections().get("show_revoked"), Some(&1));
}

#[test]
fn clock_probes_are_answered_until_revocation_and_strangers_probes_never() {
    let vehicle = vehicle();
    let mut phone = phone(&vehicle);
    let probe = proto::ClockProbe { probe_id: 4, vehicle_send_utc_ns: NOW, challenge: vec![9; 16] }.encode_to_vec();
    let grant_id = *phone.grant.grant_id.as_bytes();
    let sealed = seal(SealKind::ClockProbe, &phone.grant.batch_key, RIDE, &grant_id, &probe).encode_to_vec();
    let reply = phone.answer_clock_probe(&sealed, NOW + 10, NOW + 20).expect("answered");
    let reply = proto::ClockReply::decode(
        open_sealed(SealKind::ClockReply, &phone.grant.batch_key, RIDE, &grant_id, &reply).unwrap().as_slice(),
    )
    .unwrap();
    assert_eq!(
        (reply.probe_id, reply.phone_receive_utc_ns, reply.phone_send_utc_ns, reply.challenge),
        (4, NOW + 10, NOW + 20, vec![9; 16])
    );
    let stranger = seal(SealKind::ClockProbe, &[0; 32], RIDE, &grant_id, &probe).encode_to_vec();
    assert_eq!(phone.answer_clock_probe(&stranger, 0, 0), None);
    assert_eq!(phone.stats.rejections.get("clock_probe_unsealed"), Some(&1));
    phone.revoke(NOW).unwrap();
    assert_eq!(phone.answer_clock_probe(&sealed, 0, 0), None);
}

#[test]
fn results_are_delivered_only_from_the_granted_vehicle_fresh_and_within_the_grant() {
    let vehicle = vehicle();
    let mut phone = phone(&vehicle);
    let grant_id = phone.grant.grant_id.as_bytes().to_vec();
    let result = |sequence: u64, window_end_utc_ns: i64, signer: &SigningKey| {
        let body = proto::MatchResult {
            ride_id: RIDE.into(),
            vehicle_id: "vehicle-9".into(),
            grant_id: grant_id.clone(),
            decision: proto::Decision::Match as i32,
            window_end_utc_ns,
            sequence,
            ..Default::default()
        }
        .encode_to_vec();
        let signature = signer.sign(&signing_input(MATCH_CONTEXT, &body)).to_bytes().to_vec();
        let signed = proto::SignedMatchResult { result: body, signature }.encode_to_vec();
        seal(SealKind::Match, &phone.grant.batch_key, RIDE, &grant_id, &signed).encode_to_vec()
    };
    let first = result(10, NOW + 1_000_000_000, &vehicle.signing);
    let stale = result(9, NOW + 2_000_000_000, &vehicle.signing);
    let late = result(11, NOW + 3_600_000_000_000, &vehicle.signing);
    let forged = result(12, NOW + 1_000_000_000, &SigningKey::from_bytes(&[1; 32]));
    assert_eq!(phone.accept_match(&first).unwrap().sequence, 10);
    assert_eq!(phone.accept_match(&stale), Err(MatchRejection::Stale));
    assert_eq!(phone.accept_match(&late), Err(MatchRejection::OutsideGrant));
    assert_eq!(phone.accept_match(&forged), Err(MatchRejection::BadSignature));
    assert_eq!(phone.stats.matches_delivered, 1);
    assert_eq!(phone.rejections().get("match_stale"), Some(&1));
}
