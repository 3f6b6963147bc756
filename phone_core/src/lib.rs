//! The Rendezvous phone core: what `phone_sdk` does from samples to the wire, byte for byte the contract of
//! `shared_proto` (docs/protocol.md), for rider apps in Swift and Kotlin.
//!
//! Everything here is pure (no I/O, no threads, no clocks read): the IMU pipeline ([`imu`]), the batch codec
//! and batcher ([`batch`]), consent ([`consent`]), sealing ([`sealing`]), the match-result gate
//! ([`match_gate`]), clock replies ([`clock_reply`]), the history for a late vehicle ([`history`]), show requests ([`show`])
//! and the motion rule ([`imu::motion`]), joined by [`phone::Phone`]. The Zenoh adapter is `transport`, behind the cargo
//! feature of that name; the C ABI is `ffi` (feature `ffi`).

pub mod batch;
pub mod clock_reply;
pub mod consent;
pub mod contract;
#[cfg(feature = "ffi")]
pub mod ffi;
pub mod fields;
pub mod grant_id;
mod hex;
pub mod history;
pub mod imu;
pub mod keys;
pub mod match_gate;
pub mod phone;
pub mod proto;
mod random;
pub mod sealing;
pub mod show;
pub mod text;
#[cfg(feature = "transport")]
pub mod transport;
