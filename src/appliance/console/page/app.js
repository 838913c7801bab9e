// The console page: polls /api/status, shows the MJPEG stream, sends controls as POSTs
// with the X-Dgui-Control header and, when the console has one, the token.
"use strict";
const $ = (id) => document.getElementById(id);
let token = sessionStorage.getItem("dgui-token") || "";

function headers() {
  const h = { "X-Dgui-Control": "1", "Content-Type": "text/plain" };
  if (token) h["Authorization"] = "Bearer " + token;
  return h;
}

function show(msg, good) {
  const r = $("reply");
  r.textContent = msg;
  r.className = "reply " + (good ? "good" : "bad");
}

async function send(cmd) {
  try {
    const res = await fetch("/api/ctl", { method: "POST", headers: headers(), body: cmd });
    const v = await res.json();
    if (!v.ok) {
      show(cmd + ": refused — " + v.error, false);
    } else if (v.note) {
      show(cmd + ": refused — " + v.note, false);
    } else if (v.reply !== undefined) {
      show(cmd + ": " + v.reply, true);
    } else {
      show(cmd + ": " + v.mode_before + " → " + v.mode, true);
    }
  } catch (e) {
    show(cmd + ": no answer from the service (" + e + ")", false);
  }
  poll();
}

document.querySelectorAll("button[data-cmd]").forEach((b) =>
  b.addEventListener("click", () => send(b.dataset.cmd)));
$("user-form").addEventListener("submit", (e) => {
  e.preventDefault();
  const n = $("user-name").value.trim();
  send(n ? "user " + n : "user");
});
$("token-form").addEventListener("submit", async (e) => {
  e.preventDefault();
  token = $("token").value.trim();
  sessionStorage.setItem("dgui-token", token);
  const res = await fetch("/api/login", { method: "POST", headers: headers() });
  const v = await res.json().catch(() => ({ ok: false, error: "no answer" }));
  show(v.ok ? "token accepted" : "token: " + v.error, v.ok);
  startStream();
  poll();
});

function startStream() {
  $("scene").src = "/stream.mjpg?" + Date.now();
}
$("scene").addEventListener("error", () => {
  $("scene-note").textContent = "no scene video (not allowed without the token, or the service is down)";
  setTimeout(startStream, 2000);
});
$("scene").addEventListener("load", () => { $("scene-note").textContent = ""; });

const yes = (b) => (b ? "connected" : "DOWN");
function cell(id, text, ok) {
  const c = $(id);
  c.textContent = text;
  c.className = ok ? "" : "bad-link";
}

function render(p) {
  const s = p.status;
  const m = $("mode");
  const label = { "disarmed": "Disarmed", "armed": "Armed", "paused": "Paused", "e-stop": "E-stop", "retreat": "Retreat" };
  m.textContent = label[s.mode] || s.mode;
  m.className = "mode " + s.mode;
  $("estop").hidden = !p.estop;
  if (p.estop) {
    $("estop-reason").textContent = p.estop.reason;
    $("estop-latched").textContent = p.estop.latched_by;
    $("estop-clears").textContent = p.estop.clears;
  }
  $("speed").textContent = s.speed;
  $("user").textContent = p.user || "–";
  const drift = s.drift_estimate ?? s.drift;
  $("drift-box").hidden = drift === undefined || drift === null;
  if (drift !== undefined && drift !== null) $("drift").textContent = typeof drift === "object" ? JSON.stringify(drift) : String(drift);
  $("btn-recalibrate").hidden = !p.caps.recalibrate;
  $("btn-calibrate").hidden = !p.caps.calibrate_glasses;
  $("token-form").hidden = !p.token_required;
  cell("h-robot", yes(s.robot_link) + (s.robot_link ? ", " + s.lost_cycles + " lost cycles, success rate " + s.success_rate.toFixed(3) : ""), s.robot_link);
  const g = s.gaze_drops;
  cell("h-glasses", yes(s.glasses_link) + ", gaze " + p.gaze_hz.toFixed(0) + " Hz, video " + p.video_fps.toFixed(1) + " fps, dropped " +
    (g.malformed + g.foreign + g.stale + g.clock_outliers) + " (malformed " + g.malformed + ", foreign " + g.foreign + ", stale " + g.stale + ", clock outliers " + g.clock_outliers + ")", s.glasses_link);
  cell("h-vision", s.vision + ", " + s.markers_in_view + " markers in view, latency " + s.vision_latency_ms.toFixed(1) + " ms", s.vision !== "running" || s.markers_in_view > 0);
  const gd = s.gripper_drops;
  cell("h-gripper", p.gripper_enabled ? "enabled; requests dropped " + (gd.stale + gd.mode_changed) + ", stops sent " + gd.stops : "not configured", true);
  const ol = $("events");
  ol.textContent = "";
  const now = Date.now();
  for (const e of p.events.slice(0, 15)) {
    const li = document.createElement("li");
    li.className = "ev-" + e.kind;
    const at = new Date(now - (p.now_us - e.t_us) / 1000);
    li.textContent = at.toLocaleTimeString() + "  " + e.text;
    ol.appendChild(li);
  }
}

let polling = false;
async function poll() {
  if (polling) return;
  polling = true;
  try {
    const res = await fetch("/api/status", { headers: token ? { "Authorization": "Bearer " + token } : {} });
    const v = await res.json();
    if (v.status) {
      render(v);
    } else {
      $("mode").textContent = "locked";
      $("token-form").hidden = false;
      show(v.error || "no status", false);
    }
  } catch (e) {
    $("mode").textContent = "no service";
    $("mode").className = "mode unknown";
  } finally {
    polling = false;
  }
}

startStream();
poll();
setInterval(poll, 500);
