// peekpass replay: a recording's ticks drawn with the live dashboard's MapView (draw.js).
// ?rec=ID picks the recording (`file` under `peekpass replay`, a run id in the live server).
"use strict";

const $ = (id) => document.getElementById(id);
const recId = new URLSearchParams(location.search).get("rec") || "file";
const map = new MapView($("map"));
const MANEUVER_COLORS = { PEEK: "#8e44ad", PASS: "#1e8e3e", FOLLOW: "#d68910", CRUISE: "#2e86de",
  MERGE: "#16a085", STOP: "#c0392b" };
// marks under the strip (dark for collisions, so a STOP stretch and a collision never look alike)
const EVENT_COLORS = { collision: "#1f2933", personal_space: "#f39c12" };
const player = { summary: null, tick: -1, playing: false, cache: new Map(), gridKey: null, timer: null,
  shown: null, pace: [] };
// the achieved playback rate is measured over this much wall time [ms], and shown below this share of the asked one
const PACE_WINDOW_MS = 2000, PACE_SHOWN_BELOW = 0.9;

async function getJSON(path) {
  const r = await fetch(path);
  const data = await r.json().catch(() => ({}));
  if (!r.ok) throw new Error(data.detail || `${path}: ${r.status}`);
  return data;
}

// Bulk positions arrive as integer centimetres (keys ending in _cm), as in the live stream (app.js).
function metres(a) { return Array.isArray(a) ? a.map(metres) : a / 100; }
function decodeFrame(f) {
  for (const key of ["predicted", "psi", "laser"]) if (f[key + "_cm"]) f[key] = metres(f[key + "_cm"]);
  for (const c of (f.candidates || []).concat(f.chosen ? [f.chosen] : [])) c.xy = metres(c.xy_cm);
  return f;
}

function fmt(v) {
  if (v === null || v === undefined) return "—";
  if (typeof v === "number") return Math.abs(v) >= 100 ? v.toFixed(0) : v.toFixed(3).replace(/\.?0+$/, "") || "0";
  return String(v);
}

function table(id, rows) {
  dom.fill($(id).tBodies[0], rows.map(([k, v]) => dom.row([k, fmt(v)])));
}

function tickData(i) {
  if (!player.cache.has(i)) {
    player.cache.set(i, getJSON(`/api/replay/${encodeURIComponent(recId)}/ticks/${i}`).then((d) => {
      decodeFrame(d.frame);
      return d;
    }));
    if (player.cache.size > 400) player.cache.delete(player.cache.keys().next().value);
  }
  return player.cache.get(i);
}

async function show(i) {
  const s = player.summary;
  i = Math.max(0, Math.min(s.ticks - 1, i));
  const d = await tickData(i);
  player.tick = i;
  player.shown = d;
  if (d.grid) {
    const key = `${d.grid.version}:${d.grid.png.length}:${d.grid.png.slice(-32)}`;
    if (key !== player.gridKey) { player.gridKey = key; map.setGrid(d.grid); }
  }
  map.setFrame(d.frame);
  const f = d.frame;
  $("timeline").value = String(i);
  $("tick-label").textContent = `tick ${i + 1} / ${s.ticks} · t = ${f.t === null ? "—" : f.t.toFixed(1)} s · seq ${f.seq}`;
  $("maneuver").textContent = f.maneuver;
  $("maneuver").className = "pill maneuver " + f.maneuver;
  const chosen = d.plan.chosen;
  const rows = chosen ? Object.entries(chosen.terms).map(([k, v]) => [k, v]).concat([["total J", chosen.total]])
    : [["no plan", null]];
  table("cost-table", rows);
  $("reason").textContent = d.plan.reason ? `reason: ${d.plan.reason}` : "";
  table("metrics-table", Object.entries(d.metrics.metrics || {}));
  document.body.dataset.tick = String(i);
  document.body.dataset.seq = String(f.seq);
}

function drawEvents() {
  const cv = $("events"), ctx = cv.getContext("2d"), s = player.summary, n = Math.max(1, s.ticks);
  const x = (i) => (i / n) * cv.width;
  s.maneuvers.forEach((m, i) => { ctx.fillStyle = MANEUVER_COLORS[m] || "#52606d"; ctx.fillRect(x(i), 0, x(1) + 1, 10); });
  for (const [name, color] of Object.entries(EVENT_COLORS)) {
    ctx.fillStyle = color;
    for (const i of s.events[name] || []) ctx.fillRect(x(i) - 1, 10, 3, 8);
  }
}

// The maneuver strip's legend: the colours drawEvents uses, built from the same table.
function drawLegend() {
  const swatch = (color, label) => {
    const i = dom.el("i");
    i.style.background = color;
    return dom.el("span", {}, i, label);
  };
  dom.fill($("events-legend"), [...Object.entries(MANEUVER_COLORS).map(([m, c]) => swatch(c, m)),
    swatch("#52606d", "other"), swatch(EVENT_COLORS.collision, "collision (mark)"),
    swatch(EVENT_COLORS.personal_space, "personal-space entry (mark)")]);
}

function stop() {
  player.playing = false;
  clearTimeout(player.timer);
  $("play").textContent = "play";
  player.pace = [];
  $("pace").hidden = true;
}

// The playback rate achieved over the last PACE_WINDOW_MS of wall time (run seconds per wall
// second over the asked rate's), shown when the machine cannot keep up with the asked rate.
function notePace(t) {
  const now = performance.now(), asked = Number($("speed").value);
  if (t === null || t === undefined) return;
  player.pace.push([now, t]);
  while (player.pace.length > 2 && now - player.pace[1][0] >= PACE_WINDOW_MS) player.pace.shift();
  const [w0, t0] = player.pace[0];
  if (now - w0 < PACE_WINDOW_MS / 2) return;  // too short a window to tell
  const achieved = ((t - t0) * 1000) / (now - w0);
  const behind = achieved < asked * PACE_SHOWN_BELOW;
  $("pace").hidden = !behind;
  $("pace").textContent = `playing at ${achieved.toFixed(2)}× (asked ${asked}×): this machine cannot keep up`;
  document.body.dataset.achievedRate = achieved.toFixed(3);
}

async function playStep() {
  if (!player.playing) return;
  const started = performance.now();
  const s = player.summary;
  if (player.tick >= s.ticks - 1) { stop(); return; }
  const t0 = player.shown.frame.t;
  await show(player.tick + 1);
  if (!player.playing) return;
  notePace(player.shown.frame.t);
  const next = player.tick < s.ticks - 1 ? await tickData(player.tick + 1) : null;
  const dt = next && next.frame.t !== null && t0 !== null ? Math.max(0.01, next.frame.t - player.shown.frame.t) : 0.1;
  // the time spent loading this tick counts against the wait, so a machine that nearly keeps up does
  const wait = (dt * 1000) / Number($("speed").value) - (performance.now() - started);
  player.timer = setTimeout(playStep, Math.max(0, wait));
}

function jump(name) {
  stop();
  const next = (player.summary.events[name] || []).find((i) => i > player.tick);
  $("jump-note").textContent = next === undefined ? `no ${name.replace("_", "-")} after this tick` : "";
  if (next !== undefined) show(next);
}

async function load() {
  try {
    player.summary = await getJSON(`/api/replay/${encodeURIComponent(recId)}`);
  } catch (err) {
    $("file").textContent = String(err.message || err);
    document.body.dataset.ready = "error";
    return;
  }
  const s = player.summary;
  $("file").textContent = s.file;
  $("history-link").hidden = !s.history;  // peekpass replay serves one file and no run history
  $("truncated").hidden = !s.truncated || s.recording;
  if (s.truncated) $("truncated").title = `truncated: read up to the last complete chunk (${s.error || "no footer"})`;
  $("recording").hidden = !s.recording;  // a run in progress: its file is not closed yet
  $("timeline").max = String(Math.max(0, s.ticks - 1));
  const meta = s.metadata || {};
  const complete = s.recording ? "no (still recording)" : s.truncated ? "no (truncated)" : "yes";
  table("meta-table", [["ticks", s.ticks], ["complete", complete],
    ...["scenario", "seed", "planner", "predictor", "commit", "created", "run_id"].map((k) => [k, meta[k] || "—"])]);
  drawEvents();
  drawLegend();
  if (s.ticks) await show(0);
  document.body.dataset.ticks = String(s.ticks);
  document.body.dataset.truncated = s.truncated && !s.recording ? "1" : "0";
  document.body.dataset.recording = s.recording ? "1" : "0";
  document.body.dataset.ready = "1";
}

$("play").addEventListener("click", () => {
  if (player.playing) { stop(); return; }
  player.playing = true;
  $("play").textContent = "pause";
  playStep();
});
$("step-fwd").addEventListener("click", () => { stop(); show(player.tick + 1); });
$("step-back").addEventListener("click", () => { stop(); show(player.tick - 1); });
$("timeline").addEventListener("input", (ev) => { stop(); show(Number(ev.target.value)); });
$("speed").addEventListener("change", () => { player.pace = []; $("pace").hidden = true; });
for (const name of ["maneuver", "collision", "personal_space"]) $(`next-${name}`).addEventListener("click", () => jump(name));
for (const box of document.querySelectorAll("#layers input[data-layer]")) {
  map.layers[box.dataset.layer] = box.checked;
  box.addEventListener("change", () => { map.layers[box.dataset.layer] = box.checked; map.draw(); });
}
window.replay = { map, player, show };
load();
