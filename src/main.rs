//! `dgui <command> …`; the command tree lives in `dgui::cli`.

fn main() -> std::process::ExitCode {
    dgui::cli::main_from(std::env::args_os())
}
