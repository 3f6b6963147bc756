//! The C ABI (cargo feature `ffi`): what a Kotlin (JNA), Swift or C app calls. Declared in
//! `include/rendezvous_phone_core.h`; every function is documented there too.
//!
//! Conventions: strings are NUL-terminated UTF-8; arrays are pointer + count (vectors interleaved
//! x0, y0, z0, x1, ...); a function that can fail returns a negative number (or NULL) and writes a one-line
//! reason into the caller's `error` buffer when one is given. A sender handle is used from one app thread;
//! the match and show callbacks are called on a Zenoh thread and must return quickly. Nothing here panics
//! across the boundary: a panic inside becomes an error return.

use std::ffi::{c_char, c_void, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::Duration;

use crate::consent::DeviceKey;
use crate::contract::{MAX_SHOW_BEATS, SHOW_NONCE_BYTES};
use crate::imu::samples::{AndroidSample, CoreMotionSample};
use crate::phone::{Phone, PhoneOptions};
use crate::proto::MatchResult;
use crate::show::ShowPrompt;
use crate::text::{ticket_from_text, vehicle_key_from_text};
use crate::transport::{now_utc_ns, PhoneSender, TransportOptions};

/// A verified match result, as the callback receives it.
#[repr(C)]
pub struct RdzvMatch {
    /// `rendezvous.v1.Decision`: 1 match, 2 uncertain, 3 insufficient motion, 4 not visible.
    pub decision: i32,
    pub track_id: i64,
    /// Probability in [0, 1] that `track_id` is the rider.
    pub confidence: f32,
    /// The matched window, UTC ns.
    pub window_start_utc_ns: i64,
    pub window_end_utc_ns: i64,
    /// Strictly increasing per grant.
    pub sequence: u64,
}

/// `RDZV_MAX_SHOW_BEATS` of the header: the beats a prompt can carry.
pub const RDZV_MAX_SHOW_BEATS: usize = 8;
const _: () = assert!(RDZV_MAX_SHOW_BEATS == MAX_SHOW_BEATS, "the header's beat array holds every beat of a request");

/// A verified, fresh show request of the granted vehicle, as the show callback receives it: tell the rider
/// `text` and pulse haptics and the screen at each of the `beat_count` first `beat_utc_ns`.
#[repr(C)]
pub struct RdzvShowPrompt {
    /// `rendezvous.v1.GestureKind`: 1 raise, 2 shake.
    pub gesture: i32,
    /// What to tell the rider, NUL-terminated UTF-8 (`phone_sdk.show.PROMPT_TEXT`); valid during the call only.
    pub text: *const c_char,
    /// 1 to `RDZV_MAX_SHOW_BEATS`.
    pub beat_count: u32,
    /// The beats, UTC ns (the first `beat_count` are set, the rest 0).
    pub beat_utc_ns: [i64; RDZV_MAX_SHOW_BEATS],
    /// The first beat, UTC ns.
    pub start_utc_ns: i64,
    /// After this the vehicle no longer counts an answer, UTC ns.
    pub deadline_utc_ns: i64,
    /// The request's 16 fresh bytes (prompted once per nonce).
    pub nonce: [u8; SHOW_NONCE_BYTES],
    /// Strictly increasing per grant.
    pub sequence: u64,
    /// When the core handed the prompt to the app, UTC ns.
    pub shown_utc_ns: i64,
}

/// What the sender did so far.
#[repr(C)]
pub struct RdzvStats {
    pub batches_sent: u64,
    pub payload_bytes_sent: u64,
    pub clock_replies: u64,
    pub matches_delivered: u64,
    /// Results from the match key that were refused (forged, stale, for another grant, ...).
    pub matches_refused: u64,
    pub prompts_shown: u64,
    /// Show requests that were not prompted (forged, replayed, stale, too frequent, ...; by reason:
    /// [`rdzv_sender_rejection_count`] of `show_<reason>`).
    pub show_requests_refused: u64,
}

/// `callback(context, match)`: called on a Zenoh thread for each verified, fresh result.
pub type RdzvMatchCallback = Option<extern "C" fn(context: *mut c_void, result: *const RdzvMatch)>;

/// `callback(context, prompt)`: called on a Zenoh thread for each show request prompted.
pub type RdzvShowCallback = Option<extern "C" fn(context: *mut c_void, prompt: *const RdzvShowPrompt)>;

/// The handle an app holds (opaque in C).
pub struct RdzvSender(PhoneSender);

struct Context(*mut c_void);
// The app promises the context may be used from Zenoh's threads (the header says so).
unsafe impl Send for Context {}
unsafe impl Sync for Context {}

/// `text` (cut to fit) and a NUL into the caller's buffer of `out_len` bytes; nothing for a NULL buffer.
fn write_c_string(out: *mut c_char, out_len: usize, text: &str) {
    if out.is_null() || out_len == 0 {
        return;
    }
    let bytes = text.as_bytes();
    let n = bytes.len().min(out_len - 1);
    // SAFETY: the caller gave a writable buffer of out_len bytes.
    unsafe {
        std::ptr::copy_nonoverlapping(bytes.as_ptr(), out.cast::<u8>(), n);
        *out.add(n) = 0;
    }
}

unsafe fn text<'a>(pointer: *const c_char, what: &str) -> Result<&'a str, String> {
    if pointer.is_null() {
        return Err(format!("{what} is NULL"));
    }
    CStr::from_ptr(pointer).to_str().map_err(|_| format!("{what} is not UTF-8"))
}

unsafe fn optional_text<'a>(pointer: *const c_char, what: &str) -> Result<Option<&'a str>, String> {
    if pointer.is_null() {
        Ok(None)
    } else {
        text(pointer, what).map(Some)
    }
}

fn guarded<T>(error: *mut c_char, error_len: usize, failed: T, body: impl FnOnce() -> Result<T, String>) -> T {
    match catch_unwind(AssertUnwindSafe(body)) {
        Ok(Ok(value)) => value,
        Ok(Err(reason)) => {
            write_c_string(error, error_len, &reason);
            failed
        }
        Err(_) => {
            write_c_string(error, error_len, "internal error (a panic in the phone core)");
            failed
        }
    }
}

/// A fresh ride key: its 32 private bytes into `out_private`, its public key into `out_public`.
///
/// # Safety
/// Both pointers must be writable for 32 bytes.
#[no_mangle]
pub unsafe extern "C" fn rdzv_ride_key_generate(out_private: *mut u8, out_public: *mut u8) -> i32 {
    if out_private.is_null() || out_public.is_null() {
        return -1;
    }
    let key = DeviceKey::generate();
    std::ptr::copy_nonoverlapping(key.private_bytes().as_ptr(), out_private, 32);
    std::ptr::copy_nonoverlapping(key.public_bytes().as_ptr(), out_public, 32);
    0
}

/// `function(context, prompt)` with `prompt` as the C struct (its text and arrays live for the call).
fn call_show(function: extern "C" fn(*mut c_void, *const RdzvShowPrompt), context: *mut c_void, prompt: &ShowPrompt) {
    let text = CString::new(prompt.text()).expect("the prompt texts hold no NUL");
    let mut beat_utc_ns = [0; RDZV_MAX_SHOW_BEATS];
    let beats = prompt.beat_utc_ns();
    beat_utc_ns[..beats.len()].copy_from_slice(&beats);
    let mut nonce = [0; SHOW_NONCE_BYTES];
    nonce.copy_from_slice(&prompt.nonce);
    let raw = RdzvShowPrompt {
        gesture: prompt.gesture as i32,
        text: text.as_ptr(),
        beat_count: beats.len() as u32,
        beat_utc_ns,
        start_utc_ns: prompt.start_utc_ns,
        deadline_utc_ns: prompt.deadline_utc_ns,
        nonce,
        sequence: prompt.sequence,
        shown_utc_ns: prompt.shown_utc_ns,
    };
    function(context, &raw);
}

/// Sign a grant valid from now for `validity_minutes` and start streaming over Zenoh; NULL on failure.
/// `on_match` and `on_show` (either may be NULL) are called with `context` on a Zenoh thread.
///
/// # Safety
/// Strings NUL-terminated (`connect`, `listen` may be NULL), `ride_key` 32 readable bytes, `error` writable
/// for `error_len` bytes (or NULL), and `context` usable from any thread until [`rdzv_sender_close`].
#[no_mangle]
pub unsafe extern "C" fn rdzv_sender_start(
    ride_id: *const c_char,
    vehicle_key: *const c_char,
    ride_key: *const u8,
    ticket: *const c_char,
    mode: *const c_char,
    connect: *const c_char,
    listen: *const c_char,
    validity_minutes: f64,
    on_match: RdzvMatchCallback,
    on_show: RdzvShowCallback,
    context: *mut c_void,
    error: *mut c_char,
    error_len: usize,
) -> *mut RdzvSender {
    guarded(error, error_len, std::ptr::null_mut(), || {
        let ride_id = text(ride_id, "ride_id")?;
        let vehicle =
            vehicle_key_from_text(text(vehicle_key, "vehicle_key")?).map_err(|e| format!("vehicle key: {e}"))?;
        let ticket = ticket_from_text(text(ticket, "ticket")?).map_err(|e| format!("ticket: {e}"))?;
        if ride_key.is_null() {
            return Err("ride_key is NULL".into());
        }
        let device_key = DeviceKey::from_private_bytes(std::slice::from_raw_parts(ride_key, 32)).map_err(|e| e.0)?;
        let mut transport = TransportOptions::default();
        if let Some(mode) = optional_text(mode, "mode")? {
            transport.mode = mode.to_owned();
        }
        transport.connect.extend(optional_text(connect, "connect")?.map(str::to_owned));
        transport.listen.extend(optional_text(listen, "listen")?.map(str::to_owned));
        let mut options = PhoneOptions::new(ride_id, vehicle, device_key, ticket);
        options.validity_ns = (validity_minutes * 60e9).round() as i64;
        let phone = Phone::new(options, now_utc_ns()).map_err(|e| e.to_string())?;
        let match_callback = on_match.map(|function| {
            let context = Context(context);
            Box::new(move |result: MatchResult| {
                let notice = RdzvMatch {
                    decision: result.decision,
                    track_id: result.track_id,
                    confidence: result.confidence,
                    window_start_utc_ns: result.window_start_utc_ns,
                    window_end_utc_ns: result.window_end_utc_ns,
                    sequence: result.sequence,
                };
                let context = &context;
                function(context.0, &notice);
            }) as crate::transport::MatchCallback
        });
        let show_callback = on_show.map(|function| {
            let context = Context(context);
            Box::new(move |prompt: ShowPrompt| {
                let context = &context;
                call_show(function, context.0, &prompt);
            }) as crate::transport::ShowCallback
        });
        let callbacks = crate::transport::Callbacks { on_match: match_callback, on_show: show_callback };
        let sender = PhoneSender::start(phone, &transport, callbacks).map_err(|e| format!("zenoh: {e}"))?;
        Ok(Box::into_raw(Box::new(RdzvSender(sender))))
    })
}

unsafe fn rows<'a>(pointer: *const f64, count: usize, what: &str) -> Result<&'a [[f64; 3]], String> {
    if pointer.is_null() {
        return Err(format!("{what} is NULL"));
    }
    Ok(std::slice::from_raw_parts(pointer.cast::<[f64; 3]>(), count))
}

/// Push `count` CMDeviceMotion-like samples: `seconds_since_boot` [count], `user_acceleration_g` and
/// `rotation_rate_radps` [count * 3], `received_utc_ns` [count] or NULL (= now for every sample). Returns the
/// number of batches sent, or -1 (reason in `error`).
///
/// # Safety
/// `sender` from [`rdzv_sender_start`]; arrays readable for the sizes above.
#[no_mangle]
pub unsafe extern "C" fn rdzv_sender_push_core_motion(
    sender: *mut RdzvSender,
    count: usize,
    seconds_since_boot: *const f64,
    user_acceleration_g: *const f64,
    rotation_rate_radps: *const f64,
    received_utc_ns: *const i64,
    error: *mut c_char,
    error_len: usize,
) -> i32 {
    guarded(error, error_len, -1, || {
        let sender = sender.as_ref().ok_or("sender is NULL")?;
        if seconds_since_boot.is_null() {
            return Err("seconds_since_boot is NULL".into());
        }
        let seconds = std::slice::from_raw_parts(seconds_since_boot, count);
        let (user, rotation) = (
            rows(user_acceleration_g, count, "user_acceleration_g")?,
            rows(rotation_rate_radps, count, "rotation_rate_radps")?,
        );
        let samples: Vec<CoreMotionSample> = (0..count)
            .map(|i| CoreMotionSample {
                seconds_since_boot: seconds[i],
                user_acceleration_g: user[i],
                rotation_rate_radps: rotation[i],
            })
            .collect();
        let received = receipts(received_utc_ns, count);
        let sent = sender.0.push_core_motion(&samples, Some(&received), None).map_err(|e| e.to_string())?;
        Ok(sent as i32)
    })
}

/// Push `count` Android-like samples: `elapsed_realtime_ns` [count], `linear_acceleration_mps2` and
/// `gyroscope_radps` [count * 3], `received_utc_ns` [count] or NULL (= now). Returns batches sent, or -1.
///
/// # Safety
/// As [`rdzv_sender_push_core_motion`].
#[no_mangle]
pub unsafe extern "C" fn rdzv_sender_push_android(
    sender: *mut RdzvSender,
    count: usize,
    elapsed_realtime_ns: *const i64,
    linear_acceleration_mps2: *const f64,
    gyroscope_radps: *const f64,
    received_utc_ns: *const i64,
    error: *mut c_char,
    error_len: usize,
) -> i32 {
    guarded(error, error_len, -1, || {
        let sender = sender.as_ref().ok_or("sender is NULL")?;
        if elapsed_realtime_ns.is_null() {
            return Err("elapsed_realtime_ns is NULL".into());
        }
        let elapsed = std::slice::from_raw_parts(elapsed_realtime_ns, count);
        let (linear, gyroscope) = (
            rows(linear_acceleration_mps2, count, "linear_acceleration_mps2")?,
            rows(gyroscope_radps, count, "gyroscope_radps")?,
        );
        let samples: Vec<AndroidSample> = (0..count)
            .map(|i| AndroidSample {
                elapsed_realtime_ns: elapsed[i],
                linear_acceleration_mps2: linear[i],
                gyroscope_radps: gyroscope[i],
            })
            .collect();
        let received = receipts(received_utc_ns, count);
        let sent = sender.0.push_android(&samples, Some(&received)).map_err(|e| e.to_string())?;
        Ok(sent as i32)
    })
}

unsafe fn receipts(received_utc_ns: *const i64, count: usize) -> Vec<i64> {
    if received_utc_ns.is_null() {
        vec![now_utc_ns(); count]
    } else {
        std::slice::from_raw_parts(received_utc_ns, count).to_vec()
    }
}

/// Wait up to `timeout_s` for a vehicle to subscribe to the stream: 1 if one did, 0 if not, -1 on error.
///
/// # Safety
/// `sender` from [`rdzv_sender_start`].
#[no_mangle]
pub unsafe extern "C" fn rdzv_sender_wait_for_subscriber(sender: *mut RdzvSender, timeout_s: f64) -> i32 {
    guarded(std::ptr::null_mut(), 0, -1, || {
        let sender = sender.as_ref().ok_or("sender is NULL")?;
        Ok(i32::from(sender.0.wait_for_subscriber(Duration::from_secs_f64(timeout_s.max(0.0)))))
    })
}

/// The grant id as 32 lowercase hex characters and a NUL into `out` (at least 33 bytes); 0, or -1.
///
/// # Safety
/// `sender` from [`rdzv_sender_start`], `out` writable for `out_len` bytes.
#[no_mangle]
pub unsafe extern "C" fn rdzv_sender_grant_id(sender: *mut RdzvSender, out: *mut c_char, out_len: usize) -> i32 {
    guarded(std::ptr::null_mut(), 0, -1, || {
        let sender = sender.as_ref().ok_or("sender is NULL")?;
        if out_len < 33 {
            return Err("out is shorter than 33 bytes".into());
        }
        write_c_string(out, out_len, &sender.0.grant_id_hex());
        Ok(0)
    })
}

/// Fill `out` with what the sender did so far; 0, or -1.
///
/// # Safety
/// `sender` from [`rdzv_sender_start`], `out` writable.
#[no_mangle]
pub unsafe extern "C" fn rdzv_sender_stats(sender: *mut RdzvSender, out: *mut RdzvStats) -> i32 {
    guarded(std::ptr::null_mut(), 0, -1, || {
        let sender = sender.as_ref().ok_or("sender is NULL")?;
        let out = out.as_mut().ok_or("out is NULL")?;
        let stats = sender.0.stats();
        let refused = |prefix: &str| -> u64 {
            stats.rejections.iter().filter(|(reason, _)| reason.starts_with(prefix)).map(|(_, n)| n).sum()
        };
        *out = RdzvStats {
            batches_sent: stats.batches_sent,
            payload_bytes_sent: stats.payload_bytes_sent,
            clock_replies: stats.clock_replies,
            matches_delivered: stats.matches_delivered,
            matches_refused: refused("match_"),
            prompts_shown: stats.prompts_shown,
            show_requests_refused: refused("show_"),
        };
        Ok(0)
    })
}

/// How many times the core refused something for `reason` (`show_forged`, `show_too_frequent`, `match_stale`,
/// `clock_probe_unsealed`, `non_finite`, ...: the names of `phone_sdk`'s counters); 0 for a reason never
/// counted, -1 on error.
///
/// # Safety
/// `sender` from [`rdzv_sender_start`], `reason` NUL-terminated.
#[no_mangle]
pub unsafe extern "C" fn rdzv_sender_rejection_count(sender: *mut RdzvSender, reason: *const c_char) -> i64 {
    guarded(std::ptr::null_mut(), 0, -1, || {
        let sender = sender.as_ref().ok_or("sender is NULL")?;
        let reason = text(reason, "reason")?;
        Ok(sender.0.rejections().get(reason).map_or(0, |&count| i64::try_from(count).unwrap_or(i64::MAX)))
    })
}

/// Withdraw the grant (the vehicle deletes what it holds); 0, or -1.
///
/// # Safety
/// `sender` from [`rdzv_sender_start`].
#[no_mangle]
pub unsafe extern "C" fn rdzv_sender_revoke(sender: *mut RdzvSender, error: *mut c_char, error_len: usize) -> i32 {
    guarded(error, error_len, -1, || {
        let sender = sender.as_ref().ok_or("sender is NULL")?;
        sender.0.revoke().map_err(|e| e.to_string())?;
        Ok(0)
    })
}

/// Send the pending partial batch, close the session and free the sender (NULL is a no-op); 0, or -1
/// (the sender is freed either way).
///
/// # Safety
/// `sender` from [`rdzv_sender_start`], not used afterwards.
#[no_mangle]
pub unsafe extern "C" fn rdzv_sender_close(sender: *mut RdzvSender, error: *mut c_char, error_len: usize) -> i32 {
    if sender.is_null() {
        return 0;
    }
    let sender = Box::from_raw(sender);
    guarded(error, error_len, -1, move || sender.0.close().map(|_| 0).map_err(|e| e.to_string()))
}
