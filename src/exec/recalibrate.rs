//! `dgui ctl recalibrate`: for when the user says "it doesn't respond". The drift estimate
//! is dropped and rebuilt from the next steady looks at a few distinct buttons; nothing
//! presses meanwhile (the user is looking at buttons on purpose).

use dgui_rt::time::Instant;

use crate::contract::host_requests::Reply;
use crate::vision::drift::RECAL_BUTTONS;
use crate::vision::pipeline::Pipeline;

pub fn start(p: &mut Pipeline, now: Instant) -> Reply {
    if p.recalibrate(now) {
        Ok(format!(
            "recalibrating: look steadily at {RECAL_BUTTONS} different buttons, about half a second each (buttons do not press until it is done)"
        ))
    } else {
        Err("the gaze drift correction is off in this profile ([profile.gaze] drift = true)".into())
    }
}
