//! Which keys each section has: the one place the file layout is spelled out. A key read
//! here and missing from the serde struct (or the other way round) is caught by the test
//! that parses the shipped file both ways.

use super::sections::*;
use super::spanned_reader::{Reader, Section};

pub fn read_config(root: &mut Section<'_, '_>, rd: &mut Reader<'_, '_>) -> Config {
    let mut c = Config::default();

    let mut s = root.section(rd, "robot");
    s.field(rd, "address", &mut c.robot.address);
    s.field(rd, "fci_version", &mut c.robot.fci_version);
    s.field(rd, "link_timeout_ms", &mut c.robot.link_timeout_ms);
    s.field(rd, "tcp", &mut c.robot.tcp);
    s.field(rd, "tcp_yaw_deg", &mut c.robot.tcp_yaw_deg);
    let mut col = s.section(rd, "collision");
    let cc = &mut c.robot.collision;
    col.field(rd, "torque_lower", &mut cc.torque_lower);
    col.field(rd, "torque_upper", &mut cc.torque_upper);
    col.field(rd, "force_lower", &mut cc.force_lower);
    col.field(rd, "force_upper", &mut cc.force_upper);
    col.finish(rd);
    s.finish(rd);

    let mut s = root.section(rd, "gripper");
    s.field(rd, "enabled", &mut c.gripper.enabled);
    s.opt_field(rd, "address", &mut c.gripper.address);
    s.field(rd, "speed_mps", &mut c.gripper.speed_mps);
    s.field(rd, "force_n", &mut c.gripper.force_n);
    s.field(rd, "open_width_m", &mut c.gripper.open_width_m);
    s.finish(rd);

    let mut s = root.section(rd, "glasses");
    s.field(rd, "address", &mut c.glasses.address);
    s.field(rd, "video", &mut c.glasses.video);
    s.field(rd, "gaze_hz", &mut c.glasses.gaze_hz);
    s.finish(rd);

    let mut s = root.section(rd, "camera");
    s.field(rd, "calibration", &mut c.camera.calibration);
    s.finish(rd);

    let mut s = root.section(rd, "interface");
    s.field(rd, "layout", &mut c.interface.layout);
    s.finish(rd);

    let mut s = root.section(rd, "profile");
    for (key, d) in [
        ("discrete", &mut c.profile.discrete),
        ("continuous", &mut c.profile.continuous),
        ("deliberate", &mut c.profile.deliberate),
    ] {
        let mut p = s.section(rd, key);
        p.field(rd, "dwell_ms", &mut d.dwell_ms);
        p.field(rd, "a_on", &mut d.a_on);
        p.field(rd, "a_off", &mut d.a_off);
        p.finish(rd);
    }
    s.field(rd, "v_ref", &mut c.profile.v_ref);
    s.field(rd, "user_frame", &mut c.profile.user_frame);
    s.finish(rd);

    let mut s = root.section(rd, "limits");
    let l = &mut c.limits;
    s.field(rd, "ee_speed_max", &mut l.ee_speed_max);
    s.field(rd, "joint_speed_max", &mut l.joint_speed_max);
    s.field(rd, "joint_margin_rad", &mut l.joint_margin_rad);
    s.field(rd, "cond_lower", &mut l.cond_lower);
    s.field(rd, "cond_stop", &mut l.cond_stop);
    s.field(rd, "stale_ms", &mut l.stale_ms);
    s.finish(rd);

    let mut s = root.section(rd, "safety");
    s.field(rd, "force_n", &mut c.safety.force_n);
    s.field(
        rd,
        "force_filter_samples",
        &mut c.safety.force_filter_samples,
    );
    s.finish(rd);

    let mut s = root.section(rd, "cage");
    s.field(rd, "min", &mut c.cage.min);
    s.field(rd, "max", &mut c.cage.max);
    s.field(rd, "decel", &mut c.cage.decel);
    s.field(rd, "breach_tolerance_mm", &mut c.cage.breach_tolerance_mm);
    s.finish(rd);

    let mut s = root.section(rd, "rt");
    s.field(rd, "priority", &mut c.rt.priority);
    s.opt_field(rd, "cpu", &mut c.rt.cpu);
    s.field(rd, "mlock", &mut c.rt.mlock);
    s.finish(rd);

    let mut s = root.section(rd, "log");
    s.field(rd, "level", &mut c.log.level);
    s.opt_field(rd, "record", &mut c.log.record);
    s.finish(rd);

    let mut s = root.section(rd, "control");
    s.field(rd, "socket", &mut c.control.socket);
    s.opt_field(rd, "group", &mut c.control.group);
    s.finish(rd);

    let mut s = root.section(rd, "users");
    s.opt_field(rd, "dir", &mut c.users.dir);
    s.opt_field(rd, "active", &mut c.users.active);
    s.finish(rd);

    let mut s = root.section(rd, "confirm");
    let cf = &mut c.confirm;
    s.field(rd, "enabled", &mut cf.enabled);
    s.field(rd, "window_ms", &mut cf.window_ms);
    s.field(rd, "actions", &mut cf.actions);
    s.field(rd, "source", &mut cf.source);
    let mut e = s.section(rd, "evdev");
    e.opt_field(rd, "device", &mut cf.evdev.device);
    e.field(rd, "key", &mut cf.evdev.key);
    e.field(rd, "grab", &mut cf.evdev.grab);
    e.finish(rd);
    let mut g = s.section(rd, "gpio");
    g.field(rd, "chip", &mut cf.gpio.chip);
    g.opt_field(rd, "line", &mut cf.gpio.line);
    g.field(rd, "active_low", &mut cf.gpio.active_low);
    g.field(rd, "edge", &mut cf.gpio.edge);
    g.field(rd, "bias", &mut cf.gpio.bias);
    g.field(rd, "debounce_ms", &mut cf.gpio.debounce_ms);
    g.finish(rd);
    s.finish(rd);

    let mut s = root.section(rd, "feedback");
    let f = &mut c.feedback;
    s.field(rd, "sound", &mut f.sound);
    s.field(rd, "device", &mut f.device);
    s.field(rd, "volume", &mut f.volume);
    s.field(rd, "rate_hz", &mut f.rate_hz);
    s.field(rd, "cues", &mut f.cues);
    s.field(rd, "max_per_s", &mut f.max_per_s);
    let mut l = s.section(rd, "lights");
    l.opt_field(rd, "command", &mut f.lights.command);
    l.field(rd, "timeout_ms", &mut f.lights.timeout_ms);
    l.finish(rd);
    s.finish(rd);

    c
}
