// peekpass run history: runs from GET /api/runs, filtered here; replays and side-by-side comparison.
"use strict";

const $ = (id) => document.getElementById(id);
const state = { runs: [], ticked: [] };

function fmt(v) {
  if (v === null || v === undefined) return "—";
  if (typeof v === "number") return Math.abs(v) >= 100 ? v.toFixed(0) : v.toFixed(3).replace(/\.?0+$/, "") || "0";
  return String(v);
}

function esc(text) {
  return String(text).replace(/[&<>"']/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;" }[c]));
}

function collisions(m) {
  const keys = ["collisions_human", "collisions_wall", "collisions"];
  return keys.some((k) => typeof m[k] === "number") ? keys.reduce((s, k) => s + (m[k] || 0), 0) : null;
}

function fillSelect(id, values) {
  const el = $(id), keep = el.value;
  el.innerHTML = '<option value="">all</option>' + [...new Set(values)].sort().map((v) => `<option>${esc(v)}</option>`).join("");
  el.value = keep;
}

function shown() {
  const p = $("filter-planner").value, s = $("filter-scenario").value, o = $("filter-status").value;
  return state.runs.filter((r) => (!p || r.planner === p) && (!s || r.scenario === s) && (!o || r.status === o));
}

function recordingCell(r) {
  if (!r.recording) return '<span class="muted">none</span>';
  const cut = r.recording.complete ? "" : ' <span class="pill bad" title="not closed: still being written, or cut short (readable up to its last flushed chunk)">truncated</span>';
  return `<a class="replay" href="/static/replay.html?rec=${encodeURIComponent(r.id)}">replay</a> · ` +
    `<a href="${esc(r.recording.url)}" download>${(r.recording.bytes / 1e6).toFixed(2)} MB</a>${cut}`;
}

function render() {
  const rows = shown();
  $("count").textContent = `${rows.length} of ${state.runs.length} runs`;
  $("runs").tBodies[0].innerHTML = rows.map((r) => {
    const m = r.metrics || {};
    const started = r.started_s ? new Date(r.started_s * 1000).toLocaleString() : "—";
    const ticked = state.ticked.includes(r.id) ? "checked" : "";
    return `<tr data-run="${esc(r.id)}"><td><input type="checkbox" class="pick" ${ticked}></td>` +
      `<td>${esc(r.id)}</td><td>${esc(started)}</td><td>${esc(r.scenario)}</td><td>${esc(r.planner)}</td>` +
      `<td>${esc(r.status)}</td><td>${esc(r.outcome)}</td><td>${fmt(m.time_to_goal_s)}</td><td>${fmt(m.avg_speed)}</td>` +
      `<td>${fmt(collisions(m))}</td><td>${fmt(m.personal_space_violations)}</td><td>${recordingCell(r)}</td></tr>`;
  }).join("");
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
  const head = `<tr><th>metric</th><th>${esc(a.id)} (${esc(a.planner)})</th><th>${esc(b.id)} (${esc(b.planner)})</th></tr>`;
  const rows = [["scenario", a.scenario, b.scenario], ["planner", a.planner, b.planner], ["status", a.status, b.status],
    ...keys.map((k) => [k, (a.metrics || {})[k], (b.metrics || {})[k]])];
  $("compare-table").tHead.innerHTML = head;
  $("compare-table").tBodies[0].innerHTML = rows.map(([k, x, y]) =>
    `<tr><td>${esc(k)}</td><td class="${x !== y ? "diff" : ""}">${esc(fmt(x))}</td><td class="${x !== y ? "diff" : ""}">${esc(fmt(y))}</td></tr>`).join("");
  $("compare-replays").innerHTML = [a, b].map((r) => r.recording
    ? `<iframe title="replay of ${esc(r.id)}" src="/static/replay.html?rec=${encodeURIComponent(r.id)}"></iframe>`
    : `<div class="muted">${esc(r.id)}: no recording</div>`).join("");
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
