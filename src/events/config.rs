//! `[events]` and its `[[events.output]]` tables: where environment buttons' activations
//! go. Parsed and validated in `config::events`.

use std::path::PathBuf;

#[derive(Clone, Debug, PartialEq)]
pub struct EventsConfig {
    /// Activations one output may have outstanding before further ones are dropped (and
    /// counted): the dispatcher's inbox and each output's queue are this deep.
    pub queue: usize,
    /// JSON-lines file recording every activation and each output's decision; none ⇒
    /// only the service log says.
    pub record: Option<PathBuf>,
    pub outputs: Vec<OutputConfig>,
}

impl Default for EventsConfig {
    fn default() -> Self {
        EventsConfig {
            queue: 64,
            record: None,
            outputs: Vec::new(),
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct OutputConfig {
    /// Names it in logs, records and status (`mqtt`, `command`, or what the file says).
    pub name: String,
    /// Events it acts on; empty ⇒ every event.
    pub events: Vec<String>,
    /// One event fires this output at most once per interval (a user's lingering look,
    /// a flapping zone): later activations inside it are dropped and counted.
    pub min_interval_ms: u64,
    /// Acts while the arm is Disarmed (the lamp should work before the arm is armed).
    pub when_disarmed: bool,
    /// Acts while the E-stop is latched. Off by default: after an e-stop nothing the
    /// user's gaze triggers should happen until a person has looked.
    pub when_estop: bool,
    /// Acts only once the external switch confirms the look (`[confirm]` must be on).
    pub confirm: bool,
    pub kind: OutputKind,
    /// Its place among the file's `[[events.output]]` tables (diagnostics name it).
    pub index: usize,
}

#[derive(Clone, Debug, PartialEq)]
pub enum OutputKind {
    Mqtt(MqttConfig),
    Command(CommandConfig),
}

impl OutputKind {
    pub fn name(&self) -> &'static str {
        match self {
            OutputKind::Mqtt(_) => "mqtt",
            OutputKind::Command(_) => "command",
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct MqttConfig {
    pub host: String,
    pub port: u16,
    pub client_id: String,
    /// Activations go to `{topic_prefix}/event/{event}`, availability to
    /// `{topic_prefix}/availability`.
    pub topic_prefix: String,
    /// Home Assistant MQTT discovery: one device trigger per event.
    pub discovery: bool,
    pub discovery_prefix: String,
    pub device_name: String,
    pub keep_alive_s: u64,
    /// Reconnect back-off: doubles from min to max while the broker stays away.
    pub backoff_min_ms: u64,
    pub backoff_max_ms: u64,
}

impl Default for MqttConfig {
    fn default() -> Self {
        MqttConfig {
            host: "127.0.0.1".into(),
            port: 1883,
            client_id: "dgui".into(),
            topic_prefix: "dgui".into(),
            discovery: true,
            discovery_prefix: "homeassistant".into(),
            device_name: "dgui".into(),
            keep_alive_s: 10,
            backoff_min_ms: 250,
            backoff_max_ms: 10_000,
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct CommandConfig {
    /// Run without a shell as `PROGRAM event NAME BUTTON [LABEL]`.
    pub program: PathBuf,
    /// A run still going after this long is killed.
    pub timeout_ms: u64,
}

impl OutputConfig {
    pub fn new(name: &str, kind: OutputKind) -> Self {
        OutputConfig {
            name: name.into(),
            events: Vec::new(),
            min_interval_ms: 1000,
            when_disarmed: true,
            when_estop: false,
            confirm: false,
            kind,
            index: 0,
        }
    }

    pub fn wants(&self, event: &str) -> bool {
        self.events.is_empty() || self.events.iter().any(|e| e == event)
    }
}
