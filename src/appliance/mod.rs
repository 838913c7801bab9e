//! The service: validated configuration, systemd integration, supervisor, control socket.

pub mod clock_wait;
pub mod console;
pub mod control;
pub mod glasses_rest;
pub mod logging;
pub mod notify;
pub mod run;
pub mod signals;
pub mod snapshot;
pub mod supervisor;
pub mod test_hook;
pub mod watchdog_gate;
