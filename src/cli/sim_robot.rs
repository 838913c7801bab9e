//! `dgui sim-robot`: a simulated Franka Panda (FCI v5) with a Franka Hand on loopback.

use std::net::IpAddr;
use std::process::ExitCode;
use std::time::Duration;

use dgui_rt::time::{Clock, MonotonicClock};

use crate::sim::panda::{SimConfig, SimPanda};

#[derive(clap::Args, Debug)]
#[command(
    about = "Simulated Franka arm: a Panda at FCI v5 or (--version 10) an FR3 at v10; robot on TCP/UDP 1337, gripper on 1338"
)]
pub struct Args {
    /// Address to serve on (use distinct 127.0.0.N for parallel robots).
    #[arg(long, default_value = "127.0.0.1")]
    listen: IpAddr,
    /// FCI server version to announce: 5 (Panda) or 10 (FR3); others refuse every client.
    #[arg(long, default_value_t = 5)]
    version: u16,
    /// Table surface height in the robot base frame (m).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    table_z: f64,
    /// Contact stiffness of table and blocks (N/m).
    #[arg(long, default_value_t = 5000.0)]
    stiffness: f64,
    /// 2 cm blocks on the table: "x,y[,z];x,y[,z]…" in metres (z = block centre; default
    /// table-z + 0.01). May be repeated.
    #[arg(long, allow_hyphen_values = true)]
    blocks: Vec<String>,
    /// Consecutive lost commands before communication_constraints_violation.
    #[arg(long, default_value_t = 20)]
    loss_limit: u32,
    /// Stop after this many seconds (default: run until killed).
    #[arg(long)]
    seconds: Option<f64>,
}

/// Parses `--blocks` values; errors name the entry and the field.
pub fn parse_blocks(values: &[String], table_z: f64) -> anyhow::Result<Vec<[f64; 3]>> {
    let mut out = Vec::new();
    for (v_idx, value) in values.iter().enumerate() {
        for (e_idx, entry) in value
            .split(';')
            .map(str::trim)
            .filter(|e| !e.is_empty())
            .enumerate()
        {
            let fields: Vec<&str> = entry.split(',').map(str::trim).collect();
            if !(2..=3).contains(&fields.len()) {
                anyhow::bail!(
                    "--blocks value {} entry {} ('{entry}'): expected x,y or x,y,z, got {} field(s)",
                    v_idx + 1,
                    e_idx + 1,
                    fields.len()
                );
            }
            let mut xyz = [0.0, 0.0, table_z + 0.01];
            for (i, f) in fields.iter().enumerate() {
                let name = ["x", "y", "z"][i];
                xyz[i] = f.parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(|| {
                    anyhow::anyhow!(
                        "--blocks value {} entry {} ('{entry}'): field {name}: '{f}' is not a number",
                        v_idx + 1,
                        e_idx + 1
                    )
                })?;
            }
            out.push(xyz);
        }
    }
    Ok(out)
}

pub fn main(a: Args) -> anyhow::Result<ExitCode> {
    if !(a.stiffness.is_finite() && a.stiffness > 0.0) {
        anyhow::bail!(
            "--stiffness must be a positive number of N/m, got {}",
            a.stiffness
        );
    }
    let cfg = SimConfig {
        listen: a.listen,
        server_version: a.version,
        table_z: a.table_z,
        stiffness: a.stiffness,
        blocks: parse_blocks(&a.blocks, a.table_z)?,
        loss_limit: a.loss_limit.max(1),
        ..SimConfig::default()
    };
    let handle = SimPanda::spawn(cfg)?;
    let clock = MonotonicClock;
    let start = clock.now();
    while handle.is_running() {
        if a.seconds
            .is_some_and(|s| clock.since(start).as_secs_f64() >= s)
        {
            break;
        }
        clock.sleep(Duration::from_millis(100).into());
    }
    let w = handle.world();
    eprintln!(
        "sim-robot: {} states sent, {} commands, {} missed, {} malformed, {} foreign, {} sim overruns",
        w.link.states_sent, w.link.commands, w.link.missed_cycles, w.link.malformed, w.link.foreign, w.link.sim_overruns
    );
    handle.shutdown();
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_parse_with_default_height() {
        let b = parse_blocks(&["0.4,0.1; 0.5,-0.1,0.05".into(), "0.3,0".into()], 0.02).unwrap();
        assert_eq!(
            b,
            vec![[0.4, 0.1, 0.03], [0.5, -0.1, 0.05], [0.3, 0.0, 0.03]]
        );
    }

    #[test]
    fn bad_block_names_entry_and_field() {
        let e = parse_blocks(&["0.4,0.1;0.5,abc".into()], 0.0)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("entry 2") && e.contains("field y") && e.contains("abc"),
            "{e}"
        );
    }
}
