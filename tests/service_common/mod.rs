//! The real `dgui run` binary in a scratch directory with the shipped config pointed at
//! loopback test hosts, and `dgui ctl` against its control socket.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

#[path = "../appliance_common/site.rs"]
mod site;

pub struct Service {
    pub child: Child,
    pub socket: PathBuf,
    pub dir: PathBuf,
}

impl Service {
    /// `tag` names the scratch directory; `edit` changes the shipped dgui.toml further;
    /// `files` are extra (path, text) pairs written under the directory first.
    pub fn start(
        tag: &str,
        robot: &str,
        glasses: &str,
        edit: impl Fn(String) -> String,
        files: &[(&str, &str)],
    ) -> Service {
        let dir = std::env::temp_dir().join(format!("dgui-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
        for rel in [
            "camera/tobii-g2-1080p.toml",
            "layouts/default.toml",
            "profiles/default.toml",
        ] {
            let to = dir.join(rel);
            std::fs::create_dir_all(to.parent().unwrap()).unwrap();
            std::fs::copy(repo.join("config").join(rel), to).unwrap();
        }
        for (rel, text) in files {
            std::fs::write(dir.join(rel), text).unwrap();
        }
        let socket = dir.join("control");
        let shipped = std::fs::read_to_string(repo.join("config/dgui.toml")).unwrap();
        let cfg = site::with_site_values(&shipped, robot)
            .replace(
                "address = \"192.168.71.50\"",
                &format!("address = \"{glasses}\""),
            )
            .replace(
                "socket = \"/run/dgui/control\"",
                &format!("socket = \"{}\"", socket.display()),
            );
        std::fs::write(dir.join("dgui.toml"), edit(cfg)).unwrap();
        let child = Command::new(env!("CARGO_BIN_EXE_dgui"))
            .args(["run", "--config"])
            .arg(dir.join("dgui.toml"))
            .env_remove("NOTIFY_SOCKET")
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(dir.join("stderr.log")).unwrap())
            .spawn()
            .unwrap();
        Service { child, socket, dir }
    }

    /// One `dgui ctl` request (words split on spaces); None if no JSON came back.
    pub fn ctl(&self, cmd: &str) -> Option<serde_json::Value> {
        let mut c = Command::new(env!("CARGO_BIN_EXE_dgui"));
        c.args(["ctl", "--socket"]).arg(&self.socket);
        for w in cmd.split_whitespace() {
            c.arg(w);
        }
        let out = c.output().ok()?;
        serde_json::from_slice(&out.stdout).ok()
    }

    pub fn log(&self) -> String {
        std::fs::read_to_string(self.dir.join("stderr.log")).unwrap_or_default()
    }

    /// Polls `status` until `f` holds; on timeout fails with the last status and the log.
    pub fn status_until(
        &self,
        what: &str,
        ms: u64,
        f: impl Fn(&serde_json::Value) -> bool,
    ) -> serde_json::Value {
        let t = Instant::now();
        loop {
            if let Some(s) = self.ctl("status") {
                if f(&s) {
                    return s;
                }
            }
            if t.elapsed() > Duration::from_millis(ms) {
                panic!(
                    "timed out waiting for {what}; last status {:?}\n--- service log ---\n{}",
                    self.ctl("status"),
                    self.log()
                );
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

impl Drop for Service {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}
