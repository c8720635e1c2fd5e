// peekpass dashboard: a thin client of the REST API and the /ws/stream telemetry.
"use strict";

const $ = (id) => document.getElementById(id);
const map = new MapView($("map"));
const speedPlot = new SpeedPlot($("speed-plot"));

// Slider ranges come from the server (GET /api/params/schema, read from the planner's
// parameter model): only the labels live here.
const LABELS = { alpha_peek: "α peek", eps_peek: "ε peek", alpha_coll: "α coll", c1: "c1 goal", c2: "c2 coll", c3: "c3 peek" };
const SYMLOG_POSITIONS = 1000;  // positions of a symmetric-log slider

const ui = { dragging: new Set(), paramsVersion: -1, lastFrame: null, frames: 0, fpsT0: performance.now(),
  ranges: [], rangesPlanner: null, loadingRanges: null, predictors: [] };

async function api(method, path, body) {
  const opts = { method, headers: {} };
  if (body !== undefined) { opts.headers["content-type"] = "application/json"; opts.body = JSON.stringify(body); }
  const r = await fetch(path, opts);
  const data = await r.json().catch(() => ({}));
  if (!r.ok) {
    const msg = Array.isArray(data.detail) ? data.detail.map((d) => d.msg).join("; ") : data.detail;
    flash(`${method} ${path}: ${msg || r.status}`);
    throw new Error(msg);
  }
  return data;
}

function flash(text) {
  const el = $("faults");
  el.textContent = text;
  setTimeout(() => { if (el.textContent === text) el.textContent = ""; }, 4000);
}

// ---- stream ---------------------------------------------------------------------------
function connect(delayMs = 500) {
  const ws = new WebSocket(`${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/ws/stream`);
  ws.onopen = () => { setConn(true); delayMs = 500; };
  ws.onclose = () => { setConn(false); setTimeout(() => connect(Math.min(delayMs * 2, 5000)), delayMs); };
  ws.onerror = () => ws.close();
  ws.onmessage = (ev) => {
    const msg = JSON.parse(ev.data);
    if (msg.type === "grid") map.setGrid(msg);
    else if (msg.type === "frame") onFrame(msg);
  };
}

function setConn(ok) {
  const el = $("conn");
  el.textContent = ok ? "connected" : "disconnected";
  el.className = "pill " + (ok ? "good" : "bad");
  document.body.dataset.connected = ok ? "1" : "0";
}

// Bulk positions arrive as integer centimetres (keys ending in _cm): metres once, here.
function metres(a) { return Array.isArray(a) ? a.map(metres) : a / 100; }

function decodeFrame(f) {
  for (const key of ["predicted", "psi", "laser"]) if (f[key + "_cm"]) f[key] = metres(f[key + "_cm"]);
  for (const c of (f.candidates || []).concat(f.chosen ? [f.chosen] : [])) c.xy = metres(c.xy_cm);
  return f;
}

function onFrame(f) {
  decodeFrame(f);
  ui.lastFrame = f;
  ui.frames += 1;
  map.setFrame(f);
  document.body.dataset.seq = String(f.seq);
  showState(f.held || null, f.maneuver);
  $("mode-pill").textContent = `mode: ${f.mode}`;
  $("source-pill").textContent = `source: ${f.source || "—"}`;
  showDegraded(f.degraded || null);
  // the faults area lists what holds the robot too (a fault is listed once, as itself)
  const heldLine = f.held && f.held.kind !== "fault" ? [`${MapView.HELD_LABELS[f.held.kind]}: ${f.held.reason}`] : [];
  const faults = (f.faults || []).concat(heldLine).join("; ");
  if (faults) $("faults").textContent = faults;
  else if ($("faults").dataset.fromFrame) $("faults").textContent = "";
  $("faults").dataset.fromFrame = faults ? "1" : "";
  $("time-label").textContent = `t = ${f.t === null ? "—" : f.t.toFixed(1)} s`;
  $("latency-label").textContent = `latency ${Math.max(0, Date.now() - f.wall * 1000).toFixed(0)} ms`;
  const now = performance.now();
  if (now - ui.fpsT0 > 1000) {
    $("rate-label").textContent = `${(ui.frames * 1000 / (now - ui.fpsT0)).toFixed(1)} Hz stream, loop ${f.rate_hz.toFixed(1)} Hz, plan ${f.compute_ms.toFixed(0)} ms`;
    ui.frames = 0; ui.fpsT0 = now;
  }
  $("estop").classList.toggle("latched", f.estop);
  $("estop-state").textContent = f.estop ? "E-STOP LATCHED — reset, then resume" : (f.safety || []).join("; ") || "e-stop clear";
  $("estop-state").classList.toggle("latched", f.estop);
  $("mode-auto").classList.toggle("active", f.mode === "auto");
  $("mode-teleop").classList.toggle("active", f.mode === "teleop");
  if (f.robot) {
    speedPlot.add(f.t, f.robot.v, f.command ? f.command.v : 0);
    speedPlot.draw();
  }
  syncSelect("planner-select", f.planner);
  if (f.scenario !== ui.scenario) { ui.scenario = f.scenario; syncSelect("scenario-select", f.scenario); }
  updateMission(f.mission);
  if (document.activeElement !== $("demo-toggle")) $("demo-toggle").checked = !!f.demo;
  updateCost(f.held ? null : f.chosen, f.held ? `plan not followed: ${f.held.reason}` : f.reason);
  updateMetrics(f);
  if (f.params_version !== ui.paramsVersion || (ui.rangesPlanner !== null && f.planner !== ui.rangesPlanner)) {
    ui.paramsVersion = f.params_version;
    syncSliders(f.params, f.params_version, f.planner);
  }
}

// ---- robot state: what holds it (e-stop, fault, hold, timeout) replaces the maneuver ------
function showState(held, maneuver) {
  const pill = $("maneuver"), reason = $("state-reason");
  pill.textContent = held ? MapView.HELD_LABELS[held.kind] || held.kind : maneuver;
  pill.className = "pill maneuver " + (held ? `held held-${held.kind}` : maneuver);
  pill.dataset.state = held ? held.kind : "moving";
  reason.textContent = held ? held.reason : "";
  reason.className = held ? `state-reason held-${held.kind}` : "state-reason";
  const planState = held ? "held" : "live";  // a held robot does not follow its plan: hidden
  $("map").dataset.planState = planState;
  $("plan-card").dataset.planState = planState;
}

// ---- graceful degradation: the soft search shrunk while ticks run late ---------------------
function showDegraded(d) {
  const pill = $("degraded-pill");
  pill.hidden = !d;
  pill.dataset.level = d ? String(d.level) : "0";
  pill.textContent = d ? `degraded ${d.level}` : "";
  pill.title = d ? d.reason : "";
}

// ---- panels ----------------------------------------------------------------------------
function syncSelect(id, value) {
  const el = $(id);
  if (document.activeElement === el || !value || el.value === value) return;
  if ([...el.options].some((o) => o.value === value)) el.value = value;
}

function updateMission(mission) {
  $("mission").textContent = mission
    ? `mission ${mission.id}${mission.demo ? " (demo)" : ""}: ${mission.status} → (${mission.goal[0].toFixed(1)}, ${mission.goal[1].toFixed(1)})`
    : "no mission (click the map to send a goal)";
}

function fmt(v) {
  if (v === null || v === undefined) return "—";
  if (typeof v === "number") return Math.abs(v) >= 100 ? v.toFixed(0) : v.toFixed(3).replace(/\.?0+$/, "") || "0";
  return String(v);
}

function updateCost(chosen, reason) {
  const rows = [];
  if (chosen) {
    const terms = Object.entries(chosen.terms);
    const maxAbs = Math.max(1e-9, ...terms.map(([, v]) => Math.abs(v || 0)));
    for (const [k, v] of terms) {
      if (k === "total") continue;
      const bar = dom.el("span", { class: "bar" });
      bar.style.width = `${Math.round(80 * Math.abs(v || 0) / maxAbs)}px`;
      rows.push(dom.row([k, bar, fmt(v)]));
    }
    rows.push(dom.row(["total J", "", fmt(chosen.total)], { class: "total" }));
  } else rows.push(dom.row(["no plan", "", ""]));
  dom.fill($("cost-table").tBodies[0], rows);
  $("reason").textContent = reason ? `reason: ${reason}` : "";
}

const METRIC_KEYS = ["elapsed_s", "avg_speed", "path_length_m", "min_distance_m", "collisions_human",
  "collisions_wall", "personal_space_violations", "human_path_changes", "peeks", "failed_peeks",
  "rear_dodges", "late_detections", "hidden_collisions", "hidden_ps_entries", "blind_overspeed", "jerk", "outcome"];

function updateMetrics(f) {
  const m = f.metrics || {};
  const keys = METRIC_KEYS.filter((k) => k in m).concat(Object.keys(m).filter((k) => !METRIC_KEYS.includes(k) && typeof m[k] === "number").slice(0, 4));
  const rows = [["planner", f.planner], ["predictor", f.predictor || "—"], ["drive", f.drive], ["speed", f.robot ? `${f.robot.v.toFixed(2)} m/s` : "—"],
    ["nearest human", f.nearest_human_m === null || f.nearest_human_m === undefined ? "—" : `${f.nearest_human_m.toFixed(2)} m`]]
    .concat(keys.map((k) => [k, fmt(m[k])]));
  dom.fill($("metrics-table").tBodies[0], rows.map(([k, v]) => dom.row([k, v])));
}

// ---- parameters ----------------------------------------------------------------------------
let patchTimer = null;
const pendingPatch = {};

// Symmetric-log scale: u = sign(x) log10(1 + |x| / C), linear near 0 and logarithmic beyond C.
const symlog = (x, c) => Math.sign(x) * Math.log10(1 + Math.abs(x) / c);
const symexp = (u, c) => Math.sign(u) * c * (10 ** Math.abs(u) - 1);
function roundSig(x, digits = 3) {
  if (x === 0 || !Number.isFinite(x)) return x;
  const p = 10 ** (digits - 1 - Math.floor(Math.log10(Math.abs(x))));
  return Math.round(x * p) / p;
}

// Widen a range so that it holds the value the server has: a slider never clamps it.
function widen(r, value) {
  if (typeof value !== "number" || !Number.isFinite(value)) return;
  if (value > r.maximum) r.maximum = value;
  if (value < r.minimum) r.minimum = value;
}

function toPosition(r, value) {
  if (r.scale !== "symlog") return value;
  const lo = symlog(r.minimum, r.linear_threshold), hi = symlog(r.maximum, r.linear_threshold);
  return Math.round(SYMLOG_POSITIONS * (symlog(value, r.linear_threshold) - lo) / (hi - lo || 1));
}

function fromPosition(r, position) {
  if (r.scale !== "symlog") return Number(position);
  const lo = symlog(r.minimum, r.linear_threshold), hi = symlog(r.maximum, r.linear_threshold);
  const value = roundSig(symexp(lo + (hi - lo) * Number(position) / SYMLOG_POSITIONS, r.linear_threshold));
  return Math.min(r.maximum, Math.max(r.minimum, value));
}

function setInputRange(input, r) {
  if (r.scale === "symlog") { input.min = 0; input.max = SYMLOG_POSITIONS; input.step = 1; }
  else { input.min = r.minimum; input.max = r.maximum; input.step = r.step; }
}

// Show the server's value: the exact number in the output and data-value, the knob where it lies.
function showValue(r, value) {
  const input = $(`p-${r.name}`);
  if (!input) return;
  const before = [r.minimum, r.maximum].join();
  widen(r, value);
  if ([r.minimum, r.maximum].join() !== before) setInputRange(input, r);
  input.value = toPosition(r, value);
  input.dataset.value = String(value);
  $(`p-${r.name}-out`).textContent = fmt(value);
}

async function loadRanges() {
  if (!ui.loadingRanges) {
    ui.loadingRanges = api("GET", "/api/params/schema")
      .then((schema) => {
        ui.ranges = schema.sliders; ui.rangesPlanner = schema.planner;
        const prop = ((schema.json_schema || {}).properties || {}).predictor;  // the choices, from the model
        ui.predictors = prop && Array.isArray(prop.enum) ? prop.enum : [];
        return schema;
      })
      .finally(() => { ui.loadingRanges = null; });
  }
  return ui.loadingRanges;
}

function buildSliders(params) {
  const box = $("sliders");
  box.replaceChildren();
  for (const r of ui.ranges) {
    if (!(r.name in params)) continue;
    const scale = r.scale === "symlog" ? " (log)" : "";
    const row = dom.el("div", { class: "slider" },
      dom.el("label", { for: `p-${r.name}`, title: r.description, text: (LABELS[r.name] || r.name) + scale }),
      dom.el("input", { id: `p-${r.name}`, name: r.name, "data-param": r.name, "data-scale": r.scale, type: "range" }),
      dom.el("output", { id: `p-${r.name}-out` }));
    box.appendChild(row);
    const input = row.querySelector("input");
    setInputRange(input, r);
    showValue(r, params[r.name]);
    input.addEventListener("pointerdown", () => ui.dragging.add(r.name));
    input.addEventListener("pointerup", () => ui.dragging.delete(r.name));
    input.addEventListener("input", () => {
      const value = fromPosition(r, input.value);
      input.dataset.value = String(value);
      row.querySelector("output").textContent = fmt(value);
      pendingPatch[r.name] = value;
      clearTimeout(patchTimer);
      patchTimer = setTimeout(sendPatch, 80);
    });
    input.addEventListener("change", () => { ui.dragging.delete(r.name); sendPatch(); });
    input.addEventListener("blur", () => {  // catch up with changes made elsewhere meanwhile
      if (ui.lastFrame && !(r.name in pendingPatch)) syncSliders(ui.lastFrame.params, ui.lastFrame.params_version);
    });
  }
  if (!box.children.length) box.append(dom.el("div", { class: "muted", text: "this planner has no tunable risk parameters" }));
}

// One PATCH in flight at a time: concurrent requests may reach the server out of order,
// and the last slider value must be the one that lands. Changes made while a request is
// out are gathered in pendingPatch and sent when it returns.
let patching = false;
async function sendPatch() {
  if (patching) return;
  patching = true;
  try {
    while (Object.keys(pendingPatch).length) {
      const body = { ...pendingPatch };
      for (const k of Object.keys(body)) delete pendingPatch[k];
      const out = await api("PATCH", "/api/params", body).catch(() => null);
      if (out) syncSliders(out.params, out.version);
    }
  } finally {
    patching = false;
  }
}

async function syncSliders(params, version, planner) {
  $("params-version").textContent = `v${version}`;
  if (ui.rangesPlanner === null || (planner && planner !== ui.rangesPlanner)) {
    await loadRanges().catch(() => null);
    $("sliders").dataset.names = "";
  }
  syncPredictor(params);
  const names = ui.ranges.filter((r) => r.name in params).map((r) => r.name).join();
  if ($("sliders").dataset.names !== names) { buildSliders(params); $("sliders").dataset.names = names; return; }
  for (const r of ui.ranges) {
    if (!(r.name in params) || ui.dragging.has(r.name) || r.name in pendingPatch) continue;
    const input = $(`p-${r.name}`);
    if (!input || document.activeElement === input) continue;  // the operator is adjusting it
    showValue(r, params[r.name]);
  }
}

// The human predictor of planners that have one: choices from the parameter model's schema.
function syncPredictor(params) {
  const label = $("predictor-label"), select = $("predictor-select");
  const has = "predictor" in params && ui.predictors.length > 0;
  label.hidden = !has;
  if (!has) return;
  if (select.dataset.names !== ui.predictors.join()) {
    dom.options(select, ui.predictors.map((n) => [n, n]));
    select.dataset.names = ui.predictors.join();
  }
  if (document.activeElement !== select) select.value = params.predictor;
}
$("predictor-select").addEventListener("change", async () => {
  const out = await api("PATCH", "/api/params", { predictor: $("predictor-select").value }).catch(() => null);
  if (out) syncSliders(out.params, out.version);
});

// ---- goals, safety, mode --------------------------------------------------------------------
$("map").addEventListener("click", async (ev) => {
  const goal = map.clientToWorld(ev.clientX, ev.clientY);
  const m = await api("POST", "/api/missions", { goal: { x: goal.x, y: goal.y }, tolerance_m: 0.5 }).catch(() => null);
  if (m) flash(`goal ${m.id} (${goal.x.toFixed(1)}, ${goal.y.toFixed(1)}): ${m.status}`);
});
$("estop").addEventListener("click", () => api("POST", "/api/estop"));
$("estop-reset").addEventListener("click", () => api("POST", "/api/estop/reset"));
$("mode-auto").addEventListener("click", () => api("POST", "/api/mode", { mode: "auto" }));
$("mode-teleop").addEventListener("click", () => api("POST", "/api/mode", { mode: "teleop" }));

// ---- teleop: hold to drive ---------------------------------------------------------------------
const held = new Set();
const KEYS = { w: "forward", arrowup: "forward", s: "back", arrowdown: "back", a: "left", arrowleft: "left", d: "right", arrowright: "right", " ": "stop" };
const OMEGA = 1.0;  // rad/s for left/right

function teleopTwist() {
  const v = Number($("teleop-speed").value);
  let lin = 0, ang = 0;
  if (held.has("forward")) lin += v;
  if (held.has("back")) lin -= v;
  if (held.has("left")) ang += OMEGA;
  if (held.has("right")) ang -= OMEGA;
  if (held.has("stop")) { lin = 0; ang = 0; }
  return { v: lin, omega: ang };
}

setInterval(() => { if (held.size) api("POST", "/api/teleop", teleopTwist()).catch(() => null); }, 100);

function press(dir) { if (!held.has(dir)) { held.add(dir); api("POST", "/api/teleop", teleopTwist()).catch(() => null); } markHeld(); }
function release(dir) {
  if (!held.delete(dir)) return;
  markHeld();
  // let go of everything: stop now rather than when the last command expires
  if (!held.size) api("POST", "/api/teleop", { v: 0, omega: 0 }).catch(() => null);
}
function markHeld() { document.querySelectorAll("[data-drive]").forEach((b) => b.classList.toggle("held", held.has(b.dataset.drive))); }

document.addEventListener("keydown", (ev) => {
  if (ev.target.tagName === "INPUT" || ev.target.tagName === "SELECT") return;
  const dir = KEYS[ev.key.toLowerCase()];
  if (dir) { ev.preventDefault(); press(dir); }
});
document.addEventListener("keyup", (ev) => { const dir = KEYS[ev.key.toLowerCase()]; if (dir) release(dir); });
window.addEventListener("blur", () => { for (const dir of [...held]) release(dir); });
document.querySelectorAll("[data-drive]").forEach((b) => {
  b.addEventListener("pointerdown", (ev) => { ev.preventDefault(); b.setPointerCapture(ev.pointerId); press(b.dataset.drive); });
  for (const type of ["pointerup", "pointercancel", "lostpointercapture"]) b.addEventListener(type, () => release(b.dataset.drive));
});
$("teleop-speed").addEventListener("input", () => { $("teleop-speed-out").textContent = $("teleop-speed").value; });

// ---- planner and scenario pickers ---------------------------------------------------------------------
async function loadPickers() {
  const planner = await api("GET", "/api/planner");
  dom.options($("planner-select"), planner.available.map((n) => [n, n]), planner.name);
  const sc = await api("GET", "/api/scenarios").catch(() => ({ scenarios: [], current: "" }));
  const names = sc.scenarios.length ? sc.scenarios : [sc.current];
  dom.options($("scenario-select"), names.map((n) => [n, n]), sc.current);
  const params = await api("GET", "/api/params");
  await syncSliders(params.params, params.version, params.planner);
  const health = await api("GET", "/api/health");
  if (health.viser_port) {
    const link = $("viser-link");
    link.href = `http://${location.hostname}:${health.viser_port}`;
    link.textContent = `3D view (:${health.viser_port})`;
    link.hidden = false;
  }
}
$("planner-select").addEventListener("change", async () => {
  const out = await api("PUT", "/api/planner", { name: $("planner-select").value }).catch(() => null);
  if (out) { const p = await api("GET", "/api/params"); syncSliders(p.params, p.version, p.planner); }
});
$("demo-toggle").addEventListener("change", () => {
  api("PUT", "/api/demo", { on: $("demo-toggle").checked }).catch(() => null);
});
$("sim-reset").addEventListener("click", () => {
  const body = { scenario: $("scenario-select").value };
  const hs = $("human-speed").value;
  if (hs !== "") body.human_speed = Number(hs);
  api("POST", "/api/sim/reset", body).catch(() => null);
});

loadPickers().catch(() => null);
connect();

// ---- layer toggles -----------------------------------------------------------------------------
document.querySelectorAll("#layers input[data-layer]").forEach((box) => {
  map.layers[box.dataset.layer] = box.checked;
  box.addEventListener("change", () => { map.layers[box.dataset.layer] = box.checked; map.draw(); });
});
