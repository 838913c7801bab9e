//! `dgui replay LOG`: run a recorded session back through the executive and report any
//! difference from the recorded commands.

use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args, Debug)]
#[command(about = "Replay a session log through the executive and compare every command")]
pub struct Args {
    /// Session log written by `dgui run`/`dgui sim` with --record.
    log: PathBuf,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
    /// LOG is an events record (`[events] record`): replay it through the gates of this
    /// dgui.toml's `[events]` outputs and compare every decision.
    #[arg(long, value_name = "DGUI_TOML")]
    events: Option<PathBuf>,
}

pub fn main(a: Args) -> anyhow::Result<ExitCode> {
    if let Some(cfg) = &a.events {
        return super::replay_events::main(cfg, &a.log, a.json);
    }
    let (cfg, recs) = crate::exec::log::read(&a.log)?;
    let rep = crate::exec::log::replay(cfg, &recs);
    if a.json {
        let first = rep
            .first
            .map(|m| format!("{{\"record\":{},\"message_id\":{}}}", m.index, m.message_id))
            .unwrap_or_else(|| "null".into());
        println!(
            "{{\"records\":{},\"ticks\":{},\"mismatches\":{},\"first\":{first}}}",
            rep.records, rep.ticks, rep.mismatches
        );
    } else {
        println!(
            "{}: {} records, {} ticks replayed, {} mismatches",
            a.log.display(),
            rep.records,
            rep.ticks,
            rep.mismatches
        );
        if let Some(m) = rep.first {
            println!("first mismatch at record {} (message_id {}):\n  recorded {:?} mode {:#x}\n  replayed {:?} mode {:#x}", m.index, m.message_id, m.recorded, m.recorded_mode, m.replayed, m.replayed_mode);
        }
    }
    Ok(if rep.mismatches == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
