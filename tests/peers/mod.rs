//! The stock protocol peers from PyPI that `setup/install-python.sh` installs (one venv
//! per set: `fci5`, `fr3`, `eyes`). A test that needs one asks here; without the venv
//! (plain `cargo test` on a machine that never ran the setup) it is told to skip, and the
//! message says how to install it. `./run.sh test` always installs them.
#![allow(dead_code)]

use std::path::PathBuf;

/// The venv's python for `set`, or None (with the reason printed) when it is missing.
pub fn python(set: &str) -> Option<PathBuf> {
    let root = std::env::var_os("DGUI_PY")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/py"));
    let py = root.join(set).join("bin/python");
    if py.exists() {
        Some(py)
    } else {
        eprintln!(
            "SKIP: the stock peers venv `{set}` is missing ({}); run `bash setup/install-python.sh`",
            py.display()
        );
        None
    }
}
