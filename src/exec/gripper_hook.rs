//! The gripper task: executes the executive's open/close requests on the Franka Hand, on
//! its own thread (gripper commands block for up to seconds; never on the RT thread).
//! Close is a grasp with a wide tolerance, so it succeeds on any block and reports
//! whether something was caught.

use std::net::ToSocketAddrs;
use std::time::Duration;

use dgui_rt::executive::GripperRequest;
use dgui_rt::queue::Rx;
use tokio::task::JoinHandle;

use crate::contract::service_hook::{HookContext, ServiceHook};
use crate::robot::gripper::{GripperClient, GripperOptions};

pub struct GripperHook {
    pub requests: Rx<GripperRequest>,
}

impl ServiceHook for GripperHook {
    fn name(&self) -> &'static str {
        "gripper"
    }

    fn spawn(self: Box<Self>, ctx: HookContext) -> JoinHandle<anyhow::Result<()>> {
        tokio::task::spawn_blocking(move || run(self.requests, ctx))
    }
}

fn run(mut requests: Rx<GripperRequest>, ctx: HookContext) -> anyhow::Result<()> {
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
    let opts = GripperOptions {
        connect_timeout: Duration::from_millis(500),
        ..GripperOptions::default()
    };
    let mut client: Option<GripperClient> = None;
    let mut warned = false;
    while !*ctx.shutdown.borrow() {
        if client.is_none() {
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
                    std::thread::sleep(Duration::from_millis(500));
                    continue;
                }
            }
        }
        let Some(req) = requests.pop() else {
            std::thread::sleep(Duration::from_millis(10));
            continue;
        };
        let Some(c) = client.as_mut() else { continue };
        let r = match req {
            GripperRequest::Open => c.move_to(g.open_width_m, g.speed_mps).map(|_| true),
            GripperRequest::Close => c.grasp(0.0, g.speed_mps, g.force_n, 0.0, g.open_width_m),
            GripperRequest::None => Ok(true),
        };
        match r {
            Ok(caught) => tracing::info!(
                "gripper {req:?} done{}",
                if req == GripperRequest::Close && caught {
                    ": object held"
                } else {
                    ""
                }
            ),
            Err(e) => {
                tracing::error!("gripper {req:?} failed: {e}");
                client = None;
            }
        }
    }
    Ok(())
}
