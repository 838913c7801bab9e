//! MQTT topic names and Home Assistant's MQTT discovery messages: with discovery on,
//! Home Assistant lists every event as a device trigger of one "dgui" device, usable in
//! automations without hand configuration (integrations/device_trigger.mqtt: topic
//! `<prefix>/device_automation/<node_id>/<object_id>/config`, retained).

use serde_json::json;

use super::config::MqttConfig;

/// The payload of every activation message; the trigger matches on it.
pub const PRESS: &str = "press";
pub const ONLINE: &str = "online";
pub const OFFLINE: &str = "offline";

/// An event name as one topic level / object id: MQTT forbids `+`, `#` and `/` inside a
/// level and Home Assistant wants `[a-zA-Z0-9_-]` ids, but piano notes are `C#3`. Other
/// bytes become `_XX` (hex), so distinct names stay distinct (`C#3` ↦ `C_233`).
pub fn topic_level(name: &str) -> String {
    let mut s = String::with_capacity(name.len());
    for b in name.bytes() {
        if b.is_ascii_alphanumeric() || b == b'-' {
            s.push(b as char);
        } else {
            s.push_str(&format!("_{b:02X}"));
        }
    }
    s
}

pub fn event_topic(c: &MqttConfig, event: &str) -> String {
    format!("{}/event/{}", c.topic_prefix, topic_level(event))
}

pub fn availability_topic(c: &MqttConfig) -> String {
    format!("{}/availability", c.topic_prefix)
}

pub fn discovery_topic(c: &MqttConfig, event: &str) -> String {
    format!(
        "{}/device_automation/{}/{}/config",
        c.discovery_prefix,
        topic_level(&c.client_id),
        topic_level(event)
    )
}

/// The device trigger for `event`: Home Assistant shows it as "`event`" pressed.
pub fn trigger_config(c: &MqttConfig, event: &str) -> serde_json::Value {
    json!({
        "automation_type": "trigger",
        "topic": event_topic(c, event),
        "type": "button_short_press",
        "subtype": event,
        "payload": PRESS,
        "qos": 1,
        "device": {
            "identifiers": [format!("dgui_{}", topic_level(&c.client_id))],
            "name": c.device_name,
            "manufacturer": "dgui",
            "model": "D-GUI gaze interface",
            "sw_version": env!("CARGO_PKG_VERSION"),
        },
    })
}
