//! The gripper task of the controller in lockstep: the executive's open/close requests,
//! one at a time as `exec::gripper_hook` runs them (open = Move to the open width, close
//! = Grasp with a wide tolerance), encoded with the gripper wire codec and handed to the
//! simulated hand's request handler; the command's status response is decoded from the
//! hand's TCP bytes when the fingers are done. Requests are judged as the hook judges
//! them (age, mode epoch) and a running one is stopped when its mode ends.

use dgui_rt::executive::{GripperOrder, GripperRequest};
use dgui_rt::fci::gripper::{
    self as gp, GripperConnectRequest, GripperConnectStatus, GripperHeader, GripperService,
    GripperStatus, GRIPPER_VERSION,
};
use dgui_rt::fci::Empty;
use dgui_rt::health::Health;
use dgui_rt::queue::Rx;
use dgui_rt::time::Instant;

use crate::exec::gripper_hook::{self, Verdict};

use crate::config::GripperConfig;
use crate::sim::panda::lockstep::LockstepPanda;

pub struct VirtualGripper {
    cfg: GripperConfig,
    next_id: u32,
    rx: Vec<u8>,
    busy: Option<(u32, GripperOrder)>,
    /// The Stop sent for the running command, if any.
    stopping: Option<u32>,
    pub done: u64,
    pub failed: u64,
}

impl VirtualGripper {
    pub fn connect(cfg: GripperConfig, robot: &mut LockstepPanda) -> anyhow::Result<Self> {
        let mut g = VirtualGripper {
            cfg,
            next_id: 1,
            rx: Vec::new(),
            busy: None,
            stopping: None,
            done: 0,
            failed: 0,
        };
        let req = GripperConnectRequest {
            version: GRIPPER_VERSION,
            udp_port: 0,
        };
        g.request::<gp::Connect>(robot, &req)?;
        robot.take_gripper_tx(&mut g.rx);
        let n = GripperHeader::frame_len(&g.rx)?.unwrap_or(usize::MAX);
        anyhow::ensure!(n <= g.rx.len(), "no gripper Connect response");
        let (_, resp) = gp::decode_response::<gp::Connect>(&g.rx[..n])?;
        g.rx.drain(..n);
        anyhow::ensure!(
            resp.status == GripperConnectStatus::Success,
            "gripper refused Connect"
        );
        Ok(g)
    }

    fn request<S: GripperService>(
        &mut self,
        robot: &mut LockstepPanda,
        req: &S::Request,
    ) -> anyhow::Result<u32> {
        let id = self.next_id;
        self.next_id += 1;
        let mut buf = [0u8; 256];
        let n = gp::encode_request::<S>(id, req, &mut buf)?;
        robot.gripper_request(&buf[..n])?;
        Ok(id)
    }

    /// Reads the hand's answers, stops the running command if its mode has ended, then
    /// starts the next queued request that is still good if idle.
    pub fn poll(
        &mut self,
        robot: &mut LockstepPanda,
        requests: &mut Rx<GripperOrder>,
        health: &Health,
        now: Instant,
    ) -> anyhow::Result<()> {
        robot.take_gripper_tx(&mut self.rx);
        while let Some(n) = GripperHeader::frame_len(&self.rx)? {
            if n > self.rx.len() {
                break;
            }
            let msg: Vec<u8> = self.rx.drain(..n).collect();
            let (h, status) = gp::decode_status_response(&msg)?;
            if self.stopping == Some(h.command_id) {
                self.stopping = None;
            }
            if let Some((id, o)) = self.busy {
                if id == h.command_id {
                    self.busy = None;
                    if status == GripperStatus::Success {
                        self.done += 1;
                    } else {
                        self.failed += 1;
                        tracing::info!("gripper {:?}: {}", o.request, status.name());
                    }
                }
            }
        }
        if let Some((_, o)) = self.busy {
            if self.stopping.is_none() && gripper_hook::must_stop(&o, health) {
                health
                    .gripper_stops
                    .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                self.stopping = Some(self.request::<gp::Stop>(robot, &Empty)?);
            }
            return Ok(());
        }
        let Some(o) = requests.pop() else {
            return Ok(());
        };
        if gripper_hook::judge_and_count(&o, now, health) != Verdict::Run {
            return Ok(());
        }
        let g = &self.cfg;
        let id = match o.request {
            GripperRequest::Open => {
                self.request::<gp::Move>(robot, &gripper_hook::open_request(g))?
            }
            GripperRequest::Close => {
                self.request::<gp::Grasp>(robot, &gripper_hook::grasp_request(g))?
            }
            GripperRequest::None => return Ok(()),
        };
        self.busy = Some((id, o));
        Ok(())
    }
}
