//! `dgui tobii status|rate HZ|calibrate --address IP`: the Tobii Pro Glasses 2 REST API
//! without the service (before a session, or to check a pair of glasses on the bench).
//! One JSON line on stdout. Exit: 0 ok, 1 the glasses refused or failed, 3 unreachable.

use std::net::IpAddr;
use std::process::ExitCode;

use crate::gaze::tobii_rest::calibration::{self, Verdict};
use crate::gaze::tobii_rest::monitor::{CALIBRATION_LIMIT, CALIBRATION_POLL};
use crate::gaze::tobii_rest::{TobiiRest, REST_PORT};

#[derive(clap::Args, Debug)]
#[command(
    about = "Tobii Pro Glasses 2 REST: status (battery, storage, gaze rate), rate, calibrate"
)]
pub struct Args {
    /// The glasses' address.
    #[arg(long, default_value = crate::gaze::TOBII_DEFAULT_ADDRESS)]
    address: IpAddr,
    #[arg(long, default_value_t = REST_PORT)]
    port: u16,
    #[command(subcommand)]
    what: What,
}

#[derive(clap::Subcommand, Debug)]
enum What {
    /// System status, battery, storage and the gaze rate.
    Status,
    /// Set the gaze rate (`sys_et_freq`: 50 or 100 Hz) and read it back.
    Rate { hz: u32 },
    /// Run the glasses' calibration (the user looks at the calibration target).
    Calibrate,
}

pub fn main(a: Args) -> anyhow::Result<ExitCode> {
    let client = TobiiRest::new(a.address, a.port);
    let unreachable = |e: anyhow::Error| {
        eprintln!("dgui tobii: {e:#}");
        Ok(ExitCode::from(3))
    };
    match a.what {
        What::Status => {
            let status = match client.status() {
                Ok(s) => s,
                Err(e) => return unreachable(e),
            };
            let conf = client.conf()?;
            println!(
                "{}",
                serde_json::json!({"ok": status.status == "ok", "status": status, "conf": conf})
            );
            Ok(if status.status == "ok" {
                ExitCode::SUCCESS
            } else {
                ExitCode::FAILURE
            })
        }
        What::Rate { hz } => {
            anyhow::ensure!(
                crate::gaze::config::GAZE_RATES_HZ.contains(&hz),
                "rate {hz}: the glasses offer {:?} Hz",
                crate::gaze::config::GAZE_RATES_HZ
            );
            if let Err(e) = client.status() {
                return unreachable(e);
            }
            let conf = client.set_et_freq(hz)?;
            println!("{}", serde_json::json!({"ok": true, "conf": conf}));
            Ok(ExitCode::SUCCESS)
        }
        What::Calibrate => {
            eprintln!("dgui tobii: calibrating: the user looks at the calibration target");
            let o = calibration::run(&client, CALIBRATION_LIMIT, CALIBRATION_POLL);
            let ok = o.verdict == Verdict::Calibrated;
            println!("{}", serde_json::json!({"ok": ok, "calibration": o}));
            Ok(match o.verdict {
                Verdict::Calibrated => ExitCode::SUCCESS,
                Verdict::Error if o.calibration_id.is_none() => ExitCode::from(3),
                _ => ExitCode::FAILURE,
            })
        }
    }
}
