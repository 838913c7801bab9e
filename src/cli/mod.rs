//! The top of the house: `dgui <command>` parsed by one clap command tree, and the one
//! production wiring ([`wiring`]) that the service, the simulated session and the benches
//! share.

use std::ffi::OsString;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

pub mod check_config;
pub mod ctl;
pub mod export_csv;
pub mod inspect;
pub mod marker_args;
pub mod print_layout;
pub mod render_test_frame;
pub mod replay;
pub mod replay_events;
pub mod run;
pub mod sim;
pub mod sim_arm;
pub mod sim_glasses;
pub mod sim_neon;
pub mod sim_robot;
pub mod tobii;
pub mod wiring;

#[derive(Parser, Debug)]
#[command(
    name = "dgui",
    about = "dgui — gaze-driven D-GUI controller for assistive robot arms",
    disable_help_subcommand = true
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// The main job: a closed-loop simulated YCB Block Pick-and-Place session.
    Sim(sim::Args),
    /// The controller service (systemd Type=notify).
    Run(run::Args),
    /// Validate a configuration file and exit 0/1.
    CheckConfig(check_config::Args),
    /// Talk to a running service: status, arm, disarm, pause, resume, reset-estop, …
    Ctl(ctl::Args),
    /// Simulated Franka arm speaking FCI: Panda v5 or FR3 v10 (robot :1337, gripper :1338).
    SimRobot(sim_robot::Args),
    /// Simulated Tobii Pro Glasses 2 (gaze JSON + scene video).
    SimGlasses(sim_glasses::Args),
    /// Tobii Pro Glasses 2 REST without the service: status, rate, calibrate.
    Tobii(tobii::Args),
    /// The interface at true size for printing (PNG, SVG or PDF).
    PrintLayout(print_layout::Args),
    /// Detect markers and zones in an image (setup tool).
    Inspect(inspect::Args),
    /// A synthetic scene-camera frame of the configured interface.
    RenderTestFrame(render_test_frame::Args),
    /// Run a recorded session log back through the executive.
    Replay(replay::Args),
    /// A layout as the authors' button-map CSV (reads back without loss).
    ExportCsv(export_csv::Args),
    /// Benchmarks: core | link | loop | vision | gaze | ycb.
    #[command(subcommand)]
    Bench(crate::bench::Bench),
}

/// `dgui …` from an argument list (argv[0] first). Usage errors print and give exit 2,
/// `--help` prints and gives 0.
pub fn main_from<I, T>(args: I) -> ExitCode
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let cli = match Cli::try_parse_from(args) {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return ExitCode::from(if e.use_stderr() { 2 } else { 0 });
        }
    };
    if is_filter(&cli.command) {
        quiet_broken_pipe();
    }
    let name = command_name(&cli.command);
    // The service sets its own logging from its configuration; every tool logs the same way.
    if !matches!(cli.command, Command::Run(_)) {
        crate::appliance::logging::init_tool(match cli.command {
            Command::SimRobot(_) => "info",
            _ => "warn",
        });
    }
    match dispatch(cli.command) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("dgui {name}: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn dispatch(c: Command) -> anyhow::Result<ExitCode> {
    match c {
        Command::Sim(a) => sim::main(a),
        Command::Run(a) => run::main(a),
        Command::CheckConfig(a) => check_config::main(a),
        Command::Ctl(a) => ctl::main(a),
        Command::SimRobot(a) => sim_robot::main(a),
        Command::SimGlasses(a) => sim_glasses::main(a),
        Command::Tobii(a) => tobii::main(a),
        Command::PrintLayout(a) => print_layout::main(a),
        Command::Inspect(a) => inspect::main(a),
        Command::RenderTestFrame(a) => render_test_frame::main(a),
        Command::Replay(a) => replay::main(a),
        Command::ExportCsv(a) => export_csv::main(a),
        Command::Bench(b) => crate::bench::main(b, wiring::production),
    }
}

fn command_name(c: &Command) -> &'static str {
    match c {
        Command::Sim(_) => "sim",
        Command::Run(_) => "run",
        Command::CheckConfig(_) => "check-config",
        Command::Ctl(_) => "ctl",
        Command::SimRobot(_) => "sim-robot",
        Command::SimGlasses(_) => "sim-glasses",
        Command::Tobii(_) => "tobii",
        Command::PrintLayout(_) => "print-layout",
        Command::Inspect(_) => "inspect",
        Command::RenderTestFrame(_) => "render-test-frame",
        Command::Replay(_) => "replay",
        Command::ExportCsv(_) => "export-csv",
        Command::Bench(_) => "bench",
    }
}

/// The commands that only print for a reader (`dgui inspect --json | head`). Never the
/// service, the simulators or the benches: they write into pipes to ffmpeg children, and
/// with SIGPIPE at its default a decoder that crashed would kill the arm's controller.
fn is_filter(c: &Command) -> bool {
    matches!(
        c,
        Command::CheckConfig(_)
            | Command::PrintLayout(_)
            | Command::Inspect(_)
            | Command::RenderTestFrame(_)
            | Command::Replay(_)
    )
}

/// `dgui inspect --json | head` closes our stdout early: Rust ignores SIGPIPE, so the next
/// `println!` would panic with "Broken pipe". Restoring the default action ends the
/// program quietly, as every Unix filter does.
fn quiet_broken_pipe() {
    // SAFETY: resetting a signal disposition to its default before any thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}
