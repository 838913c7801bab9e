//! The simulated scene camera's encoder: raw BGR frames piped into `ffmpeg` (libx264,
//! MPEG-TS out). Like the glasses' camera: H.264 without B-frames, one IDR a second,
//! in-band SPS/PPS, PAT/PMT repeated.

use std::io::{BufRead, BufReader, Read, Write};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::thread::JoinHandle;

use anyhow::Context;
use opencv::core::Mat;
use opencv::prelude::*;

pub struct Encoder {
    child: Child,
    stdin: Option<ChildStdin>,
    threads: Vec<JoinHandle<()>>,
    frame_bytes: usize,
}

impl Encoder {
    /// `on_ts` gets the TS output in whole 188-byte packets, on the encoder's thread, and
    /// an empty slice at the end of the stream.
    pub fn spawn(
        width: i32,
        height: i32,
        fps: u32,
        mut on_ts: impl FnMut(&[u8]) + Send + 'static,
    ) -> anyhow::Result<Self> {
        anyhow::ensure!(
            width > 0 && height > 0 && width % 2 == 0 && height % 2 == 0 && fps > 0,
            "bad video format {width}x{height}@{fps}"
        );
        let mut child = crate::sys::children::spawn_for(
            crate::sys::children::Owner::Sim,
            Command::new("ffmpeg")
                .args(["-hide_banner", "-nostdin", "-loglevel", "error"])
                .args([
                    "-f",
                    "rawvideo",
                    "-pix_fmt",
                    "bgr24",
                    "-s",
                    &format!("{width}x{height}"),
                ])
                .args(["-r", &fps.to_string(), "-i", "pipe:0"])
                .args([
                    "-c:v",
                    "libx264",
                    "-preset",
                    "ultrafast",
                    "-tune",
                    "zerolatency",
                    "-threads",
                    "1",
                ])
                .args([
                    "-g",
                    &fps.to_string(),
                    "-bf",
                    "0",
                    "-pix_fmt",
                    "yuv420p",
                    "-fps_mode",
                    "passthrough",
                ])
                .args([
                    "-f",
                    "mpegts",
                    "-muxdelay",
                    "0",
                    "-muxpreload",
                    "0",
                    "-flush_packets",
                    "1",
                    "pipe:1",
                ])
                .stdin(Stdio::piped())
                .stdout(Stdio::piped())
                .stderr(Stdio::piped()),
        )
        .context("starting ffmpeg (apt package ffmpeg, with libx264) for the simulated camera")?;
        let stdin = child.stdin.take().context("ffmpeg stdin")?;
        let mut stdout = child.stdout.take().context("ffmpeg stdout")?;
        let stderr = child.stderr.take().context("ffmpeg stderr")?;
        let mut threads = Vec::new();
        threads.push(
            std::thread::Builder::new()
                .name("sim-enc-out".into())
                .spawn(move || {
                    let mut buf = vec![0u8; 188 * 64];
                    let mut have = 0;
                    loop {
                        match stdout.read(&mut buf[have..]) {
                            Ok(0) | Err(_) => {
                                on_ts(&[]);
                                break;
                            }
                            Ok(n) => have += n,
                        }
                        let whole = have - have % 188;
                        if whole > 0 {
                            on_ts(&buf[..whole]);
                            buf.copy_within(whole..have, 0);
                            have -= whole;
                        }
                    }
                })?,
        );
        threads.push(
            std::thread::Builder::new()
                .name("sim-enc-log".into())
                .spawn(move || {
                    for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                        tracing::warn!(target: "dgui::sim::glasses::ffmpeg", "{line}");
                    }
                })?,
        );
        Ok(Encoder {
            child,
            stdin: Some(stdin),
            threads,
            frame_bytes: width as usize * height as usize * 3,
        })
    }

    pub fn write(&mut self, image: &Mat) -> anyhow::Result<()> {
        let bytes = image
            .data_bytes()
            .context("frame is not one continuous block")?;
        anyhow::ensure!(
            bytes.len() == self.frame_bytes,
            "frame has {} bytes, the stream {}",
            bytes.len(),
            self.frame_bytes
        );
        let stdin = self.stdin.as_mut().context("encoder closed")?;
        stdin.write_all(bytes).context("writing to the encoder")?;
        Ok(())
    }

    /// Close the input and wait until every frame has come out.
    pub fn finish(mut self) -> anyhow::Result<()> {
        self.stdin = None;
        let status = self.child.wait()?;
        crate::sys::children::reaped(self.child.id());
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
        anyhow::ensure!(status.success(), "encoder exited with {status}");
        Ok(())
    }
}

impl Drop for Encoder {
    fn drop(&mut self) {
        self.stdin = None;
        if crate::sys::children::owned(self.child.id()) {
            let _ = self.child.kill();
            let _ = self.child.wait();
            crate::sys::children::reaped(self.child.id());
        }
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}
