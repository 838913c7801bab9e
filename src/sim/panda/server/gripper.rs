//! The gripper side of the simulated Panda's server (TCP :1338 requests, UDP states): the
//! Franka Hand has its own connection and protocol, served from the same 1 kHz loop.

use super::*;

impl Server {
    pub(super) fn accept_gripper(&mut self) {
        while let Ok((stream, peer)) = self.sockets.gripper_listener.accept() {
            info!("sim-robot: gripper TCP connection from {peer}");
            self.stats.gripper_connections += 1;
            self.gripper = Session::new(stream, peer).ok();
        }
    }

    pub(super) fn read_gripper(&mut self) {
        let Some(sess) = &mut self.gripper else {
            return;
        };
        if let ReadOutcome::Closed = sess.read() {
            info!("sim-robot: gripper client {} disconnected", sess.peer);
            self.gripper = None;
            return;
        }
        loop {
            let Some(sess) = &mut self.gripper else {
                return;
            };
            let len = match GripperHeader::frame_len(&sess.rx) {
                Ok(Some(n)) if n <= sess.rx.len() => n,
                Ok(_) => return,
                Err(e) => {
                    warn!(
                        "sim-robot: unparsable gripper request from {}: {e}; closing",
                        sess.peer
                    );
                    self.stats.tcp_protocol_errors += 1;
                    self.gripper = None;
                    return;
                }
            };
            let msg: Vec<u8> = sess.rx.drain(..len).collect();
            if sess.udp_to.is_none() {
                match gp::decode_request::<gp::Connect>(&msg) {
                    Ok((h, req)) => {
                        let ok = req.version == GRIPPER_VERSION;
                        let status = if ok {
                            GripperConnectStatus::Success
                        } else {
                            GripperConnectStatus::IncompatibleLibraryVersion
                        };
                        let mut buf = [0u8; 32];
                        let resp = gp::GripperConnectResponse {
                            status,
                            version: GRIPPER_VERSION,
                        };
                        if let Ok(n) =
                            gp::encode_response::<gp::Connect>(h.command_id, &resp, &mut buf)
                        {
                            sess.tx.extend_from_slice(&buf[..n]);
                        }
                        if ok {
                            let to = SocketAddr::new(sess.peer.ip(), req.udp_port);
                            info!(
                                "sim-robot: gripper client {} connected, states to UDP {to}",
                                sess.peer
                            );
                            sess.udp_to = Some(to);
                        } else {
                            warn!(
                                "sim-robot: refused gripper client {} (version {})",
                                sess.peer, req.version
                            );
                            sess.close_after_flush = true;
                        }
                    }
                    Err(e) => {
                        warn!(
                            "sim-robot: expected gripper Connect from {}: {e}; closing",
                            sess.peer
                        );
                        self.gripper = None;
                        return;
                    }
                }
                continue;
            }
            match handle_gripper_request(
                &mut self.core.world.hand,
                &msg,
                &mut sess.pending,
                &mut sess.tx,
            ) {
                Ok((c, id)) => info!("sim-robot: gripper {c} #{id} started"),
                Err(e) => {
                    warn!(
                        "sim-robot: bad gripper request from {}: {e}; closing",
                        sess.peer
                    );
                    self.stats.tcp_protocol_errors += 1;
                    self.gripper = None;
                    return;
                }
            }
        }
    }

    pub(super) fn send_gripper_state(&mut self) {
        if !self
            .core
            .now_ms
            .is_multiple_of(self.cfg.gripper_period_ms.max(1))
        {
            return;
        }
        let Some(to) = self.gripper.as_ref().and_then(|s| s.udp_to) else {
            return;
        };
        let hand = &self.core.world.hand;
        let st = GripperState {
            message_id: self.core.now_ms as u32,
            width: hand.width,
            max_width: hand.max_width,
            is_grasped: hand.grasped,
            temperature: hand.temperature,
        };
        let mut buf = [0u8; GripperState::WIRE_LEN];
        if st.encode(&mut buf).is_ok() {
            let _ = self.sockets.gripper_udp.send_to(&buf, to);
        }
    }
}
