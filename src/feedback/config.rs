//! `[feedback]`: sound cues and the button-light hook.

use std::path::PathBuf;

/// Families of cues the user can be given (`[feedback] cues`).
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub enum FeedbackCue {
    /// A D-GUI button fired (discrete) or motion started (continuous).
    Activation,
    /// The e-stop latched (any reason).
    EStop,
    /// Armed, paused, disarmed.
    Mode,
    /// An action the current mode did not allow.
    Refused,
    /// The external-switch confirm: pending and confirmed.
    Confirm,
}

impl FeedbackCue {
    pub const ALL: [FeedbackCue; 5] = [
        FeedbackCue::Activation,
        FeedbackCue::EStop,
        FeedbackCue::Mode,
        FeedbackCue::Refused,
        FeedbackCue::Confirm,
    ];
    pub const NAMES: [&'static str; 5] = ["activation", "estop", "mode", "refused", "confirm"];
    pub fn name(self) -> &'static str {
        Self::NAMES[self as usize]
    }
    pub fn from_name(s: &str) -> Option<Self> {
        Self::NAMES
            .iter()
            .position(|n| *n == s)
            .map(|i| Self::ALL[i])
    }
}

/// Sound cues and the button-light hook (issue 8). Off the RT thread; a missing sound card
/// or light program is warned about once and never stops the service.
#[derive(Clone, Debug, PartialEq)]
pub struct FeedbackConfig {
    pub sound: bool,
    /// ALSA PCM name: "default", "plughw:0", "null" (silent).
    pub device: String,
    /// Peak amplitude as a fraction of full scale, 0..=1.
    pub volume: f64,
    pub rate_hz: u32,
    /// Which families are signalled (sound and lights alike).
    pub cues: Vec<FeedbackCue>,
    /// At most this many cues are heard per second; the excess coalesces into the latest.
    /// The e-stop alarm is never held back.
    pub max_per_s: u32,
    pub lights: LightsConfig,
}

impl Default for FeedbackConfig {
    fn default() -> Self {
        FeedbackConfig {
            sound: true,
            device: "default".into(),
            volume: 0.5,
            rate_hz: 16_000,
            cues: FeedbackCue::ALL.to_vec(),
            max_per_s: 4,
            lights: LightsConfig::default(),
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct LightsConfig {
    /// Program run (no shell) with the cue as arguments, e.g. `mode armed disarmed`;
    /// none ⇒ no lights.
    pub command: Option<PathBuf>,
    /// A run still going after this long is killed.
    pub timeout_ms: u64,
}

impl Default for LightsConfig {
    fn default() -> Self {
        LightsConfig {
            command: None,
            timeout_ms: 1000,
        }
    }
}
