//! The phone end of one grant as a pure state machine (`phone_sdk.sender.PhoneSender` without Zenoh): it
//! signs the grant, turns pushed samples into sealed batches, keeps the history, answers clock probes,
//! gates match results and revokes. A transport (the `transport` feature's Zenoh adapter, or an app's own)
//! moves its bytes; nothing here does I/O or reads a clock: every time is passed in (UTC ns).

use std::collections::BTreeMap;

use prost::Message;

use crate::batch::{Batcher, BATCH_SAMPLES};
use crate::clock_reply::answer_clock_probe;
use crate::consent::{create_grant, create_revocation, ConsentError, DeviceKey, Grant};
use crate::contract::MAX_MESSAGE_BYTES;
use crate::fields::Fields;
use crate::history::{History, DEFAULT_HISTORY_NS};
use crate::imu::checks::InputError;
use crate::imu::grid::UniformImuSeries;
use crate::imu::motion::{MotionMonitor, MotionStatus};
use crate::imu::pipeline::{ImuPipeline, PipelineOptions};
use crate::imu::samples::{AndroidSample, CoreMotionSample};
use crate::keys::{grant_key, KeyKind};
use crate::match_gate::{MatchRejection, MatchResultGate};
use crate::proto::{MatchResult, SignedRideTicket, VehiclePublicKey};
use crate::sealing::BatchSealer;
use crate::show::{ShowPrompt, ShowRejection, ShowRequestGate, DEFAULT_MIN_PROMPT_INTERVAL_NS};

/// What a phone shares, with whom, for how long, and how it processes samples.
#[derive(Clone, Debug)]
pub struct PhoneOptions {
    /// The booking's ride id.
    pub ride_id: String,
    /// The one vehicle allowed to read the stream.
    pub vehicle: VehiclePublicKey,
    /// The rider's Ed25519 ride key, fresh for this ride.
    pub device_key: DeviceKey,
    /// The booking's ticket for the ride key, this ride and this vehicle.
    pub ticket: SignedRideTicket,
    pub fields: Fields,
    /// ns the grant lasts (at most 30 minutes, and never past the ticket).
    pub validity_ns: i64,
    pub pipeline: PipelineOptions,
    /// Samples per ImuBatch (40 = 400 ms).
    pub batch_samples: usize,
    /// ns of sealed stream the history serves.
    pub history_ns: i64,
    /// ns: the rider is prompted for a gesture at most once in this long.
    pub show_min_interval_ns: i64,
}

impl PhoneOptions {
    /// The defaults of `phone_sdk` (both fields, 10 minutes, 8 Hz low-pass, 40-sample batches, 10 s history).
    pub fn new(
        ride_id: &str,
        vehicle: VehiclePublicKey,
        device_key: DeviceKey,
        ticket: SignedRideTicket,
    ) -> PhoneOptions {
        PhoneOptions {
            ride_id: ride_id.to_owned(),
            vehicle,
            device_key,
            ticket,
            fields: Fields::ALL,
            validity_ns: 10 * 60 * 1_000_000_000,
            pipeline: PipelineOptions::default(),
            batch_samples: BATCH_SAMPLES,
            history_ns: DEFAULT_HISTORY_NS,
            show_min_interval_ns: DEFAULT_MIN_PROMPT_INTERVAL_NS,
        }
    }
}

/// The Zenoh key expressions of one grant.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GrantKeys {
    pub grant: String,
    pub imu: String,
    pub clock: String,
    pub matches: String,
    pub show: String,
    pub alive: String,
}

/// What the phone did, for the app and for benchmarks.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PhoneStats {
    pub batches_sent: u64,
    pub payload_bytes_sent: u64,
    pub clock_replies: u64,
    pub matches_delivered: u64,
    pub prompts_shown: u64,
    pub last_sequence_sent: Option<u64>,
    /// Messages from the network refused, by reason (`clock_probe_unsealed`, `match_stale`, ...).
    pub rejections: BTreeMap<String, u64>,
}

/// What one push produced: SealedBatch bytes to put on the imu key, and a change of the motion hint.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Pushed {
    pub batches: Vec<Vec<u8>>,
    pub motion: Option<MotionStatus>,
}

/// One grant's phone end.
#[derive(Debug, Clone)]
pub struct Phone {
    pub grant: Grant,
    pub keys: GrantKeys,
    pub pipeline: ImuPipeline,
    pub stats: PhoneStats,
    device_key: DeviceKey,
    batcher: Batcher,
    sealer: BatchSealer,
    results: MatchResultGate,
    shows: ShowRequestGate,
    history: History,
    motion: MotionMonitor,
    consent_message: Vec<u8>,
    revocation: Option<Vec<u8>>,
}

/// Why a phone could not start.
#[derive(Debug, Clone, PartialEq)]
pub enum PhoneError {
    Consent(ConsentError),
    Options(String),
}

impl std::fmt::Display for PhoneError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PhoneError::Consent(error) => error.fmt(f),
            PhoneError::Options(text) => f.write_str(text),
        }
    }
}

impl std::error::Error for PhoneError {}

impl Phone {
    /// Sign a grant valid from `now_utc_ns` and get ready to stream.
    pub fn new(options: PhoneOptions, now_utc_ns: i64) -> Result<Phone, PhoneError> {
        if options.batch_samples < 1 || options.history_ns < 0 || options.show_min_interval_ns < 0 {
            return Err(PhoneError::Options(
                "batch_samples >= 1, history_ns >= 0 and show_min_interval_ns >= 0 are required".into(),
            ));
        }
        let pipeline = ImuPipeline::new(options.pipeline).map_err(|error| PhoneError::Options(error.0))?;
        let grant = create_grant(
            &options.device_key,
            &options.ride_id,
            &options.vehicle,
            &options.ticket,
            options.fields,
            options.validity_ns,
            now_utc_ns,
        )
        .map_err(PhoneError::Consent)?;
        let key = |kind| grant_key(kind, &grant.ride_id, &grant.grant_id).expect("the ride id was checked");
        let keys = GrantKeys {
            grant: key(KeyKind::Grant),
            imu: key(KeyKind::Imu),
            clock: key(KeyKind::Clock),
            matches: key(KeyKind::Match),
            show: key(KeyKind::Show),
            alive: key(KeyKind::Alive),
        };
        let consent_message = grant.consent_message().map_err(|error| PhoneError::Consent(error.into()))?;
        Ok(Phone {
            keys,
            pipeline,
            stats: PhoneStats::default(),
            batcher: Batcher::new(
                grant.not_before_utc_ns,
                grant.fields,
                options.batch_samples,
                Some(grant.not_after_utc_ns),
            ),
            sealer: BatchSealer::new(grant.batch_key, &grant.ride_id, *grant.grant_id.as_bytes()),
            results: MatchResultGate::new(grant.clone()),
            shows: ShowRequestGate::new(grant.clone(), options.show_min_interval_ns),
            history: History::new(options.history_ns),
            motion: MotionMonitor::default(),
            device_key: options.device_key,
            consent_message,
            revocation: None,
            grant,
        })
    }

    /// Push CMDeviceMotion-like samples (`received_utc_ns`: [N] wall clock at delivery, or None with a known
    /// boot time); returns the sealed batches they complete and any change of the motion hint.
    pub fn push_core_motion(
        &mut self,
        samples: &[CoreMotionSample],
        received_utc_ns: Option<&[i64]>,
        gravity_g: Option<&[[f64; 3]]>,
    ) -> Result<Pushed, InputError> {
        let runs = self.pipeline.push_core_motion(samples, received_utc_ns, gravity_g)?;
        Ok(self.send_runs(&runs))
    }

    /// Push Android-like samples; see [`push_core_motion`](Self::push_core_motion).
    pub fn push_android(
        &mut self,
        samples: &[AndroidSample],
        received_utc_ns: Option<&[i64]>,
    ) -> Result<Pushed, InputError> {
        let runs = self.pipeline.push_android(samples, received_utc_ns)?;
        Ok(self.send_runs(&runs))
    }

    /// The partial batch pending, sealed (at the end of the stream); nothing after a revocation.
    pub fn finish(&mut self) -> Vec<Vec<u8>> {
        if self.revocation.is_some() {
            return Vec::new();
        }
        let batches = self.batcher.flush();
        batches.iter().map(|batch| self.seal(batch)).collect()
    }

    fn send_runs(&mut self, runs: &[UniformImuSeries]) -> Pushed {
        let mut pushed = Pushed::default();
        for run in runs {
            if self.revocation.is_none() {
                let batches = self.batcher.push(run);
                pushed.batches.extend(batches.iter().map(|batch| self.seal(batch)));
            }
            if let Some(status) = self.motion.push(run) {
                pushed.motion = Some(status);
            }
        }
        pushed
    }

    fn seal(&mut self, batch: &crate::proto::ImuBatch) -> Vec<u8> {
        let payload = self.sealer.seal(batch).encode_to_vec();
        self.stats.batches_sent += 1;
        self.stats.payload_bytes_sent += payload.len() as u64;
        self.stats.last_sequence_sent = Some(batch.sequence);
        self.history.remember(batch.sequence, batch.first_sample_utc_ns, payload.clone());
        payload
    }

    /// UTC ns of the grid sample that completes the pending batch (a live app may push samples in bulk until
    /// one reaches it); None before the first batch starts.
    pub fn next_completion_utc_ns(&self) -> Option<i64> {
        self.batcher.next_completion_utc_ns()
    }

    /// Everything refused so far, by reason: input samples (pipeline), grid samples outside the grant
    /// (`before_grant`, `after_grant_expiry`) and messages from the network (as `phone_sdk`'s `rejections`).
    pub fn rejections(&self) -> BTreeMap<String, u64> {
        let mut all: BTreeMap<String, u64> = self.stats.rejections.clone();
        for (reason, count) in self.pipeline.rejections() {
            *all.entry(reason.to_owned()).or_insert(0) += count;
        }
        for (reason, count) in
            [("before_grant", self.batcher.early_samples), ("after_grant_expiry", self.batcher.expired_samples)]
        {
            all.insert(reason.to_owned(), count);
        }
        all
    }

    /// What the grant queryable replies: the sealed grant, then the sealed revocation once revoked.
    pub fn consent_replies(&self) -> Vec<&[u8]> {
        std::iter::once(self.consent_message.as_slice()).chain(self.revocation.as_deref()).collect()
    }

    /// The SealedBatch bytes the history queryable serves now, oldest first.
    pub fn history(&self) -> Vec<Vec<u8>> {
        self.history.batches().map(<[u8]>::to_vec).collect()
    }

    fn refuse(&mut self, reason: String) {
        *self.stats.rejections.entry(reason).or_insert(0) += 1;
    }

    /// The sealed ClockReply to a probe (t2 = `receive_utc_ns`, t3 = `send_utc_ns`); None (counted) for
    /// anything not a probe of this grant's vehicle, and always None after a revocation.
    pub fn answer_clock_probe(&mut self, payload: &[u8], receive_utc_ns: i64, send_utc_ns: i64) -> Option<Vec<u8>> {
        if self.revocation.is_some() {
            return None;
        }
        if payload.len() > MAX_MESSAGE_BYTES {
            self.refuse("clock_probe_malformed".into());
            return None;
        }
        match answer_clock_probe(&self.grant, payload, receive_utc_ns, send_utc_ns) {
            Ok(reply) => {
                self.stats.clock_replies += 1;
                Some(reply)
            }
            Err(_) => {
                self.refuse("clock_probe_unsealed".into());
                None
            }
        }
    }

    /// A result from the match key: delivered (fresh, verified) or refused and counted as `match_<reason>`.
    pub fn accept_match(&mut self, payload: &[u8]) -> Result<MatchResult, MatchRejection> {
        match self.results.accept(payload) {
            Ok(result) => {
                self.stats.matches_delivered += 1;
                Ok(result)
            }
            Err(rejection) => {
                self.refuse(format!("match_{rejection}"));
                Err(rejection)
            }
        }
    }

    /// A show request from the show key, received at `now_utc_ns`: the prompt to show the rider, or refused and
    /// counted as `show_<reason>` (always `revoked` after a revocation).
    pub fn accept_show(&mut self, payload: &[u8], now_utc_ns: i64) -> Result<ShowPrompt, ShowRejection> {
        let accepted = if self.revocation.is_some() {
            Err(ShowRejection::Revoked)
        } else {
            self.shows.accept(payload, now_utc_ns)
        };
        match &accepted {
            Ok(_) => self.stats.prompts_shown += 1,
            Err(rejection) => self.refuse(format!("show_{rejection}")),
        }
        accepted
    }

    /// Withdraw the grant: returns the ConsentMessage to put on the grant key; from then on the history is
    /// empty, no batch is sent and no probe answered. `None` if already revoked.
    pub fn revoke(&mut self, now_utc_ns: i64) -> Result<Option<Vec<u8>>, ConsentError> {
        if self.revocation.is_some() {
            return Ok(None);
        }
        let message = create_revocation(&self.device_key, &self.grant, now_utc_ns)?;
        self.revocation = Some(message.clone());
        self.history.clear();
        Ok(Some(message))
    }

    pub fn revoked(&self) -> bool {
        self.revocation.is_some()
    }
}
