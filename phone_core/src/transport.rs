//! The Zenoh adapter (cargo feature `transport`): a [`Phone`] on a Zenoh session, as `phone_sdk.sender`
//! puts one there, with the session settings of `shared_proto.zenoh_config`.
//!
//! [`PhoneSender::start`] opens the session (peer or client mode, explicit endpoints, no multicast scouting),
//! serves the sealed grant from a queryable on `grant/{grant_id}` and puts it there, declares the liveliness
//! token `alive/{grant_id}`, answers sealed clock probes on `clock/{grant_id}`, serves the history from a
//! queryable on `imu/{grant_id}`, and delivers verified match results from `match/{grant_id}` and gesture
//! prompts from `show/{grant_id}` to the app's callbacks. Pushed samples become sealed batches put on `imu/{grant_id}` (congestion control BLOCK, express).
//!
//! Threading: Zenoh runs its own threads; its callbacks take the phone's lock briefly and call the app's
//! `on_match` and `on_show` outside it. `push_*` may be called from any one app thread.

use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::CongestionControl;
use zenoh::query::{Query, Queryable};
use zenoh::sample::Sample;
use zenoh::{Config, Session, Wait};

use crate::contract::MAX_MESSAGE_BYTES;
use crate::imu::checks::InputError;
use crate::imu::samples::{AndroidSample, CoreMotionSample};
use crate::phone::{Phone, PhoneStats, Pushed};
use crate::proto::MatchResult;
use crate::show::ShowPrompt;

/// Bytes: the largest message a session sends or reassembles (1 MiB, as `shared_proto.zenoh_config`).
pub const MAX_ZENOH_MESSAGE_BYTES: usize = 1 << 20;

/// How the session connects (`shared_proto.zenoh_config.session_config`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TransportOptions {
    /// `peer` or `client` (a phone behind a router).
    pub mode: String,
    /// Endpoints to listen on, e.g. `tcp/127.0.0.1:7447`; none: a peer listens on `tcp/127.0.0.1:0`
    /// (loopback, a free port) instead of Zenoh's every-interface default, a client on nothing.
    pub listen: Vec<String>,
    /// Endpoints to connect to.
    pub connect: Vec<String>,
    /// ms: link lease, a vanished peer is noticed within about this long.
    pub lease_ms: u64,
}

impl Default for TransportOptions {
    fn default() -> TransportOptions {
        TransportOptions { mode: "peer".into(), listen: Vec::new(), connect: Vec::new(), lease_ms: 2000 }
    }
}

fn json_list(items: &[String]) -> String {
    serde_json::Value::from(items.to_vec()).to_string()
}

/// The Zenoh config of `options` with the project's settings: no multicast scouting, the lease, a 1 s open
/// timeout, and no message over [`MAX_ZENOH_MESSAGE_BYTES`] sent or reassembled.
pub fn session_config(options: &TransportOptions) -> zenoh::Result<Config> {
    let mut config = Config::default();
    config.insert_json5("mode", &serde_json::Value::from(options.mode.clone()).to_string())?;
    let listen = if options.listen.is_empty() && options.mode == "peer" {
        vec!["tcp/127.0.0.1:0".to_owned()]
    } else {
        options.listen.clone()
    };
    config.insert_json5("listen/endpoints", &json_list(&listen))?;
    if !options.connect.is_empty() {
        config.insert_json5("connect/endpoints", &json_list(&options.connect))?;
    }
    config.insert_json5("scouting/multicast/enabled", "false")?;
    config.insert_json5("transport/link/tx/lease", &options.lease_ms.to_string())?;
    config.insert_json5("transport/unicast/open_timeout", "1000")?;
    config.insert_json5("transport/link/rx/max_message_size", &MAX_ZENOH_MESSAGE_BYTES.to_string())?;
    let size_filter = serde_json::json!([{
        "flows": ["egress"],
        "messages": ["put", "delete", "query", "reply"],
        "key_exprs": ["**"],
        "size_limit": MAX_ZENOH_MESSAGE_BYTES,
    }]);
    config.insert_json5("low_pass_filter", &size_filter.to_string())?;
    Ok(config)
}

/// The phone's UTC clock, ns (its wall clock).
pub fn now_utc_ns() -> i64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |since| since.as_nanos() as i64)
}

/// `on_match(result)`: each MatchResult the granted vehicle signed for this grant, fresher than the last.
/// Called on a Zenoh thread: return quickly.
pub type MatchCallback = Box<dyn Fn(MatchResult) + Send + Sync>;

/// `on_show(prompt)`: each gesture prompt the granted vehicle asked for, verified and fresh, at most one per
/// `show_min_interval_ns`: show it and pulse at `prompt.beat_utc_ns()`. Called on a Zenoh thread: return quickly.
pub type ShowCallback = Box<dyn Fn(ShowPrompt) + Send + Sync>;

/// What the app hears from the vehicle.
#[derive(Default)]
pub struct Callbacks {
    pub on_match: Option<MatchCallback>,
    pub on_show: Option<ShowCallback>,
}

struct Shared {
    phone: Mutex<Phone>,
    callbacks: Callbacks,
}

impl Shared {
    fn phone(&self) -> MutexGuard<'_, Phone> {
        // A panic on another thread left the state as it was between two whole steps: keep going.
        self.phone.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
    }
}

/// A started phone: owns its Zenoh session until [`close`](Self::close).
pub struct PhoneSender {
    shared: Arc<Shared>,
    session: Session,
    imu: Publisher<'static>,
    grant: Publisher<'static>,
    queryables: Vec<Queryable<()>>,
    subscribers: Vec<Subscriber<()>>,
    token: LivelinessToken,
}

fn reply_all(query: &Query, key: &str, payloads: Vec<Vec<u8>>) {
    for payload in payloads {
        // A peer that went away mid-reply is no error of ours.
        let _ = query.reply(key.to_owned(), payload).wait();
    }
}

impl PhoneSender {
    /// Open the session, declare the grant's keys and put the sealed grant.
    pub fn start(phone: Phone, transport: &TransportOptions, callbacks: Callbacks) -> zenoh::Result<PhoneSender> {
        let keys = phone.keys.clone();
        let session = zenoh::open(session_config(transport)?).wait()?;
        let shared = Arc::new(Shared { phone: Mutex::new(phone), callbacks });
        let grant_queryable = {
            let (shared, key) = (shared.clone(), keys.grant.clone());
            session
                .declare_queryable(keys.grant.clone())
                .callback(move |query| {
                    let payloads = shared.phone().consent_replies().into_iter().map(<[u8]>::to_vec).collect();
                    reply_all(&query, &key, payloads);
                })
                .wait()?
        };
        let history_queryable = {
            let (shared, key) = (shared.clone(), keys.imu.clone());
            session
                .declare_queryable(keys.imu.clone())
                .callback(move |query| {
                    let payloads = shared.phone().history();
                    reply_all(&query, &key, payloads);
                })
                .wait()?
        };
        let clock_queryable = {
            let (shared, key) = (shared.clone(), keys.clock.clone());
            session
                .declare_queryable(keys.clock.clone())
                .callback(move |query| {
                    let receive_utc_ns = now_utc_ns();
                    let payload = query.payload().map(|payload| payload.to_bytes().into_owned()).unwrap_or_default();
                    let reply = shared.phone().answer_clock_probe(&payload, receive_utc_ns, now_utc_ns());
                    reply_all(&query, &key, reply.into_iter().collect());
                })
                .wait()?
        };
        let match_subscriber = {
            let shared = shared.clone();
            session
                .declare_subscriber(keys.matches.clone())
                .callback(move |sample: Sample| {
                    if sample.payload().len() > MAX_MESSAGE_BYTES {
                        *shared.phone().stats.rejections.entry("match_too_large".into()).or_insert(0) += 1;
                        return;
                    }
                    let accepted = shared.phone().accept_match(&sample.payload().to_bytes());
                    if let (Ok(result), Some(on_match)) = (accepted, &shared.callbacks.on_match) {
                        on_match(result);
                    }
                })
                .wait()?
        };
        let show_subscriber = {
            let shared = shared.clone();
            session
                .declare_subscriber(keys.show.clone())
                .callback(move |sample: Sample| {
                    // An oversized payload is refused inside (malformed), as in Python.
                    let accepted = shared.phone().accept_show(&sample.payload().to_bytes(), now_utc_ns());
                    if let (Ok(prompt), Some(on_show)) = (accepted, &shared.callbacks.on_show) {
                        on_show(prompt);
                    }
                })
                .wait()?
        };
        let token = session.liveliness().declare_token(keys.alive.clone()).wait()?;
        let imu = session
            .declare_publisher(keys.imu.clone())
            .congestion_control(CongestionControl::Block)
            .express(true)
            .wait()?;
        let grant =
            session.declare_publisher(keys.grant.clone()).congestion_control(CongestionControl::Block).wait()?;
        let consent = shared.phone().consent_replies()[0].to_vec();
        grant.put(consent).wait()?;
        Ok(PhoneSender {
            shared,
            session,
            imu,
            grant,
            queryables: vec![grant_queryable, history_queryable, clock_queryable],
            subscribers: vec![match_subscriber, show_subscriber],
            token,
        })
    }

    fn put(&self, pushed: Result<Pushed, InputError>) -> Result<usize, InputError> {
        let batches = pushed?.batches;
        for payload in &batches {
            // Put outside the phone's lock: a blocking put never holds up Zenoh's callbacks.
            if self.imu.put(payload.clone()).wait().is_err() {
                *self.shared.phone().stats.rejections.entry("imu_put_failed".into()).or_insert(0) += 1;
            }
        }
        Ok(batches.len())
    }

    /// Push CMDeviceMotion-like samples; returns the number of batches sent.
    pub fn push_core_motion(
        &self,
        samples: &[CoreMotionSample],
        received_utc_ns: Option<&[i64]>,
        gravity_g: Option<&[[f64; 3]]>,
    ) -> Result<usize, InputError> {
        let pushed = self.shared.phone().push_core_motion(samples, received_utc_ns, gravity_g);
        self.put(pushed)
    }

    /// Push Android-like samples; returns the number of batches sent.
    pub fn push_android(
        &self,
        samples: &[AndroidSample],
        received_utc_ns: Option<&[i64]>,
    ) -> Result<usize, InputError> {
        let pushed = self.shared.phone().push_android(samples, received_utc_ns);
        self.put(pushed)
    }

    /// Block until something subscribes to this grant's batches (or the timeout); true if so.
    pub fn wait_for_subscriber(&self, timeout: Duration) -> bool {
        let deadline = Instant::now() + timeout;
        loop {
            if self.imu.matching_status().wait().is_ok_and(|status| status.matching()) {
                return true;
            }
            if Instant::now() >= deadline {
                return false;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Withdraw the grant: put the sealed revocation (served beside the grant from then on).
    pub fn revoke(&self) -> zenoh::Result<()> {
        let revocation = self.shared.phone().revoke(now_utc_ns()).map_err(|error| error.0)?;
        if let Some(message) = revocation {
            self.grant.put(message).wait()?;
        }
        Ok(())
    }

    /// What the phone did so far.
    pub fn stats(&self) -> PhoneStats {
        self.shared.phone().stats.clone()
    }

    /// The grant's id, hex (its keys' last chunk).
    pub fn grant_id_hex(&self) -> String {
        self.shared.phone().grant.grant_id.hex()
    }

    /// The imu key of this grant.
    pub fn imu_key(&self) -> String {
        self.shared.phone().keys.imu.clone()
    }

    /// Everything refused so far, by reason ([`Phone::rejections`]).
    pub fn rejections(&self) -> std::collections::BTreeMap<String, u64> {
        self.shared.phone().rejections()
    }

    /// Send the pending partial batch, undeclare everything and close the session.
    pub fn close(self) -> zenoh::Result<PhoneStats> {
        let last = self.shared.phone().finish();
        for payload in last {
            self.imu.put(payload).wait()?;
        }
        for queryable in self.queryables {
            queryable.undeclare().wait()?;
        }
        for subscriber in self.subscribers {
            subscriber.undeclare().wait()?;
        }
        self.token.undeclare().wait()?;
        self.imu.undeclare().wait()?;
        self.grant.undeclare().wait()?;
        self.session.close().wait()?;
        let stats = self.shared.phone().stats.clone();
        Ok(stats)
    }
}
