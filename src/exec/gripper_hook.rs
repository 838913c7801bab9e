//! The gripper task: executes the executive's open/close requests on the Franka Hand, on
//! its own thread (gripper commands run for up to seconds; never on the RT thread).
//! Close is a grasp with a wide tolerance, so it succeeds on any block and reports
//! whether something was caught.
//!
//! A request is only good in the mode it was made in: the RT loop stamps each with its
//! time and the executive's mode epoch, and this task drops (and counts in `Health`) one
//! that is older than [`MAX_REQUEST_AGE`], made while the gripper was unreachable, or made
//! before a mode change (an e-stop, pause or disarm came in between). A command already
//! running when the mode changes is stopped with the gripper's own Stop command.

use std::net::{IpAddr, ToSocketAddrs};
use std::sync::atomic::Ordering;
use std::time::Duration as StdDuration;

use dgui_rt::executive::{GripperOrder, GripperRequest};
use dgui_rt::fci::gripper::{
    self as gp, GraspEpsilon, GraspRequest, GripperMoveRequest, GripperStatus,
};
use dgui_rt::health::Health;
use dgui_rt::mode::Mode;
use dgui_rt::queue::Rx;
use dgui_rt::time::{monotonic_now, Duration, Instant};
use tokio::task::JoinHandle;

use crate::contract::service_hook::{HookContext, ServiceHook};
use crate::robot::config::GripperConfig;
use crate::robot::gripper::{GripperClient, GripperError, GripperOptions};

/// A request older than this when the gripper could start it is dropped: the user has
/// long stopped waiting for it (the discrete dwell's effect is expected within a second
/// or two), and fingers that move much later surprise them.
pub const MAX_REQUEST_AGE: Duration = Duration::from_millis(2000);

/// How often a running command is checked against the mode.
const WATCH: StdDuration = StdDuration::from_millis(10);

#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Verdict {
    Run,
    /// Too old, or made while the gripper was unreachable.
    Stale,
    /// The mode changed since it was made.
    ModeChanged,
}

/// The mode the order was made in has ended (any change of mode, or not armed now).
pub fn mode_ended(o: &GripperOrder, mode: Mode, epoch: u32) -> bool {
    o.mode_epoch != epoch || mode != Mode::Armed
}

/// Whether `o` may still start at `now`, the executive being in `mode` at `epoch`.
pub fn judge(o: &GripperOrder, now: Instant, mode: Mode, epoch: u32) -> Verdict {
    if mode_ended(o, mode, epoch) {
        Verdict::ModeChanged
    } else if now.saturating_since(o.made_at) > MAX_REQUEST_AGE {
        Verdict::Stale
    } else {
        Verdict::Run
    }
}

/// [`judge`] against what the RT loop publishes, counting a drop.
pub fn judge_and_count(o: &GripperOrder, now: Instant, h: &Health) -> Verdict {
    let epoch = h.mode_epoch.load(Ordering::Acquire);
    let v = judge(o, now, h.mode(), epoch);
    match v {
        Verdict::Run => {}
        Verdict::Stale => {
            h.gripper_stale.fetch_add(1, Ordering::Relaxed);
        }
        Verdict::ModeChanged => {
            h.gripper_mode_dropped.fetch_add(1, Ordering::Relaxed);
        }
    }
    v
}

/// A running command must be stopped now.
pub fn must_stop(o: &GripperOrder, h: &Health) -> bool {
    mode_ended(o, h.mode(), h.mode_epoch.load(Ordering::Acquire))
}

/// Close: a grasp of anything between fully closed and the open width.
pub fn grasp_request(g: &GripperConfig) -> GraspRequest {
    GraspRequest {
        width: 0.0,
        epsilon: GraspEpsilon {
            inner: 0.0,
            outer: g.open_width_m,
        },
        speed: g.speed_mps,
        force: g.force_n,
    }
}

/// Open: a move to the open width.
pub fn open_request(g: &GripperConfig) -> GripperMoveRequest {
    GripperMoveRequest {
        width: g.open_width_m,
        speed: g.speed_mps,
    }
}

pub struct GripperHook {
    pub requests: Rx<GripperOrder>,
}

impl ServiceHook for GripperHook {
    fn name(&self) -> &'static str {
        "gripper"
    }

    fn spawn(self: Box<Self>, ctx: HookContext) -> JoinHandle<anyhow::Result<()>> {
        tokio::task::spawn_blocking(move || {
            let g = &ctx.config.gripper;
            if !g.enabled {
                return Ok(());
            }
            let host = ctx.config.robot.gripper_host(g).to_string();
            let ip = (host.as_str(), 0)
                .to_socket_addrs()?
                .next()
                .map(|a| a.ip())
                .ok_or_else(|| anyhow::anyhow!("gripper address {host:?}"))?;
            let shutdown = ctx.shutdown.clone();
            serve(ip, g, &ctx.health, self.requests, &|| *shutdown.borrow())
        })
    }
}

/// Runs the gripper at `ip` until `stop` says so: connects (and reconnects), judges each
/// request, runs it, and stops it if the mode it was made in ends while it runs.
pub fn serve(
    ip: IpAddr,
    g: &GripperConfig,
    health: &Health,
    mut requests: Rx<GripperOrder>,
    stop: &dyn Fn() -> bool,
) -> anyhow::Result<()> {
    let opts = GripperOptions {
        connect_timeout: StdDuration::from_millis(500),
        ..GripperOptions::default()
    };
    let mut client: Option<GripperClient> = None;
    let mut warned = false;
    while !stop() {
        let Some(c) = client.as_mut() else {
            match GripperClient::connect(ip, &opts) {
                Ok(c) => {
                    tracing::info!("gripper {ip}: connected");
                    client = Some(c);
                    warned = false;
                }
                Err(e) => {
                    if !warned {
                        tracing::warn!("gripper {ip} unreachable ({e}); retrying");
                        warned = true;
                    }
                    // Nothing asked of an unreachable gripper runs later.
                    for _ in 0..10 {
                        drop_unreachable(&mut requests, health);
                        std::thread::sleep(StdDuration::from_millis(50));
                    }
                }
            }
            continue;
        };
        let Some(order) = requests.pop() else {
            std::thread::sleep(WATCH);
            continue;
        };
        let verdict = judge_and_count(&order, monotonic_now(), health);
        if verdict != Verdict::Run {
            tracing::info!("gripper {:?} dropped: {verdict:?}", order.request);
            continue;
        }
        if let Err(e) = execute(c, g, health, &order, stop) {
            tracing::error!("gripper {:?} failed: {e}", order.request);
            client = None;
        }
    }
    Ok(())
}

fn drop_unreachable(requests: &mut Rx<GripperOrder>, health: &Health) {
    while let Some(o) = requests.pop() {
        health.gripper_stale.fetch_add(1, Ordering::Relaxed);
        tracing::info!(
            "gripper {:?} dropped: the gripper is unreachable",
            o.request
        );
    }
}

/// Starts `order` and waits for it, sending Stop if its mode ends (or the service stops)
/// before the fingers are done.
fn execute(
    c: &mut GripperClient,
    g: &GripperConfig,
    health: &Health,
    order: &GripperOrder,
    stop: &dyn Fn() -> bool,
) -> Result<(), GripperError> {
    let id = match order.request {
        GripperRequest::Open => c.start::<gp::Move>(&open_request(g))?,
        GripperRequest::Close => c.start::<gp::Grasp>(&grasp_request(g))?,
        GripperRequest::None => return Ok(()),
    };
    let mut stopped = false;
    let status = loop {
        if let Some(s) = c.try_wait(id, WATCH)? {
            break s;
        }
        if !stopped && (must_stop(order, health) || stop()) {
            stopped = true;
            health.gripper_stops.fetch_add(1, Ordering::Relaxed);
            tracing::warn!(
                "gripper {:?} stopped: mode {}",
                order.request,
                health.mode().name()
            );
            c.stop()?;
        }
    };
    match (order.request, status) {
        (_, GripperStatus::Aborted) => tracing::info!("gripper {:?} aborted", order.request),
        (GripperRequest::Close, GripperStatus::Success) => {
            tracing::info!("gripper Close done: object held")
        }
        (GripperRequest::Close, GripperStatus::Unsuccessful) => {
            tracing::info!("gripper Close done: nothing caught")
        }
        (r, GripperStatus::Success) => tracing::info!("gripper {r:?} done"),
        (r, s) => tracing::warn!("gripper {r:?}: {}", s.name()),
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use dgui_rt::mode::EStopReason;
    use proptest::prelude::*;

    fn any_mode() -> impl Strategy<Value = Mode> {
        prop_oneof![
            Just(Mode::Disarmed),
            Just(Mode::Armed),
            Just(Mode::Paused),
            (0..EStopReason::ALL.len()).prop_map(|i| Mode::EStop(EStopReason::ALL[i])),
            (0..EStopReason::ALL.len()).prop_map(|i| Mode::Retreat(EStopReason::ALL[i])),
        ]
    }

    proptest! {
        /// A gripper request starts only while the executive is still armed in the mode
        /// epoch it was made in, and only within its age bound.
        #[test]
        fn a_gripper_request_runs_only_in_its_own_armed_epoch_and_while_fresh(
            made_ms in 0u64..1_000_000,
            age_ms in 0u64..10_000,
            made_epoch in any::<u32>(),
            epoch_delta in prop_oneof![Just(0u32), any::<u32>()],
            mode in any_mode(),
            close in any::<bool>(),
        ) {
            let o = GripperOrder {
                request: if close { GripperRequest::Close } else { GripperRequest::Open },
                made_at: Instant::from_micros(made_ms * 1000),
                mode_epoch: made_epoch,
            };
            let now = Instant::from_micros((made_ms + age_ms) * 1000);
            let epoch = made_epoch.wrapping_add(epoch_delta);
            let v = judge(&o, now, mode, epoch);
            let ok = mode == Mode::Armed
                && epoch == made_epoch
                && age_ms * 1000 <= MAX_REQUEST_AGE.as_micros();
            prop_assert_eq!(v == Verdict::Run, ok, "{:?} {:?} age {} ms", v, mode, age_ms);
            prop_assert_eq!(mode_ended(&o, mode, epoch), mode != Mode::Armed || epoch != made_epoch);
        }
    }
}
