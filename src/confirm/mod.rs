//! Multimodal confirm (Midas touch): discrete actions chosen by gaze can be made to wait for
//! an external switch — a key on an input device or a GPIO line — pressed after the look.
//! Stops (pause, disarm, toggle-pause) never wait.
//!
//! Wiring: build one [`Confirm`] from the `[confirm]` section, pass every action the
//! pipeline emits through [`Confirm::filter`], and call [`Confirm::poll`] on every gaze
//! sample; whatever either returns goes to the executive.

pub mod config;
pub mod evdev;
pub mod gate;
pub mod gpio;
pub mod source;

use dgui_rt::intent::Action;
use dgui_rt::time::{Duration, Instant};

use config::{ConfirmConfig, SwitchKind};
pub use gate::{ActionSet, Gate, GateConfig, GateCounters, Pending};
pub use source::{StatsSnapshot, SwitchSource, SwitchSpec};

/// The gate and the switch thread feeding it.
pub struct Confirm {
    gate: Gate,
    source: SwitchSource,
}

impl ConfirmConfig {
    pub fn gate(&self) -> GateConfig {
        GateConfig {
            window: Duration::from_millis(self.window_ms),
            actions: self.actions.0,
        }
    }

    /// The switch this section names; `None` if a required field is missing (validation
    /// reports that with its line).
    pub fn switch(&self) -> Option<SwitchSpec> {
        Some(match self.source {
            SwitchKind::Evdev => SwitchSpec::Evdev {
                device: self.evdev.device.clone()?,
                key: self.evdev.key.0,
                grab: self.evdev.grab,
            },
            SwitchKind::Gpio => SwitchSpec::Gpio {
                chip: self.gpio.chip.clone(),
                line: gpio::LineSettings {
                    offset: self.gpio.line?,
                    active_low: self.gpio.active_low,
                    edge: self.gpio.edge,
                    bias: self.gpio.bias,
                },
                debounce: Duration::from_millis(self.gpio.debounce_ms),
            },
        })
    }
}

impl Confirm {
    /// `None` when confirm is disabled. A switch that is absent at start is not an error:
    /// the reader keeps retrying (and warns), and until it appears gated actions simply
    /// cannot be confirmed.
    pub fn from_config(c: &ConfirmConfig) -> anyhow::Result<Option<Confirm>> {
        if !c.enabled {
            return Ok(None);
        }
        let spec = c.switch().ok_or_else(|| {
            anyhow::anyhow!(
                "[confirm] source = \"{}\" is missing its device or line",
                c.source.name()
            )
        })?;
        let source = SwitchSource::open(&spec)?;
        Ok(Some(Confirm::new(c.gate(), source)))
    }

    pub fn new(cfg: GateConfig, source: SwitchSource) -> Self {
        Confirm {
            gate: Gate::new(cfg),
            source,
        }
    }

    /// An action the pipeline emitted at `now`: passes at once, or waits for a press.
    pub fn filter(&mut self, a: Action, now: Instant) -> Option<Action> {
        self.gate.on_action(a, now)
    }

    /// Takes the presses the switch delivered and expires a pending action whose window
    /// closed; returns the action a press released, if any.
    pub fn poll(&mut self, now: Instant) -> Option<Action> {
        let mut released = None;
        while let Some(t) = self.source.try_recv() {
            // One pending action at most, so at most one press releases something.
            released = released.or(self.gate.on_switch(t));
        }
        self.gate.poll(now);
        released
    }

    /// `poll` for a caller that holds a look of its own (an environment button waiting
    /// for the switch): a press that finds no action pending here is offered to `held`,
    /// which says whether it took it. Never both: a newer look supersedes the older.
    pub fn poll_with(
        &mut self,
        now: Instant,
        held: &mut dyn FnMut(Instant) -> bool,
    ) -> Option<Action> {
        let mut released = None;
        while let Some(t) = self.source.try_recv() {
            if self.gate.pending().is_none() && held(t) {
                continue;
            }
            released = released.or(self.gate.on_switch(t));
        }
        self.gate.poll(now);
        released
    }

    /// See [`Gate::supersede`].
    pub fn supersede(&mut self) {
        self.gate.supersede();
    }

    pub fn gate(&self) -> &Gate {
        &self.gate
    }

    pub fn switch_stats(&self) -> StatsSnapshot {
        self.source.stats()
    }
}
