//! The gripper task of the controller in lockstep: the executive's open/close requests,
//! one at a time as `exec::gripper_hook` runs them (open = Move to the open width, close
//! = Grasp with a wide tolerance), encoded with the gripper wire codec and handed to the
//! simulated hand's request handler; the command's status response is decoded from the
//! hand's TCP bytes when the fingers are done.

use dgui_rt::executive::GripperRequest;
use dgui_rt::fci::gripper::{
    self as gp, GraspEpsilon, GraspRequest, GripperConnectRequest, GripperConnectStatus,
    GripperHeader, GripperMoveRequest, GripperService, GripperStatus, GRIPPER_VERSION,
};
use dgui_rt::queue::Rx;

use crate::config::GripperConfig;
use crate::sim::panda::lockstep::LockstepPanda;

pub struct VirtualGripper {
    cfg: GripperConfig,
    next_id: u32,
    rx: Vec<u8>,
    busy: Option<(u32, GripperRequest)>,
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

    /// Reads the hand's answers, then starts the next queued request if idle.
    pub fn poll(
        &mut self,
        robot: &mut LockstepPanda,
        requests: &mut Rx<GripperRequest>,
    ) -> anyhow::Result<()> {
        robot.take_gripper_tx(&mut self.rx);
        while let Some(n) = GripperHeader::frame_len(&self.rx)? {
            if n > self.rx.len() {
                break;
            }
            let msg: Vec<u8> = self.rx.drain(..n).collect();
            let (h, status) = gp::decode_status_response(&msg)?;
            if let Some((id, req)) = self.busy {
                if id == h.command_id {
                    self.busy = None;
                    if status == GripperStatus::Success {
                        self.done += 1;
                    } else {
                        self.failed += 1;
                        tracing::info!("gripper {req:?}: {}", status.name());
                    }
                }
            }
        }
        if self.busy.is_some() {
            return Ok(());
        }
        let Some(req) = requests.pop() else {
            return Ok(());
        };
        let g = &self.cfg;
        let id = match req {
            GripperRequest::Open => {
                let r = GripperMoveRequest {
                    width: g.open_width_m,
                    speed: g.speed_mps,
                };
                self.request::<gp::Move>(robot, &r)?
            }
            GripperRequest::Close => {
                let r = GraspRequest {
                    width: 0.0,
                    epsilon: GraspEpsilon {
                        inner: 0.0,
                        outer: g.open_width_m,
                    },
                    speed: g.speed_mps,
                    force: g.force_n,
                };
                self.request::<gp::Grasp>(robot, &r)?
            }
            GripperRequest::None => return Ok(()),
        };
        self.busy = Some((id, req));
        Ok(())
    }
}
