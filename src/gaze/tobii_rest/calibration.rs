//! The glasses' calibration flow, sans-IO: find or create the project and participant,
//! create a calibration, start it, poll its status until `calibrated` or a failure
//! (`failed`, `stale`, `uncalibrated`), or until the deadline passes. The user looks at
//! the printed calibration target meanwhile (the glasses find it in the scene camera).
//!
//! [`Flow::step`] takes the reply to the previous call and the time, and says what to do
//! next; [`run`] drives it with a real client.

use dgui_rt::time::{Duration, Instant};
use serde::Serialize;
use serde_json::{json, Value};

use super::{Call, TobiiRest};

/// Project and participant the calibrations are filed under (created if missing).
pub const PROJECT: &str = "dgui";
pub const PARTICIPANT: &str = "dgui-user";

#[derive(Copy, Clone, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Verdict {
    Calibrated,
    Failed,
    TimedOut,
    /// The glasses could not be reached or answered something unusable.
    Error,
}

impl Verdict {
    pub fn name(self) -> &'static str {
        match self {
            Verdict::Calibrated => "calibrated",
            Verdict::Failed => "failed",
            Verdict::TimedOut => "timed-out",
            Verdict::Error => "error",
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Outcome {
    pub verdict: Verdict,
    /// The last `ca_state` seen, or what went wrong.
    pub detail: String,
    pub calibration_id: Option<String>,
    pub polls: u32,
}

#[derive(Clone, Debug, PartialEq)]
pub enum Action {
    Call(Call),
    /// Wait until then, then make the call.
    CallAt(Instant, Call),
    Done(Outcome),
}

#[derive(Clone, Debug, PartialEq)]
enum Stage {
    ListProjects,
    CreateProject,
    ListParticipants { project: String },
    CreateParticipant { project: String },
    CreateCalibration,
    Start { id: String },
    Poll { id: String },
    Done,
}

#[derive(Clone, Debug)]
pub struct Flow {
    stage: Stage,
    deadline: Instant,
    poll_every: Duration,
    polls: u32,
    project: Option<String>,
    participant: Option<String>,
}

fn id_of(v: &Value, key: &str) -> Option<String> {
    v.get(key).and_then(Value::as_str).map(str::to_string)
}

/// The id of the first item whose `info_key.Name` is `name` (and, for participants, whose
/// project matches).
fn find_named(
    list: &Value,
    info_key: &str,
    name: &str,
    id_key: &str,
    filter: Option<(&str, &str)>,
) -> Option<String> {
    list.as_array()?.iter().find_map(|item| {
        let named = item.get(info_key)?.get("Name")?.as_str()? == name;
        let in_scope =
            filter.is_none_or(|(k, want)| item.get(k).and_then(Value::as_str) == Some(want));
        (named && in_scope).then(|| id_of(item, id_key)).flatten()
    })
}

impl Flow {
    /// Start a flow that must end by `now + limit`; the first call to make.
    pub fn new(now: Instant, limit: Duration, poll_every: Duration) -> (Self, Call) {
        (
            Flow {
                stage: Stage::ListProjects,
                deadline: now + limit,
                poll_every,
                polls: 0,
                project: None,
                participant: None,
            },
            Call::get("/api/projects"),
        )
    }

    fn done(&mut self, verdict: Verdict, detail: String, id: Option<String>) -> Action {
        self.stage = Stage::Done;
        Action::Done(Outcome {
            verdict,
            detail,
            calibration_id: id,
            polls: self.polls,
        })
    }

    fn create_calibration(&mut self) -> Action {
        self.stage = Stage::CreateCalibration;
        Action::Call(Call::post(
            "/api/calibrations",
            json!({
                "ca_project": self.project,
                "ca_type": "default",
                "ca_participant": self.participant,
            }),
        ))
    }

    fn participants(&mut self, project: String) -> Action {
        self.project = Some(project.clone());
        self.stage = Stage::ListParticipants { project };
        Action::Call(Call::get("/api/participants"))
    }

    /// The reply to the last call (or its error), at `now`.
    pub fn step(&mut self, reply: Result<Value, String>, now: Instant) -> Action {
        if self.stage == Stage::Done {
            return self.done(Verdict::Error, "flow already finished".into(), None);
        }
        let calibration = match &self.stage {
            Stage::Start { id } | Stage::Poll { id } => Some(id.clone()),
            _ => None,
        };
        let v = match reply {
            Ok(v) => v,
            Err(e) => return self.done(Verdict::Error, e, calibration),
        };
        if now >= self.deadline {
            return self.done(
                Verdict::TimedOut,
                "the glasses did not finish calibrating in time".into(),
                calibration,
            );
        }
        let missing = |what: &str| format!("the glasses' reply has no {what}");
        match std::mem::replace(&mut self.stage, Stage::Done) {
            Stage::ListProjects => match find_named(&v, "pr_info", PROJECT, "pr_id", None) {
                Some(id) => self.participants(id),
                None => {
                    self.stage = Stage::CreateProject;
                    Action::Call(Call::post(
                        "/api/projects",
                        json!({ "pr_info": { "Name": PROJECT } }),
                    ))
                }
            },
            Stage::CreateProject => match id_of(&v, "pr_id") {
                Some(id) => self.participants(id),
                None => self.done(Verdict::Error, missing("pr_id"), None),
            },
            Stage::ListParticipants { project } => {
                match find_named(
                    &v,
                    "pa_info",
                    PARTICIPANT,
                    "pa_id",
                    Some(("pa_project", &project)),
                ) {
                    Some(id) => {
                        self.participant = Some(id);
                        self.create_calibration()
                    }
                    None => {
                        self.stage = Stage::CreateParticipant {
                            project: project.clone(),
                        };
                        Action::Call(Call::post(
                            "/api/participants",
                            json!({ "pa_project": project, "pa_info": { "Name": PARTICIPANT } }),
                        ))
                    }
                }
            }
            Stage::CreateParticipant { .. } => match id_of(&v, "pa_id") {
                Some(id) => {
                    self.participant = Some(id);
                    self.create_calibration()
                }
                None => self.done(Verdict::Error, missing("pa_id"), None),
            },
            Stage::CreateCalibration => match id_of(&v, "ca_id") {
                Some(id) => {
                    self.stage = Stage::Start { id: id.clone() };
                    Action::Call(Call::post(
                        format!("/api/calibrations/{id}/start"),
                        json!({}),
                    ))
                }
                None => self.done(Verdict::Error, missing("ca_id"), None),
            },
            Stage::Start { id } => {
                self.stage = Stage::Poll { id: id.clone() };
                Action::Call(Call::get(format!("/api/calibrations/{id}/status")))
            }
            Stage::Poll { id } => {
                self.polls += 1;
                let Some(state) = v.get("ca_state").and_then(Value::as_str) else {
                    return self.done(Verdict::Error, missing("ca_state"), Some(id));
                };
                match state {
                    "calibrated" => self.done(Verdict::Calibrated, state.into(), Some(id)),
                    "failed" | "stale" | "uncalibrated" => {
                        self.done(Verdict::Failed, state.into(), Some(id))
                    }
                    _ => {
                        let at = (now + self.poll_every).min(self.deadline);
                        self.stage = Stage::Poll { id: id.clone() };
                        Action::CallAt(at, Call::get(format!("/api/calibrations/{id}/status")))
                    }
                }
            }
            Stage::Done => unreachable!("handled above"),
        }
    }
}

/// Run the whole flow against `client`, sleeping between polls. Blocking: call it from a
/// thread of its own.
pub fn run(client: &TobiiRest, limit: Duration, poll_every: Duration) -> Outcome {
    use dgui_rt::time::monotonic_now;
    let (mut flow, mut call) = Flow::new(monotonic_now(), limit, poll_every);
    loop {
        let reply = client.call(&call).map_err(|e| e.to_string());
        match flow.step(reply, monotonic_now()) {
            Action::Call(c) => call = c,
            Action::CallAt(at, c) => {
                let now = monotonic_now();
                if at > now {
                    std::thread::sleep((at - now).as_std());
                }
                call = c;
            }
            Action::Done(o) => return o,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn reply() -> impl Strategy<Value = Result<Value, String>> {
        prop_oneof![
            Just(Err("timed out".to_string())),
            Just(Ok(json!([]))),
            Just(Ok(json!({"pr_id": "p"}))),
            Just(Ok(json!({"pa_id": "u"}))),
            Just(Ok(json!({"ca_id": "c"}))),
            Just(Ok(json!({"ca_state": "calibrating"}))),
            Just(Ok(json!({"ca_state": "calibrated"}))),
            Just(Ok(json!({"ca_state": "failed"}))),
            Just(Ok(json!({"ca_state": 7}))),
            Just(Ok(json!(null))),
            Just(Ok(json!([{"pr_id": 1, "pr_info": {"Name": PROJECT}}]))),
        ]
    }

    proptest! {
        /// Whatever the glasses answer, the flow ends, and never later than its deadline:
        /// a calibration cannot hang the caregiver's command.
        #[test]
        fn calibration_always_ends_by_its_deadline(
            steps in proptest::collection::vec((reply(), 0u64..3000), 1..200),
        ) {
            let limit = Duration::from_millis(10_000);
            let (mut f, _) = Flow::new(ms(0), limit, Duration::from_millis(500));
            let mut now = ms(0);
            for (r, dt) in steps {
                now += Duration::from_millis(dt);
                match f.step(r, now) {
                    Action::Done(_) => break,
                    Action::CallAt(at, _) => prop_assert!(at <= ms(10_000)),
                    Action::Call(_) => {}
                }
                prop_assert!(now < ms(10_000), "still running past the deadline");
            }
        }
    }

    fn ms(v: u64) -> Instant {
        Instant::from_millis(v)
    }

    fn start() -> Flow {
        Flow::new(
            ms(0),
            Duration::from_millis(10_000),
            Duration::from_millis(500),
        )
        .0
    }

    #[test]
    fn reuses_project_and_participant_then_polls_until_calibrated() {
        let mut f = start();
        let projects = json!([{"pr_id": "p0", "pr_info": {"Name": "other"}}, {"pr_id": "p1", "pr_info": {"Name": PROJECT}}]);
        assert_eq!(
            f.step(Ok(projects), ms(1)),
            Action::Call(Call::get("/api/participants"))
        );
        let parts = json!([{"pa_id": "x", "pa_project": "p0", "pa_info": {"Name": PARTICIPANT}}, {"pa_id": "u1", "pa_project": "p1", "pa_info": {"Name": PARTICIPANT}}]);
        let Action::Call(c) = f.step(Ok(parts), ms(2)) else {
            panic!()
        };
        assert_eq!(c.path, "/api/calibrations");
        assert_eq!(c.body.as_ref().unwrap()["ca_participant"], "u1");
        assert_eq!(c.body.as_ref().unwrap()["ca_project"], "p1");
        let Action::Call(c) = f.step(Ok(json!({"ca_id": "c9"})), ms(3)) else {
            panic!()
        };
        assert_eq!(
            (c.method, c.path.as_str()),
            ("POST", "/api/calibrations/c9/start")
        );
        let Action::Call(c) = f.step(Ok(json!({})), ms(4)) else {
            panic!()
        };
        assert_eq!(c.path, "/api/calibrations/c9/status");
        let a = f.step(Ok(json!({"ca_state": "calibrating"})), ms(5));
        assert_eq!(
            a,
            Action::CallAt(ms(505), Call::get("/api/calibrations/c9/status"))
        );
        let Action::Done(o) = f.step(Ok(json!({"ca_state": "calibrated"})), ms(510)) else {
            panic!()
        };
        assert_eq!(
            (o.verdict, o.polls, o.calibration_id.as_deref()),
            (Verdict::Calibrated, 2, Some("c9"))
        );
    }

    #[test]
    fn creates_what_is_missing_and_reports_failure_and_timeouts() {
        let mut f = start();
        let Action::Call(c) = f.step(Ok(json!([])), ms(1)) else {
            panic!()
        };
        assert_eq!((c.method, c.path.as_str()), ("POST", "/api/projects"));
        let Action::Call(c) = f.step(Ok(json!({"pr_id": "p"})), ms(2)) else {
            panic!()
        };
        assert_eq!(c.path, "/api/participants");
        let Action::Call(c) = f.step(Ok(json!([])), ms(3)) else {
            panic!()
        };
        assert_eq!(
            (c.method, c.body.unwrap()["pa_project"].as_str()),
            ("POST", Some("p"))
        );
        f.step(Ok(json!({"pa_id": "u"})), ms(4));
        f.step(Ok(json!({"ca_id": "c"})), ms(5));
        f.step(Ok(json!({})), ms(6));
        let mut g = f.clone();
        let Action::Done(o) = f.step(Ok(json!({"ca_state": "failed"})), ms(7)) else {
            panic!()
        };
        assert_eq!(o.verdict, Verdict::Failed);
        let Action::Done(o) = g.step(Ok(json!({"ca_state": "calibrating"})), ms(10_000)) else {
            panic!()
        };
        assert_eq!(o.verdict, Verdict::TimedOut);
    }

    #[test]
    fn network_errors_and_missing_fields_end_the_flow_as_errors() {
        let mut f = start();
        let Action::Done(o) = f.step(Err("connect refused".into()), ms(1)) else {
            panic!()
        };
        assert_eq!(
            (o.verdict, o.detail.as_str()),
            (Verdict::Error, "connect refused")
        );
        let mut f = start();
        f.step(Ok(json!([])), ms(1));
        let Action::Done(o) = f.step(Ok(json!({"nope": 1})), ms(2)) else {
            panic!()
        };
        assert_eq!(o.verdict, Verdict::Error);
        assert!(o.detail.contains("pr_id"), "{}", o.detail);
    }
}
