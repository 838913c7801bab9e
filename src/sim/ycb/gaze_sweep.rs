//! `dgui bench ycb --gaze good,typical,poor --seeds N`: the gaze sweep. For each preset of
//! the measured error model, the same seeds run twice on the virtual clock — the paper's
//! pipeline, then with robust selection on (fixation filter, capture, drift correction) —
//! and it prints score, time, re-arms, unintended activations and the drift estimate's
//! error beside the targets.

use std::process::ExitCode;
use std::sync::Mutex;

use serde_json::json;

use super::bench::mean_sd;
use super::gaze_watch::GazeStats;
use super::params::UserParams;
use super::session::{SessionOptions, SessionResult};
use super::virtual_session::run_virtual;
use crate::interface::GazeRobust;
use crate::sim::gaze_model::GazePreset;

pub struct SweepArgs {
    pub presets: Vec<GazePreset>,
    pub seeds: u64,
    pub first_seed: u64,
    pub blocks: usize,
    pub timeout: f64,
    pub width: u32,
    pub height: u32,
    /// Sessions run side by side (threads).
    pub jobs: usize,
    pub sides: Vec<Side>,
    pub drift_bound: f64,
    pub gaze_hold_still_deg: f64,
}

/// One side of the comparison.
#[derive(Copy, Clone, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Side {
    Off,
    On,
}

struct Run {
    preset: GazePreset,
    robust: bool,
    seed: u64,
    r: SessionResult,
    g: GazeStats,
    wall_s: f64,
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

fn pm(v: Option<(f64, f64)>) -> String {
    v.map_or("-".into(), |(m, s)| format!("{m:.1} ± {s:.1}"))
}

pub fn run(a: SweepArgs) -> anyhow::Result<ExitCode> {
    let mut plan = vec![];
    for &p in &a.presets {
        for robust in [false, true] {
            if !a
                .sides
                .contains(if robust { &Side::On } else { &Side::Off })
            {
                continue;
            }
            for seed in a.first_seed..a.first_seed + a.seeds {
                plan.push((p, robust, seed));
            }
        }
    }
    eprintln!(
        "bench ycb --gaze: {} sessions ({} presets × robust {:?} × {} seeds × {} blocks), virtual clock, {} at a time",
        plan.len(),
        a.presets.len(),
        a.sides,
        a.seeds,
        a.blocks,
        a.jobs
    );
    let next = Mutex::new(0usize);
    let runs: Mutex<Vec<Run>> = Mutex::new(vec![]);
    let failed: Mutex<Vec<String>> = Mutex::new(vec![]);
    std::thread::scope(|s| {
        for _ in 0..a.jobs.max(1) {
            s.spawn(|| loop {
                let i = {
                    let mut n = next.lock().unwrap_or_else(|e| e.into_inner());
                    let i = *n;
                    *n += 1;
                    i
                };
                let Some(&(preset, robust, seed)) = plan.get(i) else {
                    break;
                };
                let o = SessionOptions {
                    seed,
                    blocks: a.blocks,
                    timeout_s: a.timeout,
                    width: a.width,
                    height: a.height,
                    user: UserParams::preset(preset),
                    robust: if robust {
                        GazeRobust {
                            drift_bound_deg: a.drift_bound,
                            ..GazeRobust::ON
                        }
                    } else {
                        GazeRobust::OFF
                    },
                    progress: false,
                    gaze_hold_still_deg: a.gaze_hold_still_deg,
                    ..SessionOptions::default()
                };
                match run_virtual(&o, None) {
                    Ok(v) => {
                        let line = json!({"bench": "ycb-gaze", "preset": preset.name(),
                            "robust": robust, "seed": seed, "blocks": a.blocks,
                            "score": v.result.score, "max_score": v.result.max_score,
                            "total_s": v.result.total_s, "completed": v.result.completed,
                            "rearms": v.result.rearms, "gave_up": v.result.gave_up,
                            "sim_s": v.sim_s, "wall_s": v.wall_s, "gaze": v.gaze});
                        println!("{line}");
                        eprintln!(
                            "  {:<8} robust {:<3} seed {seed}: {}/{} in {:.0} s, re-arms {}, unintended {}, wall {:.0} s",
                            preset.name(),
                            if robust { "on" } else { "off" },
                            v.result.score,
                            v.result.max_score,
                            v.result.total_s,
                            v.result.rearms,
                            v.gaze.unintended,
                            v.wall_s
                        );
                        runs.lock().unwrap_or_else(|e| e.into_inner()).push(Run {
                            preset,
                            robust,
                            seed,
                            wall_s: v.wall_s,
                            r: v.result,
                            g: v.gaze,
                        });
                    }
                    Err(e) => failed
                        .lock()
                        .unwrap_or_else(|e| e.into_inner())
                        .push(format!("{} seed {seed}: {e:#}", preset.name())),
                }
            });
        }
    });
    let mut runs = runs.into_inner().unwrap_or_else(|e| e.into_inner());
    runs.sort_by_key(|r| (r.preset as u8, r.robust, r.seed));
    let failed = failed.into_inner().unwrap_or_else(|e| e.into_inner());
    print_table(&a, &runs);
    for f in &failed {
        eprintln!("  FAILED: {f}");
    }
    Ok(if failed.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

fn print_table(a: &SweepArgs, runs: &[Run]) {
    println!();
    println!(
        "  preset   robust  runs  score           median time  re-arms  recal  unintended/session  drift err mean  30 s after slip (≤0.5°)"
    );
    for &p in &a.presets {
        for robust in [false, true] {
            let rs: Vec<&Run> = runs
                .iter()
                .filter(|r| r.preset == p && r.robust == robust)
                .collect();
            if rs.is_empty() {
                continue;
            }
            let max = rs[0].r.max_score;
            let score = mean_sd(&rs.iter().map(|r| r.r.score as f64).collect::<Vec<_>>());
            let t = median(rs.iter().map(|r| r.r.total_s).collect());
            let re = mean_sd(&rs.iter().map(|r| r.r.rearms as f64).collect::<Vec<_>>());
            let rc = mean_sd(
                &rs.iter()
                    .map(|r| r.g.recalibrations as f64)
                    .collect::<Vec<_>>(),
            );
            let un = mean_sd(&rs.iter().map(|r| r.g.unintended as f64).collect::<Vec<_>>());
            let un_max = rs.iter().map(|r| r.g.unintended).max().unwrap_or(0);
            let de = mean_sd(
                &rs.iter()
                    .filter_map(|r| r.g.drift_err_mean_deg)
                    .collect::<Vec<_>>(),
            );
            let after: Vec<f64> = rs
                .iter()
                .flat_map(|r| r.g.drift_err_after_slip_deg.iter().copied())
                .collect();
            let ok = after.iter().filter(|e| **e <= 0.5).count();
            let after_s = if after.is_empty() {
                "no slips".to_string()
            } else {
                format!(
                    "{ok}/{} (mean {:.2}°)",
                    after.len(),
                    after.iter().sum::<f64>() / after.len() as f64
                )
            };
            println!(
                "  {:<8} {:<6}  {:>4}  {:<15} {:>9}    {:<7}  {:<5}  {:<18}  {:<14}  {}",
                p.name(),
                if robust { "on" } else { "off" },
                rs.len(),
                format!("{} /{max}", pm(score)),
                t.map_or("-".into(), |t| format!("{t:.0} s")),
                pm(re),
                rc.map_or("-".into(), |(m, _)| format!("{m:.1}")),
                format!("{} (max {un_max})", pm(un)),
                de.map_or("-".into(), |(m, s)| format!("{m:.2} ± {s:.2}°")),
                after_s
            );
        }
    }
    let wall: f64 = runs.iter().map(|r| r.wall_s).sum();
    let seeds: Vec<u64> = runs.iter().map(|r| r.seed).collect();
    println!(
        "  {} sessions, seeds {:?}..={:?}, {wall:.0} s wall in sessions",
        runs.len(),
        seeds.iter().min(),
        seeds.iter().max()
    );
    println!(
        "  targets (issue 13): typical ≥ 14/16 mean over ≥ 5 seeds, median ≤ 600 s; poor ≥ 12/16 with robust on; unintended ≤ 1 per 8-block session; drift estimate within 0.5° 30 s after a slip"
    );
}
