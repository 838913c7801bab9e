//! What the event outputs did, shared with `ctl status` (atomics written by the
//! dispatcher and the outputs, read by anyone).

use std::sync::atomic::{AtomicU64, Ordering};

#[derive(Debug, Default)]
pub struct EventCounters {
    /// Activations the vision side handed over.
    pub activations: AtomicU64,
    /// Dropped because a queue was full (the dispatcher's inbox or an output's).
    pub dropped_full: AtomicU64,
    /// Refused by an output's gate: rate limit, Disarmed, E-stop.
    pub rate_limited: AtomicU64,
    pub mode_refused: AtomicU64,
    /// Handed to an output (MQTT: published; command: started).
    pub sent: AtomicU64,
    /// MQTT publishes the broker acknowledged (PUBACK).
    pub acked: AtomicU64,
    /// Command runs that could not start, failed or were killed at their timeout.
    pub command_failed: AtomicU64,
    /// MQTT outputs connected to their broker now.
    pub mqtt_connected: AtomicU64,
    /// Failed connection attempts and lost connections to the broker.
    pub mqtt_failures: AtomicU64,
    /// Successful (re)connections.
    pub mqtt_connects: AtomicU64,
    /// MQTT outputs configured (0 ⇒ the MQTT fields mean nothing).
    pub mqtt_outputs: AtomicU64,
}

impl EventCounters {
    pub fn add(c: &AtomicU64, n: u64) {
        c.fetch_add(n, Ordering::Relaxed);
    }
    pub fn get(c: &AtomicU64) -> u64 {
        c.load(Ordering::Relaxed)
    }
}
