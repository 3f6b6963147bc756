//! `cargo run --features ffi --example ffi_layout`: the C ABI's structs as Rust lays them out, one JSON line of
//! `{struct: {"size": bytes, "fields": {field: [offset, size]}}}` (bytes). `tests/phone_core/test_c_header.py` compares it with
//! the same structs compiled by a C compiler from `include/rendezvous_phone_core.h`, so the header the Swift and
//! C callers read cannot drift from `src/ffi.rs`.

use std::mem::{offset_of, size_of};

use rendezvous_phone_core::ffi::{RdzvMatch, RdzvShowPrompt, RdzvStats};
use serde_json::json;

/// Bytes of the field that `field` reads (never called: only its type counts).
fn field_size<T, F>(_field: fn(&T) -> &F) -> usize {
    size_of::<F>()
}

macro_rules! layout {
    ($type:ty, $($field:ident),+) => {
        json!({
            "size": size_of::<$type>(),
            "fields": {$(stringify!($field): [offset_of!($type, $field), field_size(|s: &$type| &s.$field)]),+},
        })
    };
}

fn main() {
    let layouts = json!({
        "RdzvMatch": layout!(RdzvMatch, decision, track_id, confidence, window_start_utc_ns, window_end_utc_ns, sequence),
        "RdzvShowPrompt": layout!(
            RdzvShowPrompt,
            gesture,
            text,
            beat_count,
            beat_utc_ns,
            start_utc_ns,
            deadline_utc_ns,
            nonce,
            sequence,
            shown_utc_ns
        ),
        "RdzvStats": layout!(
            RdzvStats,
            batches_sent,
            payload_bytes_sent,
            clock_replies,
            matches_delivered,
            matches_refused,
            prompts_shown,
            show_requests_refused
        ),
    });
    println!("{layouts}");
}
