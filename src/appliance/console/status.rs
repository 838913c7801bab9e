//! The page's status: everything `ctl status` says, plus what only the console shows —
//! the e-stop's policy in words, rates, the active user, the event list, which optional
//! controls exist.

use dgui_rt::estop_policy::{self, AfterReset, CauseGone, ClearedBy};
use dgui_rt::mode::Mode;
use serde::Serialize;
use serde_json::Value;

use crate::appliance::snapshot::{Snapshot, StatusReply};
use crate::contract::console_feed::ConsoleEvent;

#[derive(Serialize)]
pub struct EStopView {
    pub reason: &'static str,
    pub latched_by: &'static str,
    pub clears: String,
}

pub fn estop_view(mode: Mode) -> Option<EStopView> {
    let Mode::EStop(r) = mode else { return None };
    let p = estop_policy::policy(r);
    let gone = match p.cause_gone {
        CauseGone::Immediately => "at once",
        CauseGone::AtRest => "once the arm is at rest",
        CauseGone::StatesArrive => "once robot states arrive again",
        CauseGone::RobotRecovered => "once the robot reports no error",
        CauseGone::RateRecovered => "once the command success rate has recovered for 100 states",
    };
    let who = match (p.cleared_by, p.arm_clears) {
        (ClearedBy::User, true) => "the user (reset or arm dwell) or the caregiver (Reset e-stop)",
        (ClearedBy::User, false) => "the user (reset dwell) or the caregiver (Reset e-stop)",
        (ClearedBy::Caregiver, _) => "the caregiver only (Reset e-stop)",
    };
    let hold = if p.hold_off_ms > 0 {
        format!(", no sooner than {} ms after the stop", p.hold_off_ms)
    } else {
        String::new()
    };
    let after = match p.after_reset {
        AfterReset::Disarmed => "then the arm is disarmed: arm again to move",
        AfterReset::RetreatWhileInContact => {
            "then the arm backs off a contact that is still pressing, and is disarmed: arm again to move"
        }
    };
    Some(EStopView {
        reason: r.name(),
        latched_by: p.latched_by,
        clears: format!("Cleared by {who}, {gone}{hold}; {after}."),
    })
}

/// Optional controls other branches add to the control protocol: shown when the
/// protocol knows them.
#[derive(Serialize)]
pub struct Caps {
    pub recalibrate: bool,
    pub calibrate_glasses: bool,
}

pub fn caps() -> Caps {
    let known = |w: &str| dgui_wire::control::parse_request(w).is_ok();
    Caps {
        recalibrate: known("recalibrate"),
        calibrate_glasses: known("calibrate"),
    }
}

#[derive(Serialize)]
pub struct EventView<'a> {
    pub t_us: u64,
    pub kind: &'a str,
    pub text: &'a str,
}

#[derive(Serialize)]
pub struct PageStatus<'a> {
    /// The `ctl status` reply, whole: fields other branches add (a drift estimate) reach
    /// the page without a change here.
    pub status: Value,
    pub estop: Option<EStopView>,
    pub user: String,
    pub gaze_hz: f64,
    pub video_fps: f64,
    pub gripper_enabled: bool,
    pub viewers: u32,
    pub token_required: bool,
    pub has_token: bool,
    pub caps: Caps,
    pub now_us: u64,
    pub events: Vec<EventView<'a>>,
}

pub struct Rates {
    pub gaze_hz: f64,
    pub video_fps: f64,
}

pub struct PageInputs<'a> {
    pub snap: &'a Snapshot,
    pub rates: Rates,
    pub user: String,
    pub gripper_enabled: bool,
    pub viewers: u32,
    pub token_required: bool,
    pub has_token: bool,
    pub now_us: u64,
    pub events: &'a [ConsoleEvent],
}

pub fn page_status(i: PageInputs<'_>) -> String {
    let p = PageStatus {
        status: serde_json::to_value(StatusReply::new(i.snap)).unwrap_or(Value::Null),
        estop: estop_view(i.snap.mode),
        user: i.user,
        gaze_hz: i.rates.gaze_hz,
        video_fps: i.rates.video_fps,
        gripper_enabled: i.gripper_enabled,
        viewers: i.viewers,
        token_required: i.token_required,
        has_token: i.has_token,
        caps: caps(),
        now_us: i.now_us,
        events: i
            .events
            .iter()
            .rev()
            .map(|e| EventView {
                t_us: e.t_us,
                kind: e.kind,
                text: &e.text,
            })
            .collect(),
    };
    serde_json::to_string(&p).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;
    use dgui_rt::mode::EStopReason;

    #[test]
    fn every_estop_reason_says_what_clears_it() {
        for r in EStopReason::ALL {
            let v = estop_view(Mode::EStop(r)).unwrap();
            assert_eq!(v.reason, r.name());
            assert!(v.clears.starts_with("Cleared by"), "{}", v.clears);
        }
        assert!(estop_view(Mode::Armed).is_none());
        let op = estop_view(Mode::EStop(EStopReason::Force)).unwrap();
        assert!(op.clears.contains("caregiver"), "{}", op.clears);
    }
}
