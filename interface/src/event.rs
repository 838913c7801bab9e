//! Environment buttons' activations: the seam between the vision side, which sees an
//! event button fire, and the event outputs (MQTT, the command hook, MIDI), which act on
//! it. Plain data so that both sides, the session log and replay share one shape.

/// One activation of an event button (`action = "event:NAME"`, or a button of an
/// event-only layout such as a piano).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct EventActivation {
    /// The event's name: `lamp`, or a piano key's note (`C3`).
    pub event: String,
    /// The layout's button id (`L`, `-12`).
    pub button_id: String,
    /// The human label from the layout, when it has one (`Robot Up`, `Lamp`).
    pub label: Option<String>,
    /// When it fired, in nanoseconds of `dgui_rt::time`'s monotonic clock.
    pub at_ns: u64,
}
