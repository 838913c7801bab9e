//! `dgui run --config FILE [--engine fci|test-hook]`: the systemd service (Type=notify).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::ValueEnum;

use crate::appliance::run::{run, RunOptions, EXIT_CONFIG};
use crate::appliance::test_hook::{TestHookEngine, TestVisionHook};
use crate::config;
use crate::contract::engine::RtEngine;
use crate::contract::service_hook::Hooks;

#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
enum Engine {
    /// The RT executive against the robot over FCI.
    Fci,
    /// The RT executive against a self-clocked loopback robot: everything runs, nothing
    /// physical moves (dry run on a bench PC).
    Loopback,
    /// A plain thread that only beats the heartbeat (tests, bench checks of the service
    /// shell); no robot is driven.
    TestHook,
}

#[derive(clap::Args, Debug)]
#[command(about = "Run the dgui controller service (systemd Type=notify)")]
pub struct Args {
    #[arg(long, default_value = "/etc/dgui/dgui.toml")]
    config: PathBuf,
    #[arg(long, value_enum, default_value = "fci")]
    engine: Engine,
    /// Record every executive input and output to this session log (for `dgui replay`).
    #[arg(long)]
    record: Option<PathBuf>,
}

pub fn main(a: Args) -> anyhow::Result<ExitCode> {
    // Before any other thread exists: every later thread inherits the blocked mask.
    let signals = crate::appliance::signals::install()?;
    let loaded = match config::load(&a.config) {
        Ok(l) => l,
        Err(errs) => {
            for w in &errs.warnings {
                eprintln!("{w}");
            }
            eprintln!("{errs}");
            eprintln!("{}", errs.count_line());
            eprintln!(
                "dgui run: refusing to start with an invalid configuration (nothing was started)"
            );
            return Ok(ExitCode::from(EXIT_CONFIG));
        }
    };
    crate::appliance::logging::init(loaded.config.log.level);
    let (engine, hooks): (Box<dyn RtEngine>, Hooks) = match a.engine {
        Engine::Fci => super::wiring::production(
            Box::new(crate::exec::fci_link::FciFactory),
            a.record.clone().or(loaded.config.log.record.clone()),
        ),
        Engine::Loopback => {
            tracing::warn!("loopback engine: no robot is driven");
            super::wiring::production(
                Box::new(crate::exec::engine::LoopbackFactory {
                    start: dgui_rt::kinematics::READY,
                }),
                a.record.clone().or(loaded.config.log.record.clone()),
            )
        }
        Engine::TestHook => {
            let e = TestHookEngine::default();
            let vision = Box::new(TestVisionHook {
                flags: e.flags.clone(),
            });
            tracing::warn!("test-hook engine: no robot is driven");
            (
                Box::new(e),
                Hooks {
                    vision: Some(vision),
                    ..Hooks::default()
                },
            )
        }
    };
    run(loaded, engine, hooks, signals, RunOptions::default())
}
