//! Every golden vector of `shared_proto/vectors/` produced and parsed byte for byte, with the published test
//! secrets of `shared_proto.vectors` (never real keys).

use std::collections::BTreeMap;
use std::path::PathBuf;

use ed25519_dalek::{Signer, SigningKey};
use prost::Message;
use prost_reflect::{DescriptorPool, DynamicMessage};
use rendezvous_phone_core::batch::decode_batch;
use rendezvous_phone_core::clock_reply::answer_clock_probe;
use rendezvous_phone_core::consent::{sign_grant, sign_revocation, DeviceKey, Grant, GrantContent};
use rendezvous_phone_core::contract::{
    batch_associated_data, grant_seal_info, padded_batch_bytes, sealed_associated_data, signing_input, SealKind,
    GRANT_CONTEXT, MATCH_CONTEXT, REVOCATION_CONTEXT, SHOW_CONTEXT, TICKET_CONTEXT,
};
use rendezvous_phone_core::fields::Fields;
use rendezvous_phone_core::grant_id::GrantId;
use rendezvous_phone_core::keys::{grant_key, ride_tag, vehicle_alive_key, vehicle_tag, KeyKind};
use rendezvous_phone_core::match_gate::{MatchRejection, MatchResultGate};
use rendezvous_phone_core::proto::{self, consent_message::Body};
use rendezvous_phone_core::sealing::{
    open_grant, open_sealed, open_sealed_batch, pad_batch, seal_grant, seal_with_nonce,
};
use rendezvous_phone_core::show::{ShowPrompt, ShowRejection, ShowRequestGate};

const RIDE_ID: &str = "ride-7Qx2";
const VEHICLE_ID: &str = "vehicle-0042";

fn range<const N: usize>(start: u8) -> [u8; N] {
    std::array::from_fn(|i| start + i as u8)
}

fn grant_id() -> [u8; 16] {
    range(0x00)
}
fn vehicle_x25519_private() -> [u8; 32] {
    range(0x80)
}
fn batch_key() -> [u8; 32] {
    range(0xA0)
}
fn rider_seed() -> [u8; 32] {
    range(0x20)
}
fn booking_seed() -> [u8; 32] {
    range(0x40)
}
fn vehicle_seed() -> [u8; 32] {
    range(0x60)
}

fn vectors_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared_proto/vectors")
}

fn bin(name: &str) -> Vec<u8> {
    std::fs::read(vectors_dir().join(format!("{name}.bin"))).unwrap_or_else(|error| panic!("{name}.bin: {error}"))
}

fn decode<M: Message + Default>(name: &str) -> M {
    M::decode(bin(name).as_slice()).unwrap_or_else(|error| panic!("{name}.bin does not decode: {error}"))
}

/// The vectors' `{name: (message type, proto3 JSON value)}` (contract.json aside).
fn message_vectors() -> BTreeMap<String, (String, serde_json::Value)> {
    let mut out = BTreeMap::new();
    for entry in std::fs::read_dir(vectors_dir()).expect("the vectors folder exists") {
        let path = entry.expect("a readable entry").path();
        let name = path.file_stem().unwrap().to_string_lossy().into_owned();
        if path.extension().is_some_and(|ext| ext == "json") && name != "contract" {
            let document: serde_json::Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
            out.insert(name, (document["message"].as_str().unwrap().to_owned(), document["value"].clone()));
        }
    }
    out
}

/// Decode then re-encode with the generated prost type of `message_type`.
fn typed_round_trip(message_type: &str, bytes: &[u8]) -> Vec<u8> {
    fn again<M: Message + Default>(bytes: &[u8]) -> Vec<u8> {
        M::decode(bytes).expect("decodes").encode_to_vec()
    }
    match message_type.strip_prefix("rendezvous.v1.").expect("a rendezvous.v1 message") {
        "BookingPublicKey" => again::<proto::BookingPublicKey>(bytes),
        "Box" => again::<proto::Box>(bytes),
        "ClockProbe" => again::<proto::ClockProbe>(bytes),
        "ClockReply" => again::<proto::ClockReply>(bytes),
        "ConsentGrant" => again::<proto::ConsentGrant>(bytes),
        "ConsentMessage" => again::<proto::ConsentMessage>(bytes),
        "Gesture" => again::<proto::Gesture>(bytes),
        "ImuBatch" => again::<proto::ImuBatch>(bytes),
        "MatchResult" => again::<proto::MatchResult>(bytes),
        "Revocation" => again::<proto::Revocation>(bytes),
        "RideTicket" => again::<proto::RideTicket>(bytes),
        "Sealed" => again::<proto::Sealed>(bytes),
        "SealedBatch" => again::<proto::SealedBatch>(bytes),
        "ShowRequest" => again::<proto::ShowRequest>(bytes),
        "SignedGrant" => again::<proto::SignedGrant>(bytes),
        "SignedMatchResult" => again::<proto::SignedMatchResult>(bytes),
        "SignedRevocation" => again::<proto::SignedRevocation>(bytes),
        "SignedRideTicket" => again::<proto::SignedRideTicket>(bytes),
        "SignedShowRequest" => again::<proto::SignedShowRequest>(bytes),
        "VehiclePublicKey" => again::<proto::VehiclePublicKey>(bytes),
        other => panic!("no generated type for {other}: add it here"),
    }
}

#[test]
fn every_vector_is_produced_from_its_json_and_parsed_back_byte_for_byte() {
    let pool = DescriptorPool::decode(proto::FILE_DESCRIPTOR_SET).expect("the descriptors decode");
    let vectors = message_vectors();
    assert!(vectors.len() >= 25, "only {} vectors found", vectors.len());
    for (name, (message_type, value)) in &vectors {
        let descriptor =
            pool.get_message_by_name(message_type).unwrap_or_else(|| panic!("{name}: unknown {message_type}"));
        let produced = DynamicMessage::deserialize(descriptor, value).unwrap_or_else(|error| panic!("{name}: {error}"));
        let expected = bin(name);
        assert_eq!(produced.encode_to_vec(), expected, "{name}: the JSON does not encode to the .bin");
        assert_eq!(typed_round_trip(message_type, &expected), expected, "{name}: the generated type changes the bytes");
    }
}

#[test]
fn the_contract_layouts_and_key_tags_are_the_recorded_ones() {
    let recorded: BTreeMap<String, serde_json::Value> =
        serde_json::from_slice(&std::fs::read(vectors_dir().join("contract.json")).unwrap()).unwrap();
    let hex = |bytes: Vec<u8>| serde_json::Value::String(bytes.iter().map(|b| format!("{b:02x}")).collect());
    let mut ours: BTreeMap<String, serde_json::Value> = BTreeMap::new();
    ours.insert(
        "batch_associated_data(ride-7Qx2, 000102..0f, 42)".into(),
        hex(batch_associated_data(RIDE_ID, &grant_id(), 42)),
    );
    ours.insert("grant_seal_info(ride-7Qx2, 000102..0f)".into(), hex(grant_seal_info(RIDE_ID, &grant_id())));
    for (name, kind) in [
        ("SEAL_REVOCATION", SealKind::Revocation),
        ("SEAL_CLOCK_PROBE", SealKind::ClockProbe),
        ("SEAL_CLOCK_REPLY", SealKind::ClockReply),
        ("SEAL_MATCH", SealKind::Match),
        ("SEAL_SHOW", SealKind::Show),
    ] {
        ours.insert(
            format!("sealed_associated_data({name}, ride-7Qx2, 000102..0f)"),
            hex(sealed_associated_data(kind, RIDE_ID, &grant_id())),
        );
    }
    for (name, context) in [
        ("GRANT_CONTEXT", GRANT_CONTEXT),
        ("REVOCATION_CONTEXT", REVOCATION_CONTEXT),
        ("MATCH_CONTEXT", MATCH_CONTEXT),
        ("TICKET_CONTEXT", TICKET_CONTEXT),
        ("SHOW_CONTEXT", SHOW_CONTEXT),
    ] {
        ours.insert(format!("signing_input({name}, 0a0b0c)"), hex(signing_input(context, &[0x0a, 0x0b, 0x0c])));
    }
    for size in [1, 263, 264, 265, 512, 513, 1024, 1025, 4096, 16384, 16385, 64512, 64513] {
        ours.insert(format!("padded_batch_bytes({size})"), serde_json::Value::from(padded_batch_bytes(size)));
    }
    ours.insert("ride_tag(ride-7Qx2)".into(), serde_json::Value::String(ride_tag(RIDE_ID).unwrap()));
    ours.insert(
        "vehicle_tag(ride-7Qx2, vehicle-0042)".into(),
        serde_json::Value::String(vehicle_tag(RIDE_ID, VEHICLE_ID).unwrap()),
    );
    assert_eq!(ours, recorded);
    // The keys built on those tags, and the grant id's key form.
    let (ride, vehicle) = (ride_tag(RIDE_ID).unwrap(), vehicle_tag(RIDE_ID, VEHICLE_ID).unwrap());
    let id = GrantId::from_hex("000102030405060708090a0b0c0d0e0f").unwrap();
    assert_eq!(id.as_bytes(), &grant_id());
    assert!(GrantId::from_hex("000102030405060708090A0B0C0D0E0F").is_err(), "key chunks are lowercase");
    assert_eq!(grant_key(KeyKind::Imu, RIDE_ID, &id).unwrap(), format!("rendezvous/v1/ride/{ride}/imu/{}", id.hex()));
    assert_eq!(vehicle_alive_key(RIDE_ID, VEHICLE_ID).unwrap(), format!("rendezvous/v1/ride/{ride}/alive/v{vehicle}"));
    assert!(ride_tag("ride/with/slashes").is_err());
}

fn ed25519_public(seed: [u8; 32]) -> Vec<u8> {
    SigningKey::from_bytes(&seed).verifying_key().to_bytes().to_vec()
}

#[test]
fn every_signature_is_the_published_seeds_deterministic_one() {
    let sign = |seed: [u8; 32], context: &[u8], body: &[u8]| {
        SigningKey::from_bytes(&seed).sign(&signing_input(context, body)).to_bytes().to_vec()
    };
    let ticket: proto::SignedRideTicket = decode("signed_ride_ticket");
    assert_eq!(ticket.ticket, bin("ride_ticket"));
    assert_eq!(ticket.signature, sign(booking_seed(), TICKET_CONTEXT, &ticket.ticket));
    let result: proto::SignedMatchResult = decode("signed_match_result");
    assert_eq!(result.result, bin("match_result"));
    assert_eq!(result.signature, sign(vehicle_seed(), MATCH_CONTEXT, &result.result));
    let show: proto::SignedShowRequest = decode("signed_show_request");
    assert_eq!(show.request, bin("show_request"));
    assert_eq!(show.signature, sign(vehicle_seed(), SHOW_CONTEXT, &show.request));
    let booking: proto::BookingPublicKey = decode("booking_public_key");
    assert_eq!(booking.signing_key_ed25519, ed25519_public(booking_seed()));
    let vehicle: proto::VehiclePublicKey = decode("vehicle_public_key");
    assert_eq!(vehicle.signing_key_ed25519, ed25519_public(vehicle_seed()));
    let x25519 = x25519_dalek::PublicKey::from(&x25519_dalek::StaticSecret::from(vehicle_x25519_private()));
    assert_eq!(vehicle.encryption_key_x25519, x25519.as_bytes());
}

/// The consent_grant vector as the phone core signs it.
fn vector_grant() -> Grant {
    let fields = decode::<proto::ConsentGrant>("consent_grant");
    sign_grant(
        &DeviceKey::from_private_bytes(&rider_seed()).unwrap(),
        GrantContent {
            ride_id: fields.ride_id.clone(),
            grant_id: GrantId::from_bytes(&fields.grant_id).unwrap(),
            vehicle: decode("vehicle_public_key"),
            fields: Fields::from_wire(&fields.fields).unwrap(),
            not_before_utc_ns: fields.not_before_utc_ns,
            not_after_utc_ns: fields.not_after_utc_ns,
            issued_utc_ns: fields.issued_utc_ns,
            batch_key: batch_key(),
            ticket: decode("signed_ride_ticket"),
        },
    )
}

#[test]
fn the_core_signs_the_grant_and_the_revocation_byte_for_byte() {
    let grant = vector_grant();
    assert_eq!(grant.signed_grant.grant, bin("consent_grant"));
    assert_eq!(grant.signed_grant.encode_to_vec(), bin("signed_grant"));
    let revocation: proto::Revocation = decode("revocation");
    let device_key = DeviceKey::from_private_bytes(&rider_seed()).unwrap();
    let signed = sign_revocation(&device_key, &revocation.ride_id, &grant_id(), revocation.revoked_utc_ns);
    assert_eq!(signed.revocation, bin("revocation"));
    assert_eq!(signed.encode_to_vec(), bin("signed_revocation"));
    assert_eq!(device_key.public_bytes().to_vec(), ed25519_public(rider_seed()));
}

#[test]
fn the_sealed_vectors_open_and_reseal_to_the_same_bytes() {
    let key = batch_key();
    for (name, kind, plaintext) in [
        ("sealed", SealKind::Match, "signed_match_result"),
        ("sealed_show_request", SealKind::Show, "signed_show_request"),
    ] {
        let sealed: proto::Sealed = decode(name);
        assert_eq!(open_sealed(kind, &key, RIDE_ID, &grant_id(), &bin(name)).unwrap(), bin(plaintext), "{name}");
        let nonce: [u8; 12] = sealed.nonce.as_slice().try_into().unwrap();
        let again = seal_with_nonce(kind, &key, RIDE_ID, &grant_id(), &bin(plaintext), nonce);
        assert_eq!(again.encode_to_vec(), bin(name), "{name}: resealing with its nonce");
        assert!(
            open_sealed(SealKind::Revocation, &key, RIDE_ID, &grant_id(), &bin(name)).is_err(),
            "{name} opened as another kind"
        );
    }
    let message: proto::ConsentMessage = decode("consent_message_revocation");
    let Some(Body::SealedRevocation(sealed)) = message.body else { panic!("not a sealed revocation") };
    let nonce: [u8; 12] = sealed.nonce.as_slice().try_into().unwrap();
    let again = seal_with_nonce(SealKind::Revocation, &key, RIDE_ID, &grant_id(), &bin("signed_revocation"), nonce);
    let produced = proto::ConsentMessage { body: Some(Body::SealedRevocation(again)) }.encode_to_vec();
    assert_eq!(produced, bin("consent_message_revocation"));
}

#[test]
fn the_hpke_sealed_grant_opens_and_the_cores_own_seal_opens_the_same_way() {
    let message: proto::ConsentMessage = decode("consent_message_grant");
    let Some(Body::SealedGrant(sealed)) = message.body else { panic!("not a sealed grant") };
    assert_eq!(open_grant(&sealed, &vehicle_x25519_private(), RIDE_ID, &grant_id()).unwrap(), bin("signed_grant"));
    // HPKE's ephemeral key is random: a fresh seal differs in bytes but must open to the same plaintext, and
    // only for this ride and grant.
    let grant = vector_grant();
    let ours = proto::ConsentMessage::decode(grant.consent_message().unwrap().as_slice()).unwrap();
    let Some(Body::SealedGrant(ours)) = ours.body else { panic!("not a sealed grant") };
    assert_eq!(ours.len(), sealed.len());
    assert_eq!(open_grant(&ours, &vehicle_x25519_private(), RIDE_ID, &grant_id()).unwrap(), bin("signed_grant"));
    assert!(open_grant(&ours, &vehicle_x25519_private(), "ride-other", &grant_id()).is_err());
    let vehicle: proto::VehiclePublicKey = decode("vehicle_public_key");
    let again = seal_grant(&bin("signed_grant"), &vehicle.encryption_key_x25519, RIDE_ID, &grant_id()).unwrap();
    assert_ne!(again, ours);
}

#[test]
fn the_batch_vectors_decode_and_pad_as_the_python_does() {
    let plain: proto::ImuBatch = decode("imu_batch");
    assert_eq!(pad_batch(&plain), bin("imu_batch_padded"));
    assert_eq!(bin("imu_batch_padded").len(), padded_batch_bytes(bin("imu_batch").len()));
    let decoded = decode_batch(&plain).unwrap();
    assert_eq!(decoded.gap, vec![false, false, true, false]);
    let acceleration = decoded.acceleration_mps2.unwrap();
    let scale = f64::from(0.001_f32);
    assert_eq!(acceleration[0], [120.0 * scale, -340.0 * scale, 0.0]);
    assert_eq!(acceleration[1], [123.0 * scale, -342.0 * scale, 1.0 * scale]);
    assert_eq!(decode_batch(&decode::<proto::ImuBatch>("imu_batch_padded")).unwrap(), decode_batch(&plain).unwrap());
    let only: proto::ImuBatch = decode("imu_batch_acceleration_only");
    let decoded = decode_batch(&only).unwrap();
    assert!(decoded.rotation_rate_radps.is_none());
    assert_eq!(decoded.acceleration_mps2.unwrap()[1], [-32767.0 * scale, 32766.0 * scale, 0.0]);
    // sealed_batch's ciphertext is a fixed byte pattern, not a real seal: it must parse, and must not open.
    let sealed: proto::SealedBatch = decode("sealed_batch");
    assert_eq!((sealed.sequence, sealed.grant_id.as_slice()), (42, grant_id().as_slice()));
    assert!(open_sealed_batch(&bin("sealed_batch"), &batch_key(), RIDE_ID).is_err());
}

#[test]
fn the_gate_accepts_the_vehicles_signed_result_once_and_refuses_forgeries() {
    let mut gate = MatchResultGate::new(vector_grant());
    let result = gate.accept(&bin("sealed")).expect("the vector's result is accepted");
    assert_eq!(result.encode_to_vec(), bin("match_result"));
    assert_eq!(gate.accept(&bin("sealed")), Err(MatchRejection::Stale));
    let mut tampered = bin("sealed");
    *tampered.last_mut().unwrap() ^= 1;
    assert_eq!(MatchResultGate::new(vector_grant()).accept(&tampered), Err(MatchRejection::Unsealed));
    // Signed by someone other than the granted vehicle, sealed under the right key: a forgery.
    let forged = proto::SignedMatchResult {
        result: bin("match_result"),
        signature: SigningKey::from_bytes(&[7; 32])
            .sign(&signing_input(MATCH_CONTEXT, &bin("match_result")))
            .to_bytes()
            .to_vec(),
    };
    let sealed = seal_with_nonce(SealKind::Match, &batch_key(), RIDE_ID, &grant_id(), &forged.encode_to_vec(), [9; 12]);
    assert_eq!(MatchResultGate::new(vector_grant()).accept(&sealed.encode_to_vec()), Err(MatchRejection::BadSignature));
}

#[test]
fn the_clock_reply_to_the_vector_probe_is_the_vector_reply() {
    let reply: proto::ClockReply = decode("clock_reply");
    let probe = seal_with_nonce(SealKind::ClockProbe, &batch_key(), RIDE_ID, &grant_id(), &bin("clock_probe"), [3; 12]);
    let sealed = answer_clock_probe(
        &vector_grant(),
        &probe.encode_to_vec(),
        reply.phone_receive_utc_ns,
        reply.phone_send_utc_ns,
    )
    .unwrap();
    assert_eq!(
        open_sealed(SealKind::ClockReply, &batch_key(), RIDE_ID, &grant_id(), &sealed).unwrap(),
        bin("clock_reply")
    );
    // A probe reflected back (sealed as a reply) is not a probe.
    let reflected =
        seal_with_nonce(SealKind::ClockReply, &batch_key(), RIDE_ID, &grant_id(), &bin("clock_probe"), [4; 12]);
    assert!(answer_clock_probe(&vector_grant(), &reflected.encode_to_vec(), 0, 0).is_err());
}

#[test]
fn the_gate_prompts_the_vehicles_show_request_once_and_refuses_forgeries_and_stale_ones() {
    let request: proto::ShowRequest = decode("show_request");
    let mut gate = ShowRequestGate::new(vector_grant(), 10_000_000_000);
    let prompt = gate.accept(&bin("sealed_show_request"), request.start_utc_ns - 1_000_000_000).expect("prompted");
    assert_eq!(prompt.beat_offsets_ms, vec![0, 900, 2300, 3100]);
    assert_eq!(prompt.beat_utc_ns()[1], request.start_utc_ns + 900_000_000);
    assert_eq!((prompt.nonce, prompt.sequence), (request.nonce.clone(), request.sequence));
    assert_eq!(gate.accept(&bin("sealed_show_request"), request.start_utc_ns), Err(ShowRejection::Replayed));
    assert_eq!(
        fresh_gate_accept(&bin("sealed_show_request"), request.deadline_utc_ns + 6_000_000_000),
        Err(ShowRejection::Stale)
    );
    assert_eq!(
        fresh_gate_accept(&bin("sealed_show_request"), request.start_utc_ns - 16_000_000_000),
        Err(ShowRejection::TooEarly)
    );
    // A match result is never a show request (kinds differ), nor is a request signed by another key.
    assert_eq!(fresh_gate_accept(&bin("sealed"), request.start_utc_ns), Err(ShowRejection::Forged));
    let forged = proto::SignedShowRequest {
        request: bin("show_request"),
        signature: SigningKey::from_bytes(&[7; 32])
            .sign(&signing_input(SHOW_CONTEXT, &bin("show_request")))
            .to_bytes()
            .to_vec(),
    };
    let sealed = seal_with_nonce(SealKind::Show, &batch_key(), RIDE_ID, &grant_id(), &forged.encode_to_vec(), [5; 12]);
    assert_eq!(fresh_gate_accept(&sealed.encode_to_vec(), request.start_utc_ns), Err(ShowRejection::Forged));
}

fn fresh_gate_accept(payload: &[u8], now_utc_ns: i64) -> Result<ShowPrompt, ShowRejection> {
    ShowRequestGate::new(vector_grant(), 10_000_000_000).accept(payload, now_utc_ns)
}
