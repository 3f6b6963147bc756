//! The last seconds of a grant's sealed batches, served to a vehicle that starts late or reconnects (one
//! reply per batch, oldest first; docs/protocol.md "History").

use std::collections::VecDeque;

/// Sealed batches whose first sample lies within `horizon_ns` of the newest one.
#[derive(Debug, Clone)]
pub struct History {
    /// ns of stream kept (10 s by default).
    pub horizon_ns: i64,
    entries: VecDeque<(u64, i64, Vec<u8>)>,
}

/// ns: the history the phone serves (10 s), enough for a 5 s window after a late start.
pub const DEFAULT_HISTORY_NS: i64 = 10_000_000_000;

impl Default for History {
    fn default() -> History {
        History::new(DEFAULT_HISTORY_NS)
    }
}

impl History {
    pub fn new(horizon_ns: i64) -> History {
        History { horizon_ns, entries: VecDeque::new() }
    }

    /// Keep a sealed batch (`sequence`, UTC ns of its first sample, its SealedBatch bytes); forget those
    /// older than the horizon.
    pub fn remember(&mut self, sequence: u64, first_sample_utc_ns: i64, payload: Vec<u8>) {
        self.entries.push_back((sequence, first_sample_utc_ns, payload));
        let horizon = first_sample_utc_ns - self.horizon_ns;
        while self.entries.front().is_some_and(|(_, first, _)| *first < horizon) {
            self.entries.pop_front();
        }
    }

    /// The SealedBatch bytes to serve now, oldest first.
    pub fn batches(&self) -> impl Iterator<Item = &[u8]> {
        self.entries.iter().map(|(_, _, payload)| payload.as_slice())
    }

    /// Forget everything (after a revocation nothing more is served).
    pub fn clear(&mut self) {
        self.entries.clear();
    }
}
