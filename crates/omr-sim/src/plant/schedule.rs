//! The timed events of a run, sorted, the index of the next one due, and the motor drivers'
//! fault reports still to come. Data; the plant applies them (`events.rs`).

use serde::{Deserialize, Serialize};

use crate::disturbance::Event;

/// The timed events of a run and the fault reports still to come.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub(crate) struct Events {
    /// The events, sorted by time.
    pub list: Vec<Event>,
    /// Index of the next one due.
    pub next: usize,
    /// Fault reports still to come: (time, wheel).
    pub pending_reports: Vec<(f64, usize)>,
}

impl Events {
    /// `events` sorted by time, none applied yet.
    pub(crate) fn new(events: &[Event]) -> Self {
        let mut list = events.to_vec();
        list.sort_by(|a, b| a.at.total_cmp(&b.at));
        Self { list, next: 0, pending_reports: Vec::new() }
    }
}
