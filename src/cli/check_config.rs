//! `dgui check-config FILE`: exit 0 with a summary of the effective configuration, or 1
//! listing every error as `file:line:column: field: message`.

use std::path::PathBuf;
use std::process::ExitCode;

use crate::config;

#[derive(clap::Args, Debug)]
#[command(about = "Validate a dgui configuration file (nothing is started or connected)")]
pub struct Args {
    /// The configuration file, e.g. /etc/dgui/dgui.toml
    file: PathBuf,
    /// Print only errors and warnings.
    #[arg(short, long)]
    quiet: bool,
}

pub fn main(a: Args) -> anyhow::Result<ExitCode> {
    match config::load(&a.file) {
        Ok(loaded) => {
            for w in &loaded.warnings {
                eprintln!("{w}");
            }
            if !a.quiet {
                println!("{}: OK", a.file.display());
                println!("{}", config::summary::summary(&loaded.config));
            }
            Ok(ExitCode::SUCCESS)
        }
        Err(errs) => {
            for w in &errs.warnings {
                eprintln!("{w}");
            }
            eprintln!("{errs}");
            eprintln!("{}", errs.count_line());
            Ok(ExitCode::FAILURE)
        }
    }
}
