//! The one production wiring: the RT engine and every hook `dgui run` starts, built in one
//! place so the service, the simulated session and the benches run the same controller.

use std::path::PathBuf;

use crate::contract::engine::RtEngine;
use crate::contract::service_hook::Hooks;

/// The real engine (executive + robot link) and the hooks that feed it: the vision
/// pipeline gets the intent queue, the gripper task the gripper queue, the telemetry
/// logger the telemetry ring, the feedback hook the cue channel.
pub fn production(
    factory: Box<dyn crate::exec::engine::LinkFactory>,
    record: Option<PathBuf>,
) -> (Box<dyn RtEngine>, Hooks) {
    let (engine, host) = crate::exec::engine::engine(factory, record);
    // The vision side sends activation and confirm cues (CueTx::send never blocks); the
    // feedback hook itself watches the mode for mode changes and e-stops.
    let (feedback, cues) =
        crate::exec::feedback_hook::FeedbackHook::new(crate::exec::feedback_hook::CUE_QUEUE);
    // Environment buttons' activations: vision side → the events hook's dispatcher.
    let (events, event_tx) = crate::exec::events_hook::EventsHook::new();
    let hooks = Hooks {
        vision: crate::exec::vision_hook::hook_with_events(
            host.intents,
            host.settings,
            cues,
            event_tx,
        ),
        gripper: Some(Box::new(crate::exec::gripper_hook::GripperHook {
            requests: host.gripper,
        })),
        extra: vec![
            Box::new(crate::exec::telemetry_hook::TelemetryHook { rx: host.telemetry }),
            Box::new(feedback),
            Box::new(events),
        ],
    };
    (Box::new(engine), hooks)
}
