//! The v10 `RobotState` datagram: v5's fields as 32-bit floats, plus the link
//! accelerometers, 1377 bytes. Decoded into the v5 [`RobotState`] (f64), as libfranka
//! decodes it into `franka::RobotState`.

use crate::fci::errors::ERROR_COUNT;
use crate::fci::wire::{wire_struct, Reader, WireField, Writer};
use crate::fci::{CodecError, RobotState};

wire_struct! {
    /// `research_interface::robot::RobotState` at version 10, field for field.
    pub struct RobotStateV10 {
        pub message_id: u64,
        pub o_t_ee: [f32; 16],
        pub o_t_ee_d: [f32; 16],
        pub f_t_ee: [f32; 16],
        pub ee_t_k: [f32; 16],
        pub f_t_ne: [f32; 16],
        pub ne_t_ee: [f32; 16],
        pub m_ee: f32,
        pub i_ee: [f32; 9],
        pub f_x_cee: [f32; 3],
        pub m_load: f32,
        pub i_load: [f32; 9],
        pub f_x_cload: [f32; 3],
        pub elbow: [f32; 2],
        pub elbow_d: [f32; 2],
        pub tau_j: [f32; 7],
        pub tau_j_d: [f32; 7],
        pub dtau_j: [f32; 7],
        pub q: [f32; 7],
        pub q_d: [f32; 7],
        pub dq: [f32; 7],
        pub dq_d: [f32; 7],
        pub ddq_d: [f32; 7],
        pub joint_contact: [f32; 7],
        pub cartesian_contact: [f32; 6],
        pub joint_collision: [f32; 7],
        pub cartesian_collision: [f32; 6],
        pub tau_ext_hat_filtered: [f32; 7],
        pub o_f_ext_hat_k: [f32; 6],
        pub k_f_ext_hat_k: [f32; 6],
        pub o_dp_ee_d: [f32; 6],
        pub o_ddp_o: [f32; 3],
        pub elbow_c: [f32; 2],
        pub delbow_c: [f32; 2],
        pub ddelbow_c: [f32; 2],
        pub o_t_ee_c: [f32; 16],
        pub o_dp_ee_c: [f32; 6],
        pub o_ddp_ee_c: [f32; 6],
        pub theta: [f32; 7],
        pub dtheta: [f32; 7],
        /// Links 1–6, (x, y, z) each; joint 7 has none. dgui does not use them.
        pub accelerometer_top: [[f32; 3]; 6],
        pub accelerometer_bottom: [[f32; 3]; 6],
        pub motion_generator_mode: u8,
        pub controller_mode: u8,
        pub errors: [bool; ERROR_COUNT],
        pub reflex_reason: [bool; ERROR_COUNT],
        pub robot_mode: u8,
        pub control_command_success_rate: f32,
    }
}

/// Bytes in a v10 state datagram.
pub const STATE_LEN: usize = RobotStateV10::WIRE_LEN;

/// Field names shared by both layouts, so one list drives both directions.
macro_rules! float_fields {
    ($m:ident) => {
        $m!(
            o_t_ee,
            o_t_ee_d,
            f_t_ee,
            ee_t_k,
            f_t_ne,
            ne_t_ee,
            i_ee,
            f_x_cee,
            i_load,
            f_x_cload,
            elbow,
            elbow_d,
            tau_j,
            tau_j_d,
            dtau_j,
            q,
            q_d,
            dq,
            dq_d,
            ddq_d,
            joint_contact,
            cartesian_contact,
            joint_collision,
            cartesian_collision,
            tau_ext_hat_filtered,
            o_f_ext_hat_k,
            k_f_ext_hat_k,
            o_dp_ee_d,
            o_ddp_o,
            elbow_c,
            delbow_c,
            ddelbow_c,
            o_t_ee_c,
            o_dp_ee_c,
            o_ddp_ee_c,
            theta,
            dtheta
        )
    };
}

fn widen<const N: usize>(a: &[f32; N]) -> [f64; N] {
    a.map(f64::from)
}

fn narrow<const N: usize>(a: &[f64; N]) -> [f32; N] {
    a.map(|v| v as f32)
}

impl RobotStateV10 {
    fn copy_into(&self, out: &mut RobotState) {
        macro_rules! copy {
            ($($f:ident),*) => { $( out.$f = widen(&self.$f); )* };
        }
        float_fields!(copy);
        out.message_id = self.message_id;
        out.m_ee = f64::from(self.m_ee);
        out.m_load = f64::from(self.m_load);
        out.motion_generator_mode = self.motion_generator_mode;
        out.controller_mode = self.controller_mode;
        out.errors = self.errors;
        out.reflex_reason = self.reflex_reason;
        out.robot_mode = self.robot_mode;
        out.control_command_success_rate = f64::from(self.control_command_success_rate);
    }

    fn from_v5(s: &RobotState) -> RobotStateV10 {
        let mut out = RobotStateV10::default();
        macro_rules! copy {
            ($($f:ident),*) => { $( out.$f = narrow(&s.$f); )* };
        }
        float_fields!(copy);
        out.message_id = s.message_id;
        out.m_ee = s.m_ee as f32;
        out.m_load = s.m_load as f32;
        out.motion_generator_mode = s.motion_generator_mode;
        out.controller_mode = s.controller_mode;
        out.errors = s.errors;
        out.reflex_reason = s.reflex_reason;
        out.robot_mode = s.robot_mode;
        out.control_command_success_rate = s.control_command_success_rate as f32;
        out
    }
}

/// Decodes one v10 datagram into `out` (exactly [`STATE_LEN`] bytes); on error `out` is
/// unchanged. The v10-only accelerometer readings are dropped.
pub fn decode_state_into(out: &mut RobotState, bytes: &[u8]) -> Result<(), CodecError> {
    if bytes.len() < STATE_LEN {
        return Err(CodecError::Truncated {
            needed: STATE_LEN,
            got: bytes.len(),
        });
    }
    if bytes.len() != STATE_LEN {
        return Err(CodecError::WrongLength {
            expected: STATE_LEN,
            got: bytes.len(),
        });
    }
    let wire = RobotStateV10::read(&mut Reader::new(bytes))?;
    wire.copy_into(out);
    Ok(())
}

/// Encodes `s` as a v10 datagram (doubles rounded to floats, accelerometers zero).
pub fn encode_state(s: &RobotState, out: &mut [u8]) -> Result<usize, CodecError> {
    let mut w = Writer::new(out, STATE_LEN)?;
    RobotStateV10::from_v5(s).write(&mut w);
    Ok(w.position())
}
