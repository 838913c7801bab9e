//! The vision side's half of the web console: what the pipeline made of a frame, put in
//! the console's one-frame slot (only while a browser watches, see `ConsoleFeed::wants`).

use std::sync::Arc;

use dgui_rt::intent::Action;
use dgui_rt::time::Instant;
use heapless::Vec as HVec;

use crate::contract::console_feed::{ConsoleFeed, SceneFrame, ZoneView};
use crate::interface::MAX_BUTTONS;
use crate::vision::pipeline::{ButtonState, Vision};

/// The last gaze sample's view, kept for the next frame's overlay (fixed size, no
/// allocation on the gaze path).
#[derive(Default)]
pub struct ConsoleTap {
    pub feed: Option<Arc<ConsoleFeed>>,
    gaze: Option<[f64; 2]>,
    buttons: HVec<ButtonState, MAX_BUTTONS>,
}

impl ConsoleTap {
    pub fn new(feed: Option<Arc<ConsoleFeed>>) -> Self {
        ConsoleTap {
            feed,
            ..ConsoleTap::default()
        }
    }

    pub fn on_gaze(&mut self, gp: Option<[f64; 2]>, buttons: &HVec<ButtonState, MAX_BUTTONS>) {
        if self.feed.is_none() {
            return;
        }
        self.gaze = gp;
        self.buttons.clone_from(buttons);
    }

    /// A discrete action fired: the console lists it.
    pub fn on_action(&self, vision: &Vision, button: Option<u16>, a: Action, t: Instant) {
        if let Some(f) = &self.feed {
            let name = button.map_or("?", |b| vision.pipeline.button_id(b));
            f.event(t, "activation", format!("{name}: {a:?}"));
        }
    }

    /// Moves the frame into the console's slot when one is wanted.
    pub fn on_frame(&self, vision: &Vision, t: Instant, image: opencv::core::Mat) {
        let Some(f) = &self.feed else { return };
        if !f.wants(t) {
            return;
        }
        let cam = vision.pipeline.camera();
        let (w, h) = (f64::from(cam.width), f64::from(cam.height));
        let markers = vision
            .last_detections()
            .markers
            .iter()
            .map(|m| (m.id, m.corners))
            .collect();
        let zones = vision
            .pipeline
            .zones()
            .iter()
            .enumerate()
            .filter_map(|(i, z)| {
                let z = z.as_ref()?;
                let b = self.buttons.iter().find(|b| usize::from(b.id) == i);
                Some(ZoneView {
                    name: vision.pipeline.button_id(i as u16).to_string(),
                    polygon: z.polygon,
                    activation: b.map_or(0.0, |b| b.activation),
                    active: b.is_some_and(|b| b.active),
                    looked: b.is_some_and(|b| b.looked),
                })
            })
            .collect();
        f.offer(SceneFrame {
            t,
            image,
            markers,
            zones,
            gaze: self.gaze.map(|g| [g[0] * w, g[1] * h]),
        });
    }
}
