// vsbench view: the page.  Plain JavaScript on 2D canvases; everything comes from this server.
// Live sources ("run", "bus") stream snapshots on /ws; a replay asks /api/state?t= for its timeline's time.
"use strict";

const TOKEN = new URLSearchParams(location.search).get("token") || "";
const HEADERS = { "X-Vsbench-Token": TOKEN };
const HISTORY_S = 30;            // live plots: the last 30 s
const COLORS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
                "#bcbd22", "#17becf"];
const BAD_EVENTS = new Set(["emcy", "heartbeat_lost", "reboot", "bus_silence", "safe_stop", "internal_error",
                            "operator_stop"]);

const view = { meta: null, state: null, history: { t: [], cols: {} }, yaw: -0.6, pitch: 0.35, zoom: 1.0,
               extent: 0, frames: 0, playing: false };
window.vsbenchView = view;        // for the curious (and the tests): the latest state and frame count

function $(id) { return document.getElementById(id); }
function fmt(v, digits) {
  if (v === null || v === undefined) return "-";
  if (typeof v !== "number") return String(v);
  const a = Math.abs(v);
  if (a !== 0 && (a < 1e-3 || a >= 1e5)) return v.toExponential(digits || 4);
  return v.toPrecision(digits || 5);
}

// ---------------------------------------------------------------------------------------------- set-up
async function init() {
  const resp = await fetch("/api/meta", { headers: HEADERS });
  view.meta = await resp.json();
  const m = view.meta;
  $("bench").textContent = `${m.bench} (${m.robot})`;
  $("mode").textContent = m.mode === "replay" ? `replay of ${m.run_dir}` :
    m.mode === "bus" ? "watching a live bus" : `run ${m.sequence || ""}`;
  buildDeviceTable(m.devices);
  buildPlots(m.plots);
  setupShapeMouse();
  $("stop").addEventListener("click", stop);
  if (m.mode === "replay") {
    $("stop").hidden = true;
    setupTimeline(m.replay);
    await scrubTo(m.replay.t0);
  } else {
    connect();
  }
}

function buildDeviceTable(devices) {
  const body = $("devices").querySelector("tbody");
  body.innerHTML = "";
  for (const d of devices) {
    const tr = document.createElement("tr");
    tr.id = "dev-" + d.name;
    tr.dataset.period = d.heartbeat_period_s;
    for (const key of ["name", "class", "node", "state", "fault", "status_age", "heartbeat_age"]) {
      const td = document.createElement("td");
      td.className = key;
      td.textContent = key === "name" ? d.name : key === "class" ? d.class : key === "node" ? d.node : "-";
      tr.appendChild(td);
    }
    body.appendChild(tr);
  }
}

function buildPlots(groups) {
  const box = $("plots");
  box.innerHTML = "";
  for (const g of groups) {
    const div = document.createElement("div");
    div.className = "plot";
    const title = document.createElement("h2");
    title.textContent = `${g.title} [${g.unit}]`;
    const canvas = document.createElement("canvas");
    canvas.width = 420; canvas.height = 150;
    canvas.dataset.group = g.title;
    const legend = document.createElement("div");
    legend.className = "legend";
    g.columns.forEach((c, i) => {
      const key = document.createElement("span");
      key.className = "key"; key.style.background = COLORS[i % COLORS.length];
      const label = document.createElement("span");
      label.textContent = c + " ";
      const value = document.createElement("span");
      value.className = "readout"; value.dataset.col = c; value.textContent = "-";
      legend.append(key, label, value);
    });
    div.append(title, canvas, legend);
    box.appendChild(div);
    g.canvas = canvas;
  }
}

// -------------------------------------------------------------------------------------------- live data
function connect() {
  const ws = new WebSocket(`${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/ws`);
  ws.onmessage = (ev) => { update(JSON.parse(ev.data)); };
  ws.onclose = () => { setTimeout(connect, 1000); };
}

function update(state) {
  view.state = state;
  view.frames += 1;
  $("time").textContent = fmt(state.t, 4);
  updateDevices(state);
  updateStep(state);
  if (view.meta.mode !== "replay") appendHistory(state);
  drawPlots(state);
  drawShape(state);
  updateResults(state.results || []);
  updateEvents(state.events || []);
}

function updateDevices(state) {
  for (const d of state.devices) {
    const tr = $("dev-" + d.name);
    if (!tr) continue;
    const period = parseFloat(tr.dataset.period) || 0.1;
    const stale = d.heartbeat_age_s !== null && d.heartbeat_age_s > 3 * period;
    tr.querySelector(".state").textContent = d.state || "-";
    tr.querySelector(".fault").textContent = d.fault || "-";
    tr.querySelector(".status_age").textContent = d.status_age_s === null ? "-" : (d.status_age_s * 1e3).toFixed(0) + " ms";
    tr.querySelector(".heartbeat_age").textContent = d.heartbeat_age_s === null ? "-" :
      (d.heartbeat_age_s * 1e3).toFixed(0) + " ms" + (d.lost ? " LOST" : "");
    tr.classList.toggle("alarm", Boolean(d.alarm || d.lost || stale));
    tr.dataset.state = d.state || "";
  }
}

function updateStep(state) {
  const s = state.step;
  if (state.finished) {
    $("step").textContent = `finished: ${state.reason || ""}`;
  } else if (s) {
    const bindings = Object.entries(s.bindings || {}).map(([k, v]) => ` ${k}=${v}`).join("");
    $("step").textContent = `step ${s.label} ${s.name}${bindings}` +
      (s.t_in_step_s !== null ? ` (${s.t_in_step_s.toFixed(1)} s)` : "") +
      (s.total ? ` - ${s.done}/${s.total} done` : "");
  } else {
    $("step").textContent = state.source === "bus" ? "watching (no sequence)" : "arming";
  }
  const frac = s && s.total ? Math.min(1, s.done / s.total) : (state.finished ? 1 : 0);
  $("progress-bar").style.width = (100 * frac).toFixed(1) + "%";
}

function appendHistory(state) {
  const h = view.history;
  h.t.push(state.t);
  for (const g of view.meta.plots) {
    for (const c of g.columns) {
      if (!h.cols[c]) h.cols[c] = [];
      const v = state.signals[c];
      h.cols[c].push(typeof v === "number" ? v : null);
    }
  }
  while (h.t.length > 2 && h.t[h.t.length - 1] - h.t[0] > HISTORY_S) {
    h.t.shift();
    for (const c in h.cols) h.cols[c].shift();
  }
}

// ------------------------------------------------------------------------------------------------ plots
function drawPlots(state) {
  const series = view.meta.mode === "replay" ? view.meta.series : view.history;
  for (const g of view.meta.plots) {
    drawPlot(g.canvas, series.t, g.columns.map((c) => series.columns ? series.columns[c] : series.cols[c]),
             view.meta.mode === "replay" ? state.t : null);
  }
  for (const el of document.querySelectorAll(".readout")) {
    const v = state.signals[el.dataset.col];
    el.textContent = v === undefined ? "-" : fmt(v, 6);
  }
}

function drawPlot(canvas, ts, lines, cursor) {
  const ctx = canvas.getContext("2d");
  const W = canvas.width, H = canvas.height, L = 54, B = 18;
  ctx.clearRect(0, 0, W, H);
  ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, W, H);
  if (!ts || ts.length < 1) return;
  let lo = Infinity, hi = -Infinity;
  for (const ys of lines) for (const y of ys || []) if (y !== null) { lo = Math.min(lo, y); hi = Math.max(hi, y); }
  if (!isFinite(lo)) return;
  if (hi - lo < 1e-12) { hi += Math.abs(hi) * 0.05 + 1e-9; lo -= Math.abs(lo) * 0.05 + 1e-9; }
  const t0 = ts[0], t1 = Math.max(ts[ts.length - 1], t0 + 1e-6);
  const X = (t) => L + (W - L - 6) * (t - t0) / (t1 - t0);
  const Y = (y) => 6 + (H - B - 12) * (1 - (y - lo) / (hi - lo));
  ctx.strokeStyle = "#999"; ctx.lineWidth = 1;
  ctx.strokeRect(L, 6, W - L - 6, H - B - 12);
  ctx.fillStyle = "#444"; ctx.font = "10px sans-serif";
  ctx.fillText(fmt(hi, 3), 2, 12); ctx.fillText(fmt(lo, 3), 2, H - B - 4);
  ctx.fillText(fmt(t0, 4) + " s", L, H - 4); ctx.fillText(fmt(t1, 4) + " s", W - 60, H - 4);
  lines.forEach((ys, i) => {
    if (!ys) return;
    ctx.strokeStyle = COLORS[i % COLORS.length]; ctx.lineWidth = 1.3;
    ctx.beginPath();
    let pen = false;
    for (let k = 0; k < ts.length; k++) {
      const y = ys[k];
      if (y === null || y === undefined) { pen = false; continue; }
      if (pen) ctx.lineTo(X(ts[k]), Y(y)); else ctx.moveTo(X(ts[k]), Y(y));
      pen = true;
    }
    ctx.stroke();
  });
  if (cursor !== null) {
    ctx.strokeStyle = "#000"; ctx.setLineDash([4, 3]);
    ctx.beginPath(); ctx.moveTo(X(cursor), 6); ctx.lineTo(X(cursor), H - B - 6); ctx.stroke();
    ctx.setLineDash([]);
  }
}

// --------------------------------------------------------------------------------------------- 3D shape
function project(p, cx, cy, scale) {
  // rotate about z (yaw), then about x (pitch); orthographic; screen up = rotated z
  const cyw = Math.cos(view.yaw), syw = Math.sin(view.yaw), cp = Math.cos(view.pitch), sp = Math.sin(view.pitch);
  const x1 = cyw * p[0] - syw * p[1], y1 = syw * p[0] + cyw * p[1], z1 = p[2];
  const y2 = cp * y1 - sp * z1, z2 = sp * y1 + cp * z1;
  return [cx + scale * x1, cy - scale * z2, y2];
}

function drawShape(state) {
  const canvas = $("shape");
  const ctx = canvas.getContext("2d");
  const W = canvas.width, H = canvas.height;
  ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, W, H);
  const pts = state.shape_m || [];
  const marks = Object.entries(state.markers_m || {});
  const all = pts.concat(marks.map((m) => m[1]));
  // the view centre: fixed once (half-way from the base to the first tip seen), so the drawing does not jump
  if (!view.centre && all.length) {
    const far = all.reduce((a, p) => (Math.hypot(...p) > Math.hypot(...a) ? p : a), [0, 0, 0]);
    view.centre = far.map((v) => v / 2);
  }
  const c3 = view.centre || [0, 0, 0];
  for (const p of all.concat([[0, 0, 0]])) {
    view.extent = Math.max(view.extent, Math.hypot(p[0] - c3[0], p[1] - c3[1], p[2] - c3[2]));
  }
  const extent = view.extent > 0 ? view.extent : 0.5;
  const scale = view.zoom * 0.45 * Math.min(W, H) / extent;
  const pc = project(c3, 0, 0, scale);
  const cx = W / 2 - pc[0], cy = H / 2 - pc[1];
  // axes at the base: x red, y green, z blue (10 % of the extent)
  const axes = [[[extent * 0.25, 0, 0], "#d32f2f", "x"], [[0, extent * 0.25, 0], "#388e3c", "y"],
                [[0, 0, extent * 0.25], "#1976d2", "z"]];
  const o = project([0, 0, 0], cx, cy, scale);
  ctx.lineWidth = 2; ctx.font = "12px sans-serif";
  for (const [a, color, name] of axes) {
    const q = project(a, cx, cy, scale);
    ctx.strokeStyle = color; ctx.beginPath(); ctx.moveTo(o[0], o[1]); ctx.lineTo(q[0], q[1]); ctx.stroke();
    ctx.fillStyle = color; ctx.fillText(name, q[0] + 3, q[1] - 3);
  }
  if (pts.length > 1) {
    ctx.strokeStyle = "#263238"; ctx.lineWidth = 5; ctx.lineCap = "round"; ctx.lineJoin = "round";
    ctx.beginPath();
    pts.forEach((p, i) => { const q = project(p, cx, cy, scale); if (i) ctx.lineTo(q[0], q[1]); else ctx.moveTo(q[0], q[1]); });
    ctx.stroke();
    ctx.fillStyle = "#607d8b";
    for (const p of pts) { const q = project(p, cx, cy, scale); ctx.beginPath(); ctx.arc(q[0], q[1], 3, 0, 2 * Math.PI); ctx.fill(); }
  }
  for (const [name, p] of marks) {
    const q = project(p, cx, cy, scale);
    ctx.fillStyle = "#ff9800"; ctx.strokeStyle = "#e65100"; ctx.lineWidth = 2;
    ctx.beginPath(); ctx.arc(q[0], q[1], 7, 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
    ctx.fillStyle = "#e65100"; ctx.fillText("m" + name, q[0] + 9, q[1] + 4);
  }
  const load = state.load_n;
  if (load && pts.length && Math.hypot(load[0], load[1], load[2]) > 0) {
    const tip = pts[pts.length - 1], n = Math.hypot(load[0], load[1], load[2]);
    const end = tip.map((v, i) => v + extent * 0.2 * load[i] / n);
    const a = project(tip, cx, cy, scale), b = project(end, cx, cy, scale);
    ctx.strokeStyle = "#8e24aa"; ctx.lineWidth = 2;
    ctx.beginPath(); ctx.moveTo(a[0], a[1]); ctx.lineTo(b[0], b[1]); ctx.stroke();
    ctx.fillStyle = "#8e24aa"; ctx.fillText(`${fmt(n, 3)} N`, b[0] + 4, b[1]);
  }
  $("shape-source").textContent = state.shape_source ? `(${state.shape_source === "plant" ?
    "simulated plant" : "model at the measured inputs"}, ${pts.length} points)` : "(no model shape)";
}

function setupShapeMouse() {
  const canvas = $("shape");
  let drag = null;
  canvas.addEventListener("mousedown", (e) => { drag = [e.clientX, e.clientY, view.yaw, view.pitch]; });
  window.addEventListener("mouseup", () => { drag = null; });
  window.addEventListener("mousemove", (e) => {
    if (!drag) return;
    view.yaw = drag[2] + (e.clientX - drag[0]) * 0.01;
    view.pitch = Math.max(-1.5, Math.min(1.5, drag[3] + (e.clientY - drag[1]) * 0.01));
    if (view.state) drawShape(view.state);
  });
  canvas.addEventListener("wheel", (e) => {
    e.preventDefault();
    view.zoom *= e.deltaY < 0 ? 1.1 : 1 / 1.1;
    if (view.state) drawShape(view.state);
  }, { passive: false });
}

// ------------------------------------------------------------------------------------- results, events
function updateResults(results) {
  const body = $("results").querySelector("tbody");
  if (body.childElementCount !== results.length) {
    body.innerHTML = "";
    for (const r of results) {
      const tr = document.createElement("tr");
      const value = r.type === "stiffness" ? `${fmt(r.stiffness_n_per_m, 4)} N/m` :
        r.type === "tip_error" ? `${fmt(r.tip_error_mm, 3)} mm` : JSON.stringify(r.tip_m);
      for (const text of [fmt(r.t, 4), r.step || "", JSON.stringify(r.bindings || {}), value]) {
        const td = document.createElement("td"); td.textContent = text; tr.appendChild(td);
      }
      body.appendChild(tr);
    }
  }
  const k = results.filter((r) => r.type === "stiffness" && typeof r.stiffness_n_per_m === "number");
  const canvas = $("results-plot"), ctx = canvas.getContext("2d");
  ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, canvas.width, canvas.height);
  if (!k.length) return;
  const hi = Math.max(...k.map((r) => r.stiffness_n_per_m)) * 1.1;
  const w = (canvas.width - 20) / k.length;
  ctx.font = "11px sans-serif";
  k.forEach((r, i) => {
    const h = (canvas.height - 34) * r.stiffness_n_per_m / hi;
    ctx.fillStyle = "#3949ab"; ctx.fillRect(10 + i * w + 4, canvas.height - 18 - h, w - 8, h);
    ctx.fillStyle = "#222"; ctx.fillText(fmt(r.stiffness_n_per_m, 3), 10 + i * w + 4, canvas.height - 22 - h);
    ctx.fillText(Object.entries(r.bindings || {}).map(([a, b]) => `${a}=${b}`).join(" ") || r.step, 10 + i * w + 4,
                 canvas.height - 5);
  });
}

function updateEvents(events) {
  const list = $("events");
  const key = events.length ? `${events.length}:${events[events.length - 1].t}:${events[events.length - 1].type}` : "";
  if (list.dataset.key === key) return;
  list.dataset.key = key;
  list.innerHTML = "";
  for (const e of events.slice().reverse()) {
    const li = document.createElement("li");
    const { t, type, device, ...rest } = e;
    li.textContent = `${fmt(t, 5)} ${type}${device ? " " + device : ""} ${JSON.stringify(rest)}`.slice(0, 240);
    if (BAD_EVENTS.has(type) || (type === "state_change" && rest.to === "FAULT")) li.className = "bad";
    list.appendChild(li);
  }
}

// ------------------------------------------------------------------------------------------------- stop
async function stop() {
  const button = $("stop");
  button.disabled = true;
  $("stop-result").textContent = "stopping...";
  try {
    const resp = await fetch("/api/stop", { method: "POST", headers: HEADERS });
    const r = await resp.json();
    $("stop-result").textContent = r.ok ? `stopped: every device confirmed (${Object.keys(r.devices).length})` :
      `STOP NOT CONFIRMED (${resp.status}): ${r.error || (r.missing || []).join(", ")}`;
  } catch (err) {
    $("stop-result").textContent = `stop failed: ${err}`;
  }
  button.disabled = false;
}

// ---------------------------------------------------------------------------------------------- replay
function setupTimeline(r) {
  $("timeline").hidden = false;
  const scrub = $("scrub");
  scrub.min = r.t0; scrub.max = r.t1; scrub.step = 0.01; scrub.value = r.t0;
  scrub.addEventListener("input", () => scrubTo(parseFloat(scrub.value)));
  $("play").addEventListener("click", () => {
    view.playing = !view.playing;
    $("play").textContent = view.playing ? "pause" : "play";
    if (view.playing) play();
  });
}

let scrubSerial = 0;
async function scrubTo(t) {
  const serial = ++scrubSerial;
  const resp = await fetch(`/api/state?t=${encodeURIComponent(t)}`, { headers: HEADERS });
  const state = await resp.json();
  if (serial !== scrubSerial) return;          // a newer scrub has been asked for meanwhile
  $("scrub-time").textContent = state.t.toFixed(2);
  $("row").textContent = `signals.csv row ${state.row + 1} of ${view.meta.replay.rows}`;
  update(state);
}

async function play() {
  const scrub = $("scrub");
  let last = performance.now();
  while (view.playing) {
    await new Promise((r) => setTimeout(r, 100));
    const now = performance.now();
    let t = parseFloat(scrub.value) + (now - last) / 1000;
    last = now;
    if (t >= parseFloat(scrub.max)) { t = parseFloat(scrub.max); view.playing = false; $("play").textContent = "play"; }
    scrub.value = t;
    await scrubTo(t);
  }
}

init();
