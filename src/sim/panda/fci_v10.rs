//! The simulator's FCI v10 face: requests transcoded to the v5 messages the services
//! handle, their answers transcoded back, and GetRobotModel answered with the arm's URDF
//! (v10 clients build their dynamics model from it; pylibfranka asks while constructing a
//! `Robot`). See `dgui_rt::fci::v10` for what changed.

use dgui_rt::fci::v10;
use dgui_rt::fci::{CodecError, CommandHeader, ProtocolVersion, HEADER_LEN};

/// What one incoming v10 request becomes.
pub(super) enum Inbound {
    /// The v5 form, for the services.
    V5(Vec<u8>),
    /// GetRobotModel with this command id: answer with [`robot_model_answer`].
    RobotModel(u32),
}

pub(super) fn inbound(proto: ProtocolVersion, msg: Vec<u8>) -> Result<Inbound, CodecError> {
    if proto == ProtocolVersion::V5 {
        return Ok(Inbound::V5(msg));
    }
    let h = CommandHeader::decode(&msg)?;
    if h.command == v10::GET_ROBOT_MODEL {
        if h.size as usize != HEADER_LEN {
            return Err(CodecError::SizeMismatch {
                header_size: h.size,
                expected: HEADER_LEN,
            });
        }
        return Ok(Inbound::RobotModel(h.command_id));
    }
    let mut out = [0u8; v10::MAX_FIXED_MESSAGE];
    let n = v10::request_from_v10(&msg, &mut out)?;
    Ok(Inbound::V5(out[..n].to_vec()))
}

/// Appends the v5 responses in `v5` (whole messages) to `tx` in the session's version.
pub(super) fn outbound(proto: ProtocolVersion, v5: &[u8], tx: &mut Vec<u8>) {
    if proto == ProtocolVersion::V5 {
        tx.extend_from_slice(v5);
        return;
    }
    let mut rest = v5;
    while let Ok(Some(len)) = CommandHeader::frame_len(rest) {
        let Some(msg) = rest.get(..len) else { break };
        let mut out = [0u8; v10::MAX_FIXED_MESSAGE];
        if let Ok(n) = v10::response_to_v10(msg, &mut out) {
            tx.extend_from_slice(&out[..n]);
        }
        rest = &rest[len..];
    }
}

pub(super) fn robot_model_answer(command_id: u32, urdf: &str, tx: &mut Vec<u8>) {
    let mut head = [0u8; HEADER_LEN + 1];
    if v10::tcp::encode_robot_model_header(command_id, urdf.len(), &mut head).is_ok() {
        tx.extend_from_slice(&head);
        tx.extend_from_slice(urdf.as_bytes());
    }
}
