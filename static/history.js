// peekpass run history: runs from GET /api/runs, filtered here; replays and side-by-side comparison.
"use strict";

const $ = (id) => document.getElementById(id);
const state = { runs: [], ticked: [] };

function fmt(v) {
  if (v === null || v === undefined) return "—";
  if (typeof v === "number") return Math.abs(v) >= 100 ? v.toFixed(0) : v.toFixed(3).replace(/\.?0+$/, "") || "0";
  return String(v);
}

function collisions(m) {
  const keys = ["collisions_human", "collisions_wall", "collisions"];
  return keys.some((k) => typeof m[k] === "number") ? keys.reduce((s, k) => s + (m[k] || 0), 0) : null;
}

function fillSelect(id, values) {
  const el = $(id), keep = el.value;
  dom.options(el, [["", "all"], ...[...new Set(values)].sort().map((v) => [String(v), String(v)])]);
  el.value = keep;
}

function shown() {
  const p = $("filter-planner").value, s = $("filter-scenario").value, o = $("filter-status").value;
  return state.runs.filter((r) => (!p || r.planner === p) && (!s || r.scenario === s) && (!o || r.status === o));
}

function recordingCell(r) {
  if (!r.recording) return dom.el("span", { class: "muted", text: "none" });
  const cell = dom.el("span", {},
    dom.el("a", { class: "replay", href: `/static/replay.html?rec=${encodeURIComponent(r.id)}`, text: "replay" }), " · ",
    dom.el("a", { href: r.recording.url, download: true, text: `${(r.recording.bytes / 1e6).toFixed(2)} MB` }));
  if (!r.recording.complete && r.status === "running") {
    cell.append(" ", dom.el("span", { class: "pill live", text: "recording",
      title: "the run is in progress: its file is still being written" }));
  } else if (!r.recording.complete) {
    cell.append(" ", dom.el("span", { class: "pill bad", text: "truncated",
      title: "not closed: cut short (readable up to its last flushed chunk)" }));
  }
  return cell;
}

function render() {
  const rows = shown();
  $("count").textContent = `${rows.length} of ${state.runs.length} runs`;
  dom.fill($("runs").tBodies[0], rows.map((r) => {
    const m = r.metrics || {};
    const started = r.started_s ? new Date(r.started_s * 1000).toLocaleString() : "—";
    const pick = dom.el("input", { type: "checkbox", class: "pick", checked: state.ticked.includes(r.id) });
    return dom.row([pick, r.id, started, fmt(r.scenario), fmt(r.planner), fmt(r.status), fmt(r.outcome),
      fmt(m.time_to_goal_s), fmt(m.avg_speed), fmt(collisions(m)), fmt(m.personal_space_violations), recordingCell(r)],
    { "data-run": r.id });
  }));
  for (const box of document.querySelectorAll("#runs .pick")) {
    box.addEventListener("change", (ev) => {
      const id = ev.target.closest("tr").dataset.run;
      state.ticked = state.ticked.filter((x) => x !== id);
      if (ev.target.checked) state.ticked = state.ticked.concat([id]).slice(-2);
      render();
    });
  }
  $("compare").disabled = state.ticked.length !== 2;
  document.body.dataset.rows = String(rows.length);
}

function compare() {
  const [a, b] = state.ticked.map((id) => state.runs.find((r) => r.id === id));
  const keys = [...new Set(Object.keys(a.metrics || {}).concat(Object.keys(b.metrics || {})))].sort();
  const rows = [["scenario", a.scenario, b.scenario], ["planner", a.planner, b.planner], ["status", a.status, b.status],
    ...keys.map((k) => [k, (a.metrics || {})[k], (b.metrics || {})[k]])];
  dom.fill($("compare-table").tHead, [dom.el("tr", {}, dom.el("th", { text: "metric" }),
    ...[a, b].map((r) => dom.el("th", { text: `${r.id} (${r.planner})` })))]);
  dom.fill($("compare-table").tBodies[0], rows.map(([k, x, y]) => {
    const diff = x !== y ? "diff" : null;
    return dom.el("tr", {}, dom.el("td", { text: k }), dom.el("td", { class: diff, text: fmt(x) }),
      dom.el("td", { class: diff, text: fmt(y) }));
  }));
  dom.fill($("compare-replays"), [a, b].map((r) => r.recording
    ? dom.el("iframe", { title: `replay of ${r.id}`, src: `/static/replay.html?rec=${encodeURIComponent(r.id)}` })
    : dom.el("div", { class: "muted", text: `${r.id}: no recording` })));
  $("comparison").hidden = false;
  document.body.dataset.compared = state.ticked.join(",");
}

async function load() {
  const r = await fetch("/api/runs?limit=500");
  const body = await r.json().catch(() => ({}));
  if (!r.ok) { $("note").textContent = body.detail || `GET /api/runs: ${r.status}`; return; }
  state.runs = body.runs;
  if (body.total > body.runs.length) $("note").textContent = `newest ${body.runs.length} of ${body.total}`;
  fillSelect("filter-planner", state.runs.map((x) => x.planner));
  fillSelect("filter-scenario", state.runs.map((x) => x.scenario));
  fillSelect("filter-status", state.runs.map((x) => x.status));
  render();
  document.body.dataset.ready = "1";
}

for (const id of ["filter-planner", "filter-scenario", "filter-status"]) $(id).addEventListener("change", render);
$("compare").addEventListener("click", compare);
load();
