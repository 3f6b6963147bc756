//! The IMU pipeline (`shared_proto.imu`): raw phone samples to what a live phone sends.
//!
//! raw samples -> units and sign ([`samples`]) -> checks ([`checks`]) -> boot clock to UTC ([`clock`])
//! -> 100 Hz UTC grid ([`grid`]) -> causal low-pass ([`filter`]), joined by [`pipeline::ImuPipeline`].
//! Every stage is causal; pure (no I/O).

pub mod checks;
pub mod clock;
pub mod filter;
pub mod grid;
pub mod motion;
pub mod pipeline;
pub mod recording;
pub mod samples;
pub mod stats;
