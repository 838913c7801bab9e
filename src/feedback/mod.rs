//! User feedback (issue 8): a short distinct sound for every cue the user must not miss —
//! a button fired, the arm e-stopped, the mode changed, an action was refused — and a hook
//! that runs the integrator's button-light program. All of it runs off the RT thread; the
//! producers only ever `try_send` a small `Copy` cue.
//!
//! - [`cues`]: the `Cue`s, the bounded non-blocking channel, the mode watcher;
//! - [`tone`]: the patterns and their PCM rendering (pure);
//! - [`alsa`]: playback on an ALSA PCM;
//! - [`lights`]: the external light program;
//! - [`gate`]: rate limit and coalescing (pure);
//! - [`player`]: the sound thread;
//!
//! The `feedback` service hook that ties them together is `exec::feedback_hook`.

pub mod alsa;
pub mod config;
pub mod cues;
pub mod gate;
pub mod lights;
pub mod player;
pub mod tone;

pub use cues::{channel, ActivationKind, Cue, CueRx, CueTx, ModeWatcher};
