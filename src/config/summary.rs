//! The one-screen summary `dgui check-config` prints for a good file: what the service will
//! actually do, with defaults filled in and paths resolved.

use std::fmt::Write;

use super::sections::*;

pub fn summary(c: &Config) -> String {
    let mut s = String::new();
    let r = &c.robot;
    let col = &r.collision;
    let _ = writeln!(
        s,
        "robot      {}:{FCI_PORT} FCI v{}, link timeout {} ms, TCP {:?} m yaw {}°, reflex force {:?} N",
        r.address, r.fci_version, r.link_timeout_ms, r.tcp, r.tcp_yaw_deg, &col.force_upper[..3]
    );
    let g = &c.gripper;
    if g.enabled {
        let _ = writeln!(
            s,
            "gripper    {}:{GRIPPER_PORT}, {} m/s, {} N, open {} m",
            r.gripper_host(g),
            g.speed_mps,
            g.force_n,
            g.open_width_m
        );
    } else {
        let _ = writeln!(s, "gripper    disabled");
    }
    let gl = &c.glasses;
    let _ = writeln!(
        s,
        "glasses    {}, video {}, gaze {} Hz",
        gl.address,
        gl.video.name(),
        gl.gaze_hz
    );
    let _ = writeln!(s, "camera     {}", c.camera.calibration.display());
    let _ = writeln!(s, "interface  {}", c.interface.layout.display());
    let p = &c.profile;
    let d = |x: &DwellConfig| format!("{} ms {}/{}", x.dwell_ms, x.a_on, x.a_off);
    let _ = writeln!(
        s,
        "profile    discrete {}, continuous {}, deliberate {}; v_ref {:?} m/s, user {}",
        d(&p.discrete),
        d(&p.continuous),
        d(&p.deliberate),
        p.v_ref,
        p.user_frame.name()
    );
    let l = &c.limits;
    let _ = writeln!(
        s,
        "limits     ee ≤ {} m/s, joints ≤ {} rad/s, margin {} rad, cond {}..{}, stale {} ms",
        l.ee_speed_max,
        l.joint_speed_max,
        l.joint_margin_rad,
        l.cond_lower,
        l.cond_stop,
        l.stale_ms
    );
    let _ = writeln!(
        s,
        "safety     force e-stop {} N after {} samples ({} ms)",
        c.safety.force_n, c.safety.force_filter_samples, c.safety.force_filter_samples
    );
    let k = &c.cage;
    let _ = writeln!(
        s,
        "cage       {:?}..{:?} m ({:.2} × {:.2} × {:.2} m), brake {} m/s²",
        k.min,
        k.max,
        k.max[0] - k.min[0],
        k.max[1] - k.min[1],
        k.max[2] - k.min[2],
        k.decel
    );
    let rt = &c.rt;
    let cpu = rt
        .cpu
        .map_or("not pinned".to_string(), |c| format!("CPU {c}"));
    let _ = writeln!(
        s,
        "rt         SCHED_FIFO {}, {cpu}, mlock {}",
        rt.priority,
        if rt.mlock { "on" } else { "off" }
    );
    let rec = c
        .log
        .record
        .as_ref()
        .map_or("off".to_string(), |p| p.display().to_string());
    let _ = writeln!(s, "log        {}, record {rec}", c.log.level.name());
    let grp = c.control.group.as_deref().unwrap_or("the service's group");
    let _ = writeln!(s, "control    {} (0660, {grp})", c.control.socket.display());
    let _ = writeln!(
        s,
        "users      {}",
        match (&c.users.dir, &c.users.active) {
            (Some(d), Some(a)) => format!("{} (active {a})", d.display()),
            (Some(d), None) => format!("{} (none active: [profile] above)", d.display()),
            _ => "off ([profile] above)".to_string(),
        }
    );
    let _ = writeln!(s, "confirm    {}", confirm(&c.confirm));
    let f = &c.feedback;
    let sound = if f.sound {
        format!(
            "sound on ALSA \"{}\" at {} Hz, volume {}",
            f.device, f.rate_hz, f.volume
        )
    } else {
        "sound off".to_string()
    };
    let lights = f
        .lights
        .command
        .as_ref()
        .map_or("no lights".to_string(), |p| {
            format!(
                "lights {} (timeout {} ms)",
                p.display(),
                f.lights.timeout_ms
            )
        });
    let cues: Vec<_> = f.cues.iter().map(|c| c.name()).collect();
    let _ = write!(
        s,
        "feedback   {sound}, {lights}; cues {} (≤ {}/s)",
        cues.join(","),
        f.max_per_s
    );
    s
}

fn confirm(f: &ConfirmConfig) -> String {
    if !f.enabled {
        return "off (gaze alone fires every action)".into();
    }
    let names: Vec<&str> = f
        .actions
        .0
        .iter()
        .map(crate::interface::button::action_name)
        .collect();
    let from = match f.source {
        SwitchKind::Evdev => {
            let e = &f.evdev;
            let key = crate::confirm::evdev::key_name(e.key.0)
                .map_or(e.key.0.to_string(), str::to_string);
            let dev = e
                .device
                .as_ref()
                .map_or("?".into(), |d| d.display().to_string());
            let grab = if e.grab { ", grabbed" } else { "" };
            format!("{key} on {dev}{grab}")
        }
        SwitchKind::Gpio => {
            let g = &f.gpio;
            let line = g.line.map_or("?".into(), |l| l.to_string());
            let al = if g.active_low { " active-low" } else { "" };
            format!(
                "{} line {line}{al}, {} edge, bias {}, debounce {} ms",
                g.chip.display(),
                g.edge.name(),
                g.bias.name(),
                g.debounce_ms
            )
        }
    };
    format!(
        "{} wait up to {} ms for {from}",
        names.join(", "),
        f.window_ms
    )
}
