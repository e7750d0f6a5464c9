// hoistsim operator console: live view and controls. Plain JavaScript and canvas; the page
// talks only to the plant that served it.
"use strict";

// The token comes in the URL's fragment (#token=...), which the browser never sends to a
// server; it is moved into this tab's session storage and out of the address bar at once.
const token = (() => {
  const frag = new URLSearchParams(location.hash.slice(1)).get("token");
  if (frag) {
    try { sessionStorage.setItem("hoistsim-token", frag); } catch (e) { /* storage off */ }
    history.replaceState(null, "", location.pathname + location.search);
    return frag;
  }
  try { return sessionStorage.getItem("hoistsim-token") || ""; } catch (e) { return ""; }
})();
const $ = (id) => document.getElementById(id);
let info = null;
let last = null;
const WINDOW_S = 60;
// Ropes per branch in the view's per-rope arrays (src/rt/snapshot.rs, ROPE_CELLS / 2).
const MAX_ROPES = 8;
// The fields of a history row (src/console/server.rs, HistoryRow).
const HISTORY_FIELDS = ["t_s", "cabin_depth_m", "sensed_depth_m", "cabin_velocity_m_s",
  "tension_drum_n", "tension_cabin_n", "commanded_torque_nm", "drive_demand_nm",
  "drive_torque_nm", "brake_torque_nm", "elongation_m"];
// Live samples of the last 60 s (25 Hz) and the whole run (5 Hz).
const live = [];
const whole = [];
let span = "60";
let drawPending = false;
let rate = { t: 0, n: 0, perS: 0 };
let commanderChanges = null;
let commandsBefore = Infinity; // commands applied at the last update

function fmt(x, d = 1) {
  return x === null || x === undefined || Number.isNaN(x) ? "-" : Number(x).toFixed(d);
}

function message(text, bad) {
  const m = $("message");
  m.textContent = text;
  m.className = "message" + (bad ? " bad" : "");
}

// Every piece of data is set as text or an attribute value, never parsed as markup.
function el(tag, attrs, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs || {})) {
    if (k === "class") e.className = v; else e.setAttribute(k, String(v));
  }
  for (const c of children) e.append(c instanceof Node ? c : document.createTextNode(String(c)));
  return e;
}

function oplog(text) {
  const li = document.createElement("li");
  li.textContent = (last ? "t = " + fmt(last.t_s, 2) + " s: " : "") + text;
  $("oplog").prepend(li);
}

async function post(body) {
  if (!token) {
    message("view only: open the URL with the token printed at start", true);
    return;
  }
  try {
    const r = await fetch("/api/action", {
      method: "POST",
      headers: { "content-type": "application/json", "x-hoistsim-token": token },
      body: JSON.stringify(body),
    });
    const a = await r.json();
    message(a.message, !a.ok);
    const what = body.line || body.kind || (body.client !== undefined ? "client " + body.client : "");
    oplog(body.op + (what ? " " + what : "") + ": " + a.message);
  } catch (e) {
    message("the plant did not answer: " + e, true);
  }
}

// A chart sample: the history row's fields (the same names as the live view's and as
// /api/history's rows).
function sample(s) {
  const x = {};
  for (const k of HISTORY_FIELDS) x[k] = s[k];
  return x;
}

function envelope(d1) {
  if (!info) return null;
  const [top, bottom] = info.stops_m[0];
  const dist = Math.max(0, Math.min(d1 - top, bottom - d1));
  const near = Math.sqrt(info.speed_creep_m_s ** 2 + 2 * info.speed_decel_m_s2 * dist);
  return Math.min(near, info.speed_mid_m_s);
}

function buildPanels() {
  $("title").textContent = info.title + " [" + info.model + "]";
  const lamps = $("lamps");
  info.functions.forEach((f, i) => {
    const d = el("div", { class: "lamp", id: "lamp-" + i },
      el("i"), el("div", {}, f.name + " ", el("small", { id: "lamp-" + i + "-detail" }, f.action)));
    lamps.appendChild(d);
  });
  const flags = $("flags");
  info.flags.forEach((f, i) => {
    flags.appendChild(el("span", { id: "flag-" + i }, f.name));
  });
  const kind = $("fault-kind");
  info.faults.forEach((f) => {
    const o = document.createElement("option");
    o.value = f.kind;
    o.textContent = f.kind;
    kind.appendChild(o);
  });
  kind.onchange = faultParams;
  faultParams();
  if (info.scenario) {
    $("scenario").classList.remove("hidden");
    $("scenario-name").textContent = info.scenario.name;
    const ev = $("events");
    info.scenario.events.forEach(([name, k], i) => {
      ev.appendChild(el("tr", {}, el("td", {}, name + " ", el("small", {}, k)),
        el("td", { id: "event-" + i }, "pending")));
    });
    const ex = $("expects");
    info.scenario.expects.forEach((label, i) => {
      ex.appendChild(el("tr", {}, el("td", {}, label), el("td", { id: "expect-" + i }, "-")));
    });
  }
  if (info.trip_control) $("trip-controls").classList.remove("hidden");
  const controls = token && info.controls;
  $("access").textContent = controls ? "controls enabled" : (info.controls ? "view only (no token)" : "view only");
  $("access").className = "access" + (controls ? " control" : "");
  for (const id of ["estop", "fault-inject", "fault-undo", "trip-start", "trip-stop", "claim", "banner-start"]) {
    $(id).disabled = !controls;
  }
}

function faultParams() {
  const k = $("fault-kind").value;
  const f = info.faults.find((x) => x.kind === k);
  const box = $("fault-params");
  box.replaceChildren();
  (f ? f.params : []).forEach((p) => {
    let input;
    if (p === "cabin" || p === "branch") {
      input = el("select", { id: "p-" + p }, el("option", {}, "1"), el("option", {}, "2"));
    } else if (p === "end") {
      input = el("select", { id: "p-end" }, el("option", {}, "wheel"), el("option", {}, "cabin"));
    } else {
      const v = { factor: 0.5, remaining: 0.5, probability: 1, delay_s: 0.05, mass_kg: 5000, counts_per_s: 500, offset_n: 50000 }[p] ?? 0;
      input = el("input", { id: "p-" + p, type: "number", step: "any", value: v });
    }
    box.appendChild(el("label", {}, p + " ", input));
  });
}

function faultLine(withDuration) {
  const k = $("fault-kind").value;
  const f = info.faults.find((x) => x.kind === k);
  const lines = ['kind = "' + k + '"'];
  (f ? f.params : []).forEach((p) => {
    const v = $("p-" + p).value;
    lines.push(p + " = " + (p === "end" ? '"' + v + '"' : v));
  });
  const d = $("fault-duration").value;
  if (withDuration && d !== "") lines.push("duration_s = " + d);
  return lines.join(", "); // one inline table, as `hoistsim inject` sends it
}

function update(s) {
  last = s;
  $("time").textContent = fmt(s.t_s, 2);
  const mode = info ? info.modes[s.mode] || "?" : s.mode;
  $("mode").textContent = mode;
  $("mode").className = "mode " + mode;
  // What the bus carries (the shaft encoder's depth), and the model's true depth beside it.
  $("cabin1-depth").textContent = fmt(s.sensed_depth_m[0], 3);
  $("cabin1-depth").dataset.tick = s.tick; // the plant tick it shows (tests compare with CAN)
  $("cabin2-depth").textContent = fmt(s.sensed_depth_m[1], 3);
  $("cabin1-true").textContent = fmt(s.cabin_depth_m[0], 3);
  $("cabin2-true").textContent = fmt(s.cabin_depth_m[1], 3);
  $("cabin1-speed").textContent = fmt(-s.cabin_velocity_m_s[0], 2);
  $("cabin2-speed").textContent = fmt(-s.cabin_velocity_m_s[1], 2);
  const r = info ? info.radius_m : 1;
  $("wheel-speed").textContent = fmt(s.drum_speed_rad_s * r, 2);
  $("rope-speed").textContent = fmt(s.rope_speed_m_s, 2);
  $("slip").textContent = fmt(s.slip_m, 3);
  $("slipping").textContent = s.slipping ? "SLIPPING" : "";
  updateRopes(s);
  $("enable").textContent = s.drive_enable ? "enabled" : "disabled";
  if (info && info.canopen && s.canopen_drive_state) {
    const co = info.canopen;
    const hex = (x) => "0x" + x.toString(16).toUpperCase().padStart(4, "0");
    $("canopen-row").classList.remove("hidden");
    $("canopen-drive").textContent = (co.drive_states[s.canopen_drive_state - 1] || "?") +
      " (node " + co.drive_node_id + ", " + (co.nmt_states[s.canopen_nmt - 1] || "?") +
      "), statusword " + hex(s.canopen_statusword) +
      (s.canopen_error_code ? ", error " + hex(s.canopen_error_code) : "");
  }
  $("brake").textContent = fmt(s.brake_torque_nm / 1e3, 0) + " kN m";
  $("fault").textContent = ["none", "numerical", "geometry", "bad input"][s.plant_fault] || s.plant_fault;
  // Frames without a client (SocketCAN, the in-process controller) are not arbitrated.
  $("source").textContent = s.command_source ? "client " + s.command_source + " (connection #" + s.command_conn + ")"
    : (s.commands_applied > commandsBefore ? "the bus (no client sessions)" : "none");
  commandsBefore = s.commands_applied;
  if (s.commander_changes !== commanderChanges) {
    if (commanderChanges !== null) {
      oplog(s.command_source ? "command authority: client " + s.command_source + " (connection #" + s.command_conn + ")" : "command authority: nobody (the commander's session ended)");
    }
    commanderChanges = s.commander_changes;
  }
  $("rejected").textContent = s.frames_rejected;
  $("late").textContent = fmt(s.late_ns / 1e3, 0) + " us";
  $("overruns").textContent = s.overruns + " / " + s.stalls + " (max " + fmt(s.max_stall_ns / 1e6, 1) + " ms)";
  $("faults-active").textContent = s.faults_active;
  $("fault-lamp").className = "lamp" + (s.faults_active > 0 ? " active" : "");
  // Each operator injection by name with its remaining time; faults of the scenario counted.
  const named = [];
  (s.live_kind || []).forEach((k, i) => {
    if (!k || !info) return;
    const kind = (info.faults[k - 1] || { kind: "?" }).kind;
    const left = s.live_left_s[i];
    named.push(kind + (left === null ? " (until undone)" : " (" + fmt(left, 1) + " s left)"));
  });
  const others = Math.max(0, s.faults_active - named.length);
  if (others > 0) named.push(others + " from the scenario");
  $("fault-lamp-detail").textContent = named.length ? named.join(", ") : "none";
  // A rehearsal waiting for its Start: say so where it cannot be missed.
  const waiting = s.trip === "waiting";
  $("banner").classList.toggle("hidden", !waiting);
  if (waiting) {
    $("mode").textContent = "waiting for Start";
    $("mode").className = "mode waiting";
  }
  if (s.t_s - rate.t >= 1 || s.t_s < rate.t) {
    rate.perS = s.t_s > rate.t ? (s.commands_applied - rate.n) / (s.t_s - rate.t) : 0;
    rate = { t: s.t_s, n: s.commands_applied, perS: rate.perS };
  }
  $("cmd-rate").textContent = fmt(rate.perS, 0);
  if (info) {
    info.functions.forEach((f, i) => {
      const lamp = $("lamp-" + i);
      const bit = 1 << i;
      lamp.className = "lamp" + (s.supervision_active & bit ? " active" : s.supervision_latched & bit ? " latched" : "");
      const det = $("lamp-" + i + "-detail");
      det.textContent = s.trip_count[i] > 0
        ? s.trip_count[i] + "x, " + fmt(s.trip_value[i], 3) + " " + f.unit + " at " + fmt(s.trip_t_s[i], 2) + " s"
        : f.action;
    });
    info.flags.forEach((f, i) => {
      $("flag-" + i).className = s.flags & f.bit ? "on" : "";
    });
    if (info.scenario) {
      info.scenario.events.forEach((_, i) => {
        const t = s.event_t_s[i];
        $("event-" + i).textContent = t === null ? "pending" : "fired at " + fmt(t, 2) + " s";
      });
      info.scenario.expects.forEach((_, i) => {
        const st = s.expect_state[i];
        const cell = $("expect-" + i);
        cell.textContent = (st === 1 ? "PASS so far" : st === 2 ? "FAIL" : "pending") + " (" + fmt(s.expect_value[i], 3) + ")";
        cell.className = st === 1 ? "pass" : st === 2 ? "fail" : "pending";
      });
    }
  }
  const x = sample(s);
  if (!live.length || x.t_s > live[live.length - 1].t_s) {
    live.push(x);
    while (live.length && live[0].t_s < x.t_s - WINDOW_S) live.shift();
    if (!whole.length || x.t_s - whole[whole.length - 1].t_s >= 0.2) whole.push(x);
  } else if (x.t_s < live[live.length - 1].t_s) {
    live.length = 0; // a new run
  }
  if (!drawPending) {
    drawPending = true;
    requestAnimationFrame(() => { drawPending = false; draw(); });
  }
}

// A head-rope set: one row per rope (its wheel tensions, its creep), each tension coloured by
// the rope's own load (its tension over its share of the breaking strength).
function updateRopes(s) {
  const k = info ? info.ropes : 1;
  if (k < 2) return;
  $("ropes").classList.remove("hidden");
  const body = $("ropes-body");
  while (body.rows.length < k) {
    const tr = body.insertRow();
    for (let c = 0; c < 4; c++) tr.insertCell();
    tr.cells[0].textContent = String(body.rows.length);
  }
  const perRope = (info.breaking_n || 1) / k;
  for (let i = 0; i < k; i++) {
    const cells = body.rows[i].cells;
    for (let b = 0; b < 2; b++) {
      const t = s.rope_tension_drum_n[b * MAX_ROPES + i];
      cells[1 + b].textContent = fmt(t / 1e3, 1);
      cells[1 + b].className = ropeLoadClass(t / perRope);
    }
    cells[3].textContent = fmt(s.rope_creep_m[i] * 1e3, 1);
  }
}

function ropeLoadClass(load) {
  return load > 0.9 ? "load-high" : load > 0.7 ? "load-warn" : "load-ok";
}

function drawShaft() {
  const c = $("shaft");
  const g = c.getContext("2d");
  const W = c.width, H = c.height;
  g.clearRect(0, 0, W, H);
  if (!info || !last) return;
  const top = 70, bottom = H - 30;
  const y = (d) => top + (d / info.depth_m) * (bottom - top);
  const xs = [W / 2 - 45, W / 2 + 45];
  // zones: slow-down (amber), limits (red), overwind/underwind (dashed)
  for (let cab = 0; cab < 2; cab++) {
    const x = xs[cab];
    g.fillStyle = "rgba(242,163,58,0.15)";
    const [st, sb] = info.slowdown_m[cab], [s0, s1] = info.stops_m[cab];
    g.fillRect(x - 22, y(Math.min(st, s0)), 44, Math.abs(y(st) - y(s0)));
    g.fillRect(x - 22, y(Math.min(sb, s1)), 44, Math.abs(y(s1) - y(sb)));
    g.strokeStyle = "#e5484d";
    for (const d of info.limit_m[cab]) { g.beginPath(); g.moveTo(x - 24, y(d)); g.lineTo(x + 24, y(d)); g.stroke(); }
    g.setLineDash([4, 3]);
    for (const d of [info.overwind_m[cab], info.underwind_m[cab]]) { g.beginPath(); g.moveTo(x - 26, y(d)); g.lineTo(x + 26, y(d)); g.stroke(); }
    g.setLineDash([]);
  }
  // wheel, rotating with its angle; a rope mark travels with the rope (slip shows as drift)
  const wx = W / 2, wy = 38, wr = 45;
  g.strokeStyle = last.slipping ? "#e5484d" : "#7d8a98";
  g.lineWidth = 3;
  g.beginPath(); g.arc(wx, wy, wr, 0, 2 * Math.PI); g.stroke();
  g.lineWidth = 1;
  for (let k = 0; k < 4; k++) {
    const a = -last.drum_angle_rad + (k * Math.PI) / 2;
    g.beginPath(); g.moveTo(wx, wy); g.lineTo(wx + wr * Math.cos(a), wy + wr * Math.sin(a)); g.stroke();
  }
  const ra = -(last.drum_angle_rad - last.slip_m / info.radius_m);
  g.fillStyle = "#4aa3ff";
  g.beginPath(); g.arc(wx + (wr + 4) * Math.cos(ra), wy + (wr + 4) * Math.sin(ra), 4, 0, 2 * Math.PI); g.fill();
  // ropes, cabins, tail loop
  const depths = last.cabin_depth_m;
  // One line per head rope, side by side; in a set each coloured by its own load.
  const k = Math.max(1, info.ropes || 1);
  const perRope = (info.breaking_n || 1) / k;
  const ropeColor = { "load-high": "#e5484d", "load-warn": "#f2a33a", "load-ok": "#4aa3ff" };
  for (let cab = 0; cab < 2; cab++) {
    for (let i = 0; i < k; i++) {
      const dx = (i - (k - 1) / 2) * 3;
      g.strokeStyle = k > 1
        ? ropeColor[ropeLoadClass(last.rope_tension_drum_n[cab * MAX_ROPES + i] / perRope)]
        : "#b0bac5";
      g.beginPath(); g.moveTo(xs[cab] + dx, wy); g.lineTo(xs[cab] + dx, y(depths[cab]) - 14); g.stroke();
    }
  }
  g.strokeStyle = "#6b7785";
  g.beginPath(); g.moveTo(xs[0], y(depths[0]) + 14); g.lineTo(xs[0], bottom - 10);
  g.arc(wx, bottom - 10, (xs[1] - xs[0]) / 2, Math.PI, 0, true);
  g.lineTo(xs[1], y(depths[1]) + 14); g.stroke();
  const tr = info.static_tension_n;
  for (let cab = 0; cab < 2; cab++) {
    const load = last.tension_drum_n[cab] / (info.breaking_n || 1);
    g.fillStyle = load > 0.9 ? "#e5484d" : load > 0.7 ? "#f2a33a" : "#4aa3ff";
    g.fillRect(xs[cab] - 16, y(depths[cab]) - 14, 32, 28);
    g.fillStyle = "#000";
    g.font = "11px sans-serif";
    g.fillText(String(cab + 1), xs[cab] - 3, y(depths[cab]) + 4);
  }
  g.fillStyle = "#7d8a98";
  g.font = "10px sans-serif";
  for (let d = 0; d <= info.depth_m; d += 100) g.fillText(d + " m", 4, y(d) + 3);
  void tr;
}

// Round tick values: steps of 1, 2 or 5 times a power of ten, about five per axis.
function ticks(lo, hi, n) {
  const raw = (hi - lo) / Math.max(n, 1);
  const p = Math.pow(10, Math.floor(Math.log10(raw)));
  const step = [1, 2, 5, 10].map((m) => m * p).find((s) => s >= raw) || 10 * p;
  const out = [];
  for (let v = Math.ceil(lo / step) * step; v <= hi + step * 1e-9; v += step) out.push(v);
  return { step, out };
}

function tickText(v, step) {
  const d = Math.max(0, -Math.floor(Math.log10(step)));
  return (Math.abs(v) < step / 2 ? 0 : v).toFixed(Math.min(d, 6));
}

function drawChart(id, title, series, guides, unit) {
  const c = $(id);
  const g = c.getContext("2d");
  // Title on the first line, the legend on the second, the plot below: they never overlap.
  const W = c.width, H = c.height, L = 56, R = 8, T = 30, B = 18;
  g.clearRect(0, 0, W, H);
  g.font = "11px sans-serif";
  g.fillStyle = "#d8dee6";
  g.fillText(title + (unit ? " [" + unit + "]" : ""), L, 11);
  let lx = L;
  for (const s of series) {
    if (!s.label) continue;
    g.fillStyle = s.color; g.fillRect(lx, 17, 10, 3);
    g.fillStyle = "#aab4bf"; g.fillText(s.label, lx + 13, 23);
    lx += 22 + g.measureText(s.label).width;
  }
  const data = span === "60" ? live : whole;
  if (!data.length) return;
  // The last 60 s fill from the left until the run is 60 s old: the axis is run time and
  // never shows times before the run began.
  const tEnd = data[data.length - 1].t_s;
  const t0 = span === "60" ? Math.max(tEnd - WINDOW_S, Math.min(data[0].t_s, 0)) : data[0].t_s;
  const t1 = span === "60" ? Math.max(tEnd, t0 + WINDOW_S) : tEnd;
  let lo = Infinity, hi = -Infinity;
  for (const s of series) for (const p of data) { if (p.t_s < t0) continue; const v = s.f(p); if (v !== null && isFinite(v)) { lo = Math.min(lo, v); hi = Math.max(hi, v); } }
  for (const gd of guides) { lo = Math.min(lo, gd.v); hi = Math.max(hi, gd.v); }
  if (!isFinite(lo)) return;
  if (hi - lo < 1e-9) { hi += 1; lo -= 1; }
  const pad = 0.05 * (hi - lo); lo -= pad; hi += pad;
  const X = (t) => L + ((t - t0) / Math.max(t1 - t0, 1e-9)) * (W - L - R);
  const Y = (v) => T + (1 - (v - lo) / (hi - lo)) * (H - T - B);
  g.strokeStyle = "#26313d"; g.fillStyle = "#7d8a98"; g.font = "10px sans-serif";
  const yt = ticks(lo, hi, 4);
  for (const v of yt.out) {
    g.beginPath(); g.moveTo(L, Y(v)); g.lineTo(W - R, Y(v)); g.stroke();
    g.fillText(tickText(v, yt.step), 2, Y(v) + 3);
  }
  const xt = ticks(t0, t1, 6);
  for (const t of xt.out) {
    g.fillText(tickText(t, xt.step) + " s", X(t) - 10, H - 4);
  }
  for (const gd of guides) {
    g.strokeStyle = gd.color; g.setLineDash([5, 4]);
    g.beginPath(); g.moveTo(L, Y(gd.v)); g.lineTo(W - R, Y(gd.v)); g.stroke();
    g.setLineDash([]); g.fillStyle = gd.color; g.fillText(gd.label, W - R - 90, Y(gd.v) - 2);
  }
  for (const s of series) {
    g.strokeStyle = s.color; g.beginPath();
    let first = true;
    for (const p of data) {
      if (p.t_s < t0) continue;
      const v = s.f(p);
      if (v === null || !isFinite(v)) { first = true; continue; }
      if (first) { g.moveTo(X(p.t_s), Y(v)); first = false; } else g.lineTo(X(p.t_s), Y(v));
    }
    g.stroke();
  }
}

function draw() {
  drawShaft();
  if (!info) return;
  const kN = 1e3;
  drawChart("chart-depth", "cabin depths", [
    { label: "cabin 1", color: "#4aa3ff", f: (p) => p.cabin_depth_m[0] },
    { label: "cabin 2", color: "#f2a33a", f: (p) => p.cabin_depth_m[1] },
  ], [], "m");
  drawChart("chart-speed", "cabin speeds (up +) against the envelope", [
    { label: "cabin 1", color: "#4aa3ff", f: (p) => -p.cabin_velocity_m_s[0] },
    { label: "cabin 2", color: "#f2a33a", f: (p) => -p.cabin_velocity_m_s[1] },
    { label: "envelope", color: "#e5484d", f: (p) => envelope(p.cabin_depth_m[0]) },
    { label: "", color: "#e5484d", f: (p) => -envelope(p.cabin_depth_m[0]) },
  ], [], "m/s");
  drawChart("chart-tension", "tensions", [
    { label: "T1 wheel", color: "#4aa3ff", f: (p) => p.tension_drum_n[0] / kN },
    { label: "T2 wheel", color: "#f2a33a", f: (p) => p.tension_drum_n[1] / kN },
    { label: "T1 cabin", color: "#8ecbff", f: (p) => p.tension_cabin_n[0] / kN },
    { label: "T2 cabin", color: "#ffd08a", f: (p) => p.tension_cabin_n[1] / kN },
  ], [
    { v: info.static_tension_n[0] / kN, label: "static 1", color: "#4aa3ff" },
    { v: info.static_tension_n[1] / kN, label: "static 2", color: "#f2a33a" },
    { v: info.breaking_n / kN, label: "breaking", color: "#e5484d" },
  ], "kN");
  drawChart("chart-torque", "drive: commanded by the controller / demanded after the safety chain / applied; brake", [
    { label: "commanded", color: "#c792ea", f: (p) => p.commanded_torque_nm / kN },
    { label: "demand", color: "#8ecbff", f: (p) => p.drive_demand_nm / kN },
    { label: "drive", color: "#4aa3ff", f: (p) => p.drive_torque_nm / kN },
    { label: "brake", color: "#e5484d", f: (p) => p.brake_torque_nm / kN },
  ], [], "kN m");
  drawChart("chart-elong", "elongations", [
    { label: "branch 1", color: "#4aa3ff", f: (p) => p.elongation_m[0] },
    { label: "branch 2", color: "#f2a33a", f: (p) => p.elongation_m[1] },
  ], [], "m");
}

async function start() {
  info = await (await fetch("/api/info")).json();
  buildPanels();
  try {
    const h = await (await fetch("/api/history")).json();
    for (const row of h.rows) whole.push(sample(row));
    // The last 60 s start with what the history holds, not empty.
    const t1 = whole.length ? whole[whole.length - 1].t_s : 0;
    for (const x of whole) if (x.t_s >= t1 - WINDOW_S) live.push(x);
  } catch (e) { /* a fresh run has none */ }
  document.querySelectorAll("input[name=span]").forEach((r) => {
    r.onchange = () => { span = r.value; draw(); };
  });
  $("fault-form").addEventListener("submit", (e) => e.preventDefault());
  $("estop").onclick = () => post({ op: "estop" });
  $("fault-inject").onclick = () => post({ op: "inject", line: faultLine(true) });
  $("fault-undo").onclick = () => post({ op: "undo", kind: $("fault-kind").value });
  $("trip-start").onclick = () => post({ op: "trip-start" });
  $("banner-start").onclick = () => post({ op: "trip-start" });
  $("trip-stop").onclick = () => post({ op: "trip-stop" });
  $("claim").onclick = () => post({ op: "claim", client: Number($("claim-client").value) });
  stream();
}

// The run ended: keep the final view, show the verdict, stop reconnecting.
function ended(v) {
  const b = $("ended");
  b.classList.remove("hidden");
  b.className = "ended " + (v.verdict === "PASS" ? "pass" : "fail");
  const lines = [].concat(v.interrupted ? [v.interrupted] : [], v.timing || [], v.reasons || []);
  b.replaceChildren(
    el("b", {}, "The run ended" + (last ? " at t = " + fmt(last.t_s, 2) + " s" : "") + ": verdict " + (v.verdict || "?")),
    el("ul", {}, ...lines.map((l) => el("li", {}, l))),
    el("small", {}, "The page keeps the final state; the plant has stopped serving it."));
  for (const id of ["estop", "fault-inject", "fault-undo", "trip-start", "trip-stop", "claim"]) $(id).disabled = true;
  message("the run ended", false);
}

// The live stream (server-sent events read with fetch, so the token goes in a header and
// the stream slot kept for the operator's page is this page's); reconnects when cut.
async function stream() {
  for (;;) {
    try {
      const r = await fetch("/api/stream", { headers: token ? { "x-hoistsim-token": token } : {} });
      if (!r.ok || !r.body) throw new Error("HTTP " + r.status);
      const rd = r.body.getReader();
      const dec = new TextDecoder();
      let buf = "";
      for (;;) {
        const { value, done } = await rd.read();
        if (done) break;
        buf += dec.decode(value, { stream: true });
        let i;
        while ((i = buf.indexOf("\n\n")) >= 0) {
          const ev = buf.slice(0, i);
          buf = buf.slice(i + 2);
          const lines = ev.split("\n");
          const data = lines.filter((l) => l.startsWith("data:")).map((l) => l.slice(5).trimStart()).join("\n");
          if (!data) continue;
          if (lines.some((l) => l === "event: end")) {
            ended(JSON.parse(data));
            return;
          }
          update(JSON.parse(data));
        }
      }
      message("live stream ended; reconnecting", true);
    } catch (e) {
      message("live stream interrupted; reconnecting", true);
    }
    await new Promise((res) => setTimeout(res, 1000));
  }
}

start();
