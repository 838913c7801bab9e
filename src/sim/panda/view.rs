//! The simulated world as observers (the synthetic user, the scene camera) read it: from
//! the free-running simulator's published snapshot, or from a lockstep driver that fills
//! it from the core itself at the instant the observer runs.

use std::sync::Mutex;

use dgui_rt::fci::RobotMode;

use super::core::{iso_from_column_major, PandaCore};
use super::{BlockPose, SimHandle, WorldSnapshot};

pub trait WorldView: Send + Sync {
    /// The world as of the last robot cycle.
    fn world(&self) -> WorldSnapshot;
}

impl WorldView for SimHandle {
    fn world(&self) -> WorldSnapshot {
        SimHandle::world(self)
    }
}

/// A snapshot a single-threaded driver sets before each observer call. The mutex only
/// satisfies `Sync`; nothing contends for it.
#[derive(Default)]
pub struct SharedSnapshot(pub Mutex<WorldSnapshot>);

impl SharedSnapshot {
    pub fn set_from(&self, core: &PandaCore) {
        let mut w = self.0.lock().unwrap_or_else(|e| e.into_inner());
        fill_from_core(core, &mut w);
    }
}

impl WorldView for SharedSnapshot {
    fn world(&self) -> WorldSnapshot {
        self.0.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }
}

/// Everything of a snapshot that comes from the core (not the link or the clients).
pub fn fill_from_core(core: &PandaCore, w: &mut WorldSnapshot) {
    let st = core.state();
    let tcp = core.hand_tcp();
    w.message_id = st.message_id;
    w.q = st.q;
    w.dq = st.dq;
    w.ee = iso_from_column_major(&st.o_t_ee);
    w.hand_tcp = tcp;
    w.robot_mode = st.robot_mode().unwrap_or(RobotMode::Other);
    w.errors = st.error_mask();
    w.reflex_reason = st.reflex_mask();
    w.external_wrench = core.wrench();
    w.gripper_width = core.world.hand.width;
    w.gripper_grasped = core.world.hand.grasped;
    w.blocks.clear();
    let held = core.world.held_block();
    for i in 0..core.world.blocks.len() {
        if let Some(pose) = core.world.block_pose(i, &tcp) {
            w.blocks.push(BlockPose {
                pose,
                grasped: held == Some(i),
            });
        }
    }
    w.success_rate = st.control_command_success_rate;
}
