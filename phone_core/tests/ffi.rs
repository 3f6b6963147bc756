//! The C ABI (feature `ffi`) as an app calls it: a sender started through `rdzv_sender_start` with a show
//! callback hears the vehicle's signed show request, as `RdzvShowPrompt`, once; a second one too soon and a
//! forged one are refused and counted (`RdzvStats`, `rdzv_sender_rejection_count`). The vehicle here is a Zenoh
//! session in the test that fetches and opens the grant as `vehicle_sdk` does and puts sealed requests.
//!
//! `cargo test --features ffi --test ffi`
#![cfg(feature = "ffi")]

use std::ffi::{c_char, c_void, CStr, CString};
use std::sync::mpsc::{channel, Receiver, Sender};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use base64::engine::general_purpose::URL_SAFE_NO_PAD;
use base64::Engine;
use ed25519_dalek::{Signer, SigningKey};
use prost::Message;
use rendezvous_phone_core::contract::{signing_input, SealKind, SHOW_CONTEXT, TICKET_CONTEXT};
use rendezvous_phone_core::ffi::{
    rdzv_ride_key_generate, rdzv_sender_close, rdzv_sender_grant_id, rdzv_sender_rejection_count, rdzv_sender_start,
    rdzv_sender_stats, RdzvSender, RdzvShowPrompt, RdzvStats,
};
use rendezvous_phone_core::grant_id::GrantId;
use rendezvous_phone_core::keys::{grant_key, KeyKind};
use rendezvous_phone_core::proto::{self, consent_message::Body};
use rendezvous_phone_core::sealing::{open_grant, seal};
use rendezvous_phone_core::text::{TICKET_PREFIX, VEHICLE_KEY_PREFIX};
use rendezvous_phone_core::transport::{now_utc_ns, session_config, TransportOptions};
use zenoh::Wait;

const RIDE: &str = "ride-ffi-1";
const VEHICLE_ID: &str = "vehicle-ffi";
const BEATS_MS: [u32; 3] = [0, 900, 2300];

/// A prompt as the callback saw it, copied out of the C struct during the call.
#[derive(Debug)]
struct HeardPrompt {
    gesture: i32,
    text: String,
    beat_utc_ns: Vec<i64>,
    start_utc_ns: i64,
    deadline_utc_ns: i64,
    nonce: [u8; 16],
    sequence: u64,
}

extern "C" fn on_show(context: *mut c_void, prompt: *const RdzvShowPrompt) {
    // SAFETY: the context is the test's Mutex<Sender>, alive until the sender is closed; prompt valid for the call.
    let (heard, prompt) = unsafe { (&*context.cast::<Mutex<Sender<HeardPrompt>>>(), &*prompt) };
    let text = unsafe { CStr::from_ptr(prompt.text) }.to_str().expect("UTF-8").to_owned();
    let copy = HeardPrompt {
        gesture: prompt.gesture,
        text,
        beat_utc_ns: prompt.beat_utc_ns[..prompt.beat_count as usize].to_vec(),
        start_utc_ns: prompt.start_utc_ns,
        deadline_utc_ns: prompt.deadline_utc_ns,
        nonce: prompt.nonce,
        sequence: prompt.sequence,
    };
    heard.lock().expect("not poisoned").send(copy).expect("the test listens");
}

fn free_endpoint() -> String {
    let port = std::net::TcpListener::bind("127.0.0.1:0").expect("a free port").local_addr().expect("bound").port();
    format!("tcp/127.0.0.1:{port}")
}

/// The vehicle's texts and secrets: `rdzv-vehicle-v1:` key, encryption secret, signing key.
fn vehicle() -> (String, [u8; 32], SigningKey) {
    let encryption = [0x41; 32];
    let signing = SigningKey::from_bytes(&[0x42; 32]);
    let public = proto::VehiclePublicKey {
        vehicle_id: VEHICLE_ID.into(),
        encryption_key_x25519: x25519_dalek::PublicKey::from(&x25519_dalek::StaticSecret::from(encryption))
            .as_bytes()
            .to_vec(),
        signing_key_ed25519: signing.verifying_key().to_bytes().to_vec(),
    };
    (format!("{VEHICLE_KEY_PREFIX}{}", URL_SAFE_NO_PAD.encode(public.encode_to_vec())), encryption, signing)
}

/// The booking's `rdzv-ticket-v1:` ticket for `rider_public` on RIDE in VEHICLE_ID, valid for an hour.
fn ticket(rider_public: &[u8; 32]) -> String {
    let now = now_utc_ns();
    let body = proto::RideTicket {
        ride_id: RIDE.into(),
        rider_public_key_ed25519: rider_public.to_vec(),
        vehicle_id: VEHICLE_ID.into(),
        not_before_utc_ns: now - 1_000_000_000,
        not_after_utc_ns: now + 3_600_000_000_000,
    }
    .encode_to_vec();
    let signature = SigningKey::from_bytes(&[0x43; 32]).sign(&signing_input(TICKET_CONTEXT, &body)).to_bytes().to_vec();
    format!(
        "{TICKET_PREFIX}{}",
        URL_SAFE_NO_PAD.encode(proto::SignedRideTicket { ticket: body, signature }.encode_to_vec())
    )
}

/// The grant's batch key, as the vehicle gets it: the sealed grant from the phone's queryable, opened.
fn batch_key(session: &zenoh::Session, grant_id: &GrantId, encryption: &[u8; 32]) -> [u8; 32] {
    let key = grant_key(KeyKind::Grant, RIDE, grant_id).expect("key-safe ride");
    let deadline = Instant::now() + Duration::from_secs(15);
    while Instant::now() < deadline {
        let replies = session.get(&key).timeout(Duration::from_secs(1)).wait().expect("query sent");
        while let Ok(reply) = replies.recv() {
            let Ok(sample) = reply.result() else { continue };
            let message =
                proto::ConsentMessage::decode(sample.payload().to_bytes().as_ref()).expect("a ConsentMessage");
            let Some(Body::SealedGrant(sealed)) = message.body else { panic!("not a sealed grant") };
            let signed = open_grant(&sealed, encryption, RIDE, grant_id.as_bytes()).expect("sealed to this vehicle");
            let grant = proto::ConsentGrant::decode(
                proto::SignedGrant::decode(signed.as_slice()).expect("a SignedGrant").grant.as_slice(),
            )
            .expect("a ConsentGrant");
            return grant.batch_key.as_slice().try_into().expect("32 bytes");
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    panic!("the phone's grant queryable never answered");
}

/// A sealed SignedShowRequest of a raise on BEATS_MS starting in 1 s, signed by `signer`.
fn show_request(
    grant_id: &GrantId,
    batch_key: &[u8; 32],
    signer: &SigningKey,
    sequence: u64,
) -> (Vec<u8>, proto::ShowRequest) {
    let start = now_utc_ns() + 1_000_000_000;
    let request = proto::ShowRequest {
        ride_id: RIDE.into(),
        vehicle_id: VEHICLE_ID.into(),
        grant_id: grant_id.as_bytes().to_vec(),
        nonce: vec![sequence as u8; 16],
        gesture: Some(proto::Gesture { kind: proto::GestureKind::Raise as i32, beat_offsets_ms: BEATS_MS.to_vec() }),
        start_utc_ns: start,
        deadline_utc_ns: start + 5_000_000_000,
        sequence,
    };
    let body = request.encode_to_vec();
    let signature = signer.sign(&signing_input(SHOW_CONTEXT, &body)).to_bytes().to_vec();
    let signed = proto::SignedShowRequest { request: body, signature }.encode_to_vec();
    (seal(SealKind::Show, batch_key, RIDE, grant_id.as_bytes(), &signed).encode_to_vec(), request)
}

fn stats(sender: *mut RdzvSender) -> RdzvStats {
    let mut out = RdzvStats {
        batches_sent: 0,
        payload_bytes_sent: 0,
        clock_replies: 0,
        matches_delivered: 0,
        matches_refused: 0,
        prompts_shown: 0,
        show_requests_refused: 0,
    };
    assert_eq!(unsafe { rdzv_sender_stats(sender, &mut out) }, 0);
    out
}

fn rejections(sender: *mut RdzvSender, reason: &str) -> i64 {
    let reason = CString::new(reason).expect("no NUL");
    unsafe { rdzv_sender_rejection_count(sender, reason.as_ptr()) }
}

fn wait_for(what: &str, mut done: impl FnMut() -> bool) {
    let deadline = Instant::now() + Duration::from_secs(10);
    while !done() {
        assert!(Instant::now() < deadline, "{what} did not happen within 10 s");
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn the_show_callback_hears_the_vehicles_signed_request_once_and_refusals_are_counted() {
    let (vehicle_text, encryption, signing) = vehicle();
    let (mut private, mut public) = ([0u8; 32], [0u8; 32]);
    assert_eq!(unsafe { rdzv_ride_key_generate(private.as_mut_ptr(), public.as_mut_ptr()) }, 0);
    let endpoint = free_endpoint();
    let transport = TransportOptions { listen: vec![endpoint.clone()], ..TransportOptions::default() };
    let vehicle_session = zenoh::open(session_config(&transport).expect("config")).wait().expect("vehicle session");

    let (heard_tx, heard): (Sender<HeardPrompt>, Receiver<HeardPrompt>) = channel();
    let context = Box::new(Mutex::new(heard_tx));
    let texts =
        [RIDE, &vehicle_text, &ticket(&public), "peer", &endpoint].map(|text| CString::new(text).expect("no NUL"));
    let [ride, vehicle_key, ticket, mode, connect] = &texts;
    let mut error = [0 as c_char; 256];
    let sender = unsafe {
        rdzv_sender_start(
            ride.as_ptr(),
            vehicle_key.as_ptr(),
            private.as_ptr(),
            ticket.as_ptr(),
            mode.as_ptr(),
            connect.as_ptr(),
            std::ptr::null(),
            10.0,
            None,
            Some(on_show),
            std::ptr::from_ref(context.as_ref()).cast_mut().cast(),
            error.as_mut_ptr(),
            error.len(),
        )
    };
    assert!(!sender.is_null(), "{:?}", unsafe { CStr::from_ptr(error.as_ptr()) });
    let mut grant_hex = [0 as c_char; 33];
    assert_eq!(unsafe { rdzv_sender_grant_id(sender, grant_hex.as_mut_ptr(), grant_hex.len()) }, 0);
    let grant_id =
        GrantId::from_hex(unsafe { CStr::from_ptr(grant_hex.as_ptr()) }.to_str().expect("hex")).expect("a grant id");
    let key = batch_key(&vehicle_session, &grant_id, &encryption);

    let show_key = grant_key(KeyKind::Show, RIDE, &grant_id).expect("key-safe ride");
    let publisher = vehicle_session.declare_publisher(show_key).wait().expect("publisher");
    wait_for("the phone's show subscriber", || {
        publisher.matching_status().wait().is_ok_and(|status| status.matching())
    });
    let (sealed, request) = show_request(&grant_id, &key, &signing, 1);
    publisher.put(sealed).wait().expect("put");
    let prompt = heard.recv_timeout(Duration::from_secs(10)).expect("the show callback was called");
    assert_eq!(prompt.gesture, proto::GestureKind::Raise as i32);
    assert_eq!(prompt.text, "Raise your phone and move it to the beat");
    let beats: Vec<i64> = BEATS_MS.iter().map(|&ms| request.start_utc_ns + i64::from(ms) * 1_000_000).collect();
    assert_eq!(prompt.beat_utc_ns, beats);
    assert_eq!((prompt.start_utc_ns, prompt.deadline_utc_ns), (request.start_utc_ns, request.deadline_utc_ns));
    assert_eq!((prompt.nonce.to_vec(), prompt.sequence), (request.nonce.clone(), 1));

    // Another valid request within 10 s of the prompt, and one signed by a key that is not the vehicle's.
    publisher.put(show_request(&grant_id, &key, &signing, 2).0).wait().expect("put");
    publisher.put(show_request(&grant_id, &key, &SigningKey::from_bytes(&[0x44; 32]), 3).0).wait().expect("put");
    wait_for("both refusals", || stats(sender).show_requests_refused == 2);
    assert_eq!((rejections(sender, "show_too_frequent"), rejections(sender, "show_forged")), (1, 1));
    assert_eq!(rejections(sender, "show_stale"), 0);
    assert_eq!(stats(sender).prompts_shown, 1);
    assert!(heard.try_recv().is_err(), "nothing else was prompted");

    assert_eq!(unsafe { rdzv_sender_close(sender, error.as_mut_ptr(), error.len()) }, 0);
    drop(context);
}
