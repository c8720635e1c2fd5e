// peekpass risk-tuning workbench: a thin client of /api/tuning (issue 19).
// Start a job (two planner parameters over lo:hi:n ranges, seeds below 1000, walker
// speeds), watch its progress and ETA, cancel or resume it, and pick a point of the
// speed-safety Pareto front; "apply" sends that setting as one PATCH /api/params, and
// "open episode" records one of the point's episodes (a deterministic re-run,
// POST /api/tuning/{id}/recording) and opens it in the replay page.
// Uses api() and flash() of app.js.
"use strict";

const tuning = (() => {
  const el = (tag, attrs = {}, ...kids) => {
    const node = document.createElement(tag);
    for (const [k, v] of Object.entries(attrs)) {
      if (k === "text") node.textContent = v; else node.setAttribute(k, v);
    }
    for (const kid of kids) node.append(kid);
    return node;
  };
  const num = (id) => document.getElementById(id);
  const fmt = (v) => (Math.abs(v) >= 100 ? v.toFixed(0) : Math.abs(v) >= 10 ? v.toFixed(1) : v.toFixed(3).replace(/\.?0+$/, "") || "0");
  const state = { job: null, timer: null, selected: null, pixels: [], measures: null, fillForm: false,
    opened: new Map(),  // episode key -> replay URL, or "" while it is being recorded
    axes: { x: "", y: "" } };  // measures the operator picked ("": the server's choice for the job)
  const PLOT = { left: 64, right: 14, top: 14, bottom: 40 };

  function rangeRow(i, name, lo, hi, n) {
    return el("div", { class: "tuning-range" },
      el("select", { id: `tuning-name-${i}`, "aria-label": `parameter ${i + 1}` }),
      el("input", { id: `tuning-lo-${i}`, type: "number", step: "any", value: lo, "aria-label": "lo" }),
      el("input", { id: `tuning-hi-${i}`, type: "number", step: "any", value: hi, "aria-label": "hi" }),
      el("input", { id: `tuning-n-${i}`, type: "number", min: "1", max: "50", value: n, "aria-label": "n" }));
  }

  function build(root) {
    root.append(
      el("h2", { text: "Risk tuning: speed vs safety" }),
      el("div", { class: "tuning-grid" },
        el("div", { class: "tuning-form" },
          el("label", {}, "scenario ", el("select", { id: "tuning-scenario" })),
          el("div", { class: "muted", text: "parameter · lo · hi · values" }),
          rangeRow(0, "alpha_peek", 0.05, 0.5, 4), rangeRow(1, "eps_peek", 0, 0.1, 3),
          el("label", {}, "seeds ", el("input", { id: "tuning-seeds", value: "0,1", size: "10",
            title: "comma-separated seeds below 1000 (seeds from 1000 up are kept for evaluation)" })),
          el("label", {}, "walker speeds ", el("input", { id: "tuning-speeds", value: "", size: "10",
            placeholder: "scenario's", title: "comma-separated m/s" }), " m/s"),
          el("label", {}, "time limit ", el("input", { id: "tuning-max-time", type: "number", min: "1",
            placeholder: "scenario's" }), " s"),
          el("div", { class: "row" }, el("button", { id: "tuning-start", text: "Start job" }),
            el("button", { id: "tuning-cancel", text: "Cancel", disabled: "" }),
            el("button", { id: "tuning-resume", text: "Resume", hidden: "" })),
          el("progress", { id: "tuning-progress", max: "1", value: "0" }),
          el("div", { id: "tuning-status", class: "muted", text: "no job" })),
        el("div", { class: "tuning-plot-box" },
          el("div", { class: "tuning-axes" },
            el("label", {}, "x ", el("select", { id: "tuning-x" })),
            el("label", {}, "y ", el("select", { id: "tuning-y" }))),
          el("canvas", { id: "tuning-plot", width: "560", height: "300", "aria-label": "Pareto plot" }),
          el("div", { class: "legend" },
            el("span", {}, el("i", { style: "background:#2e86de" }), "front"),
            el("span", {}, el("i", { style: "background:#b8c2cc" }), "dominated"),
            el("span", {}, el("i", { class: "ring" }), "live parameters"),
            el("span", { text: "bars: seed spread (min-max)" }))),
        el("div", { class: "tuning-detail" },
          el("div", { id: "tuning-point", class: "muted", text: "click a point" }),
          el("button", { id: "tuning-apply", text: "Apply live", disabled: "" }))));
  }

  async function init() {
    const root = num("tuning");
    if (!root) return;
    build(root);
    const [schema, scen, jobs] = await Promise.all([
      api("GET", "/api/params/schema").catch(() => ({ sliders: [] })),
      api("GET", "/api/scenarios").catch(() => ({ scenarios: [], current: "" })),
      api("GET", "/api/tuning").catch(() => null)]);
    const names = schema.sliders.map((s) => s.name);
    for (const i of [0, 1]) {
      const sel = num(`tuning-name-${i}`);
      for (const n of names) sel.append(el("option", { value: n, text: n }));
      sel.value = i === 0 ? "alpha_peek" : "eps_peek";
    }
    for (const s of scen.scenarios) num("tuning-scenario").append(el("option", { value: s, text: s }));
    if (scen.scenarios.includes(scen.current)) num("tuning-scenario").value = scen.current;
    if (jobs) {
      state.measures = jobs;
      for (const m of jobs.progress_measures) num("tuning-x").append(el("option", { value: m.name, text: m.label }));
      for (const m of jobs.safety_measures) num("tuning-y").append(el("option", { value: m.name, text: m.label }));
      if (jobs.defaults) fillForm({ ...jobs.defaults, scenario: num("tuning-scenario").value,
        human_speeds_mps: [], max_time_s: null });
      const latest = jobs.running || (jobs.jobs[0] && jobs.jobs[0].id);
      if (latest) { state.fillForm = true; watch(latest); }
    }
    num("tuning-start").addEventListener("click", start);
    num("tuning-cancel").addEventListener("click", () => state.job && api("DELETE", `/api/tuning/${state.job.id}`)
      .then(show).catch(() => null));
    num("tuning-resume").addEventListener("click", () => state.job && api("POST", `/api/tuning/${state.job.id}/resume`)
      .then((j) => watch(j.id)).catch(() => null));
    num("tuning-apply").addEventListener("click", apply);
    num("tuning-x").addEventListener("change", () => { state.axes.x = num("tuning-x").value; if (state.job) refresh(state.job.id); });
    num("tuning-y").addEventListener("change", () => { state.axes.y = num("tuning-y").value; if (state.job) refresh(state.job.id); });
    num("tuning-plot").addEventListener("click", pick);
  }

  const list = (text, cast) => text.split(",").map((s) => s.trim()).filter((s) => s !== "").map(cast);

  async function start() {
    const ranges = [0, 1].map((i) => ({ name: num(`tuning-name-${i}`).value, lo: Number(num(`tuning-lo-${i}`).value),
      hi: Number(num(`tuning-hi-${i}`).value), n: Number(num(`tuning-n-${i}`).value) }));
    const body = { scenario: num("tuning-scenario").value, ranges, seeds: list(num("tuning-seeds").value, Number),
      human_speeds_mps: list(num("tuning-speeds").value, Number) };
    if (num("tuning-max-time").value) body.max_time_s = Number(num("tuning-max-time").value);
    const job = await api("POST", "/api/tuning", body).catch(() => null);
    if (job) { state.selected = null; showPoint(null); watch(job.id); }
  }

  function watch(id) {
    clearInterval(state.timer);
    refresh(id);
    state.timer = setInterval(() => refresh(id), 500);
  }

  async function refresh(id) {
    // unpicked axes: the server shows the first default measure that tells the job's settings apart
    const q = new URLSearchParams();
    if (state.axes.x) q.set("progress", state.axes.x);
    if (state.axes.y) q.set("safety", state.axes.y);
    const job = await fetch(`/api/tuning/${id}?${q}`).then((r) => (r.ok ? r.json() : null)).catch(() => null);
    if (job) show(job);
  }

  // The form shows what the job on display ran (once, when the page opens on a job).
  function fillForm(spec) {
    num("tuning-scenario").value = spec.scenario;
    spec.ranges.slice(0, 2).forEach((r, i) => {
      num(`tuning-name-${i}`).value = r.name;
      num(`tuning-lo-${i}`).value = r.lo; num(`tuning-hi-${i}`).value = r.hi; num(`tuning-n-${i}`).value = r.n;
    });
    num("tuning-seeds").value = spec.seeds.join(",");
    num("tuning-speeds").value = spec.human_speeds_mps.join(",");
    num("tuning-max-time").value = spec.max_time_s == null ? "" : spec.max_time_s;
  }

  function show(job) {
    if (state.fillForm) { state.fillForm = false; fillForm(job.spec); }
    state.job = job;
    num("tuning-x").value = job.progress_measure.name;
    num("tuning-y").value = job.safety_measure.name;
    const running = job.status === "running";
    if (!running) clearInterval(state.timer);
    num("tuning-progress").value = job.fraction;
    const eta = job.eta_s == null ? "" : ` · ETA ${Math.round(job.eta_s)} s`;
    const failed = job.failed ? ` · ${job.failed} failed to run` : "";
    num("tuning-status").textContent = `job ${job.id} ${job.status} · ${job.done}/${job.total} episodes ` +
      `(${Math.round(100 * job.fraction)} %)${eta}${failed}${job.error ? " · " + job.error : ""}`;
    num("tuning-status").dataset.status = job.status;
    num("tuning-status").dataset.percent = String(Math.round(100 * job.fraction));
    num("tuning-cancel").disabled = !running;
    num("tuning-resume").hidden = !["interrupted", "cancelled", "failed"].includes(job.status);
    draw(job);
    if (state.selected) showPoint(job.points.find((p) => same(p.setting, state.selected.setting)) || null);
  }

  const same = (a, b) => Object.keys(a).length === Object.keys(b).length &&
    Object.keys(a).every((k) => k in b && Math.abs(a[k] - b[k]) <= 1e-9 * Math.max(1, Math.abs(a[k])));

  // Maps [lo, hi] (padded) onto pixels [a, b]; ticks stay at the data's own range.
  function scale(dataLo, dataHi, a, b) {
    let lo = dataLo, hi = dataHi;
    if (hi - lo < 1e-12) { lo -= 0.5; hi += 0.5; }
    const pad = 0.06 * (hi - lo);
    lo -= pad; hi += pad;
    const ticks = dataHi - dataLo < 1e-12 ? [dataLo] : [dataLo, (dataLo + dataHi) / 2, dataHi];
    return { f: (v) => a + ((v - lo) / (hi - lo)) * (b - a), ticks };
  }

  function draw(job) {
    const c = num("tuning-plot"), g = c.getContext("2d");
    g.clearRect(0, 0, c.width, c.height);
    g.fillStyle = "#fff"; g.fillRect(0, 0, c.width, c.height);
    state.pixels = [];
    const pts = job.points;
    if (!pts.length) { g.fillStyle = "#6b7280"; g.fillText("no finished episodes yet", PLOT.left, c.height / 2); return; }
    const xs = pts.flatMap((p) => [p.progress.lo, p.progress.hi]), ys = pts.flatMap((p) => [p.safety.lo, p.safety.hi]);
    const X = scale(Math.min(...xs), Math.max(...xs), PLOT.left, c.width - PLOT.right);
    // better safety up: a "min" measure grows downwards, a "max" one upwards
    const up = job.safety_measure.direction === "max";
    const Y = up ? scale(Math.min(...ys), Math.max(...ys), c.height - PLOT.bottom, PLOT.top)
      : scale(Math.min(...ys), Math.max(...ys), PLOT.top, c.height - PLOT.bottom);
    g.strokeStyle = "#9aa5b1"; g.lineWidth = 1;
    g.strokeRect(PLOT.left, PLOT.top, c.width - PLOT.left - PLOT.right, c.height - PLOT.top - PLOT.bottom);
    g.fillStyle = "#52606d"; g.font = "11px system-ui";
    g.textAlign = "center";
    for (const t of X.ticks) g.fillText(fmt(t), X.f(t), c.height - PLOT.bottom + 14);
    g.textAlign = "right";
    for (const t of Y.ticks) g.fillText(fmt(t), PLOT.left - 4, Y.f(t) + 4);
    g.textAlign = "left";
    const better = job.progress_measure.direction === "min" ? "← better" : "better →";
    g.fillText(`${job.progress_measure.label}  (${better})`, PLOT.left, c.height - 8);
    g.save(); g.translate(12, (c.height - PLOT.bottom + PLOT.top) / 2); g.rotate(-Math.PI / 2);
    g.textAlign = "center"; g.fillText(`${job.safety_measure.label}  (better ↑)`, 0, 0); g.restore();
    const front = pts.filter((p) => p.on_front).sort((a, b) => a.progress.mean - b.progress.mean);
    g.strokeStyle = "#2e86de"; g.lineWidth = 1.5; g.beginPath();
    front.forEach((p, i) => (i ? g.lineTo : g.moveTo).call(g, X.f(p.progress.mean), Y.f(p.safety.mean)));
    g.stroke();
    for (const p of pts) {
      const x = X.f(p.progress.mean), y = Y.f(p.safety.mean);
      g.strokeStyle = p.on_front ? "#2e86de" : "#b8c2cc"; g.lineWidth = 1;
      g.beginPath(); g.moveTo(X.f(p.progress.lo), y); g.lineTo(X.f(p.progress.hi), y);
      g.moveTo(x, Y.f(p.safety.lo)); g.lineTo(x, Y.f(p.safety.hi)); g.stroke();
      g.fillStyle = p.on_front ? "#2e86de" : "#b8c2cc";
      g.beginPath(); g.arc(x, y, p.on_front ? 6 : 4.5, 0, 2 * Math.PI); g.fill();
      if (p.failures) { g.strokeStyle = "#c0392b"; g.lineWidth = 2; g.stroke(); }
      if (Object.keys(job.live).length && same(p.setting, job.live)) {
        g.strokeStyle = "#d68910"; g.lineWidth = 2.5; g.beginPath(); g.arc(x, y, 10, 0, 2 * Math.PI); g.stroke();
      }
      if (state.selected && same(p.setting, state.selected.setting)) {
        g.strokeStyle = "#1f2933"; g.lineWidth = 1.5; g.strokeRect(x - 9, y - 9, 18, 18);
      }
      state.pixels.push({ x, y, point: p });
    }
    const onGrid = pts.some((p) => same(p.setting, job.live));
    if (Object.keys(job.live).length && !onGrid) {
      g.fillStyle = "#d68910";
      g.fillText(`live: ${Object.entries(job.live).map(([k, v]) => `${k}=${fmt(v)}`).join(" ")} (not on the grid)`,
        PLOT.left + 6, PLOT.top + 12);
    }
  }

  function pick(ev) {
    const c = num("tuning-plot"), r = c.getBoundingClientRect();
    const x = (ev.clientX - r.left) * (c.width / r.width), y = (ev.clientY - r.top) * (c.height / r.height);
    let best = null, bestD = 14 * 14;
    for (const px of state.pixels) {
      const d = (px.x - x) ** 2 + (px.y - y) ** 2;
      if (d < bestD) { best = px.point; bestD = d; }
    }
    state.selected = best;
    showPoint(best);
    if (state.job) draw(state.job);
  }

  function showPoint(p) {
    const box = num("tuning-point");
    num("tuning-apply").disabled = !p;
    box.dataset.setting = p ? JSON.stringify(p.setting) : "";
    if (!p) { box.textContent = "click a point"; return; }
    const job = state.job, spread = (s) => `${fmt(s.mean)} [${fmt(s.lo)}, ${fmt(s.hi)}] ± ${fmt(s.std)}`;
    box.replaceChildren(el("table", {}, el("tbody", {},
      ...Object.entries(p.setting).map(([k, v]) => el("tr", {}, el("td", { text: k }), el("td", { text: fmt(v) }))),
      el("tr", {}, el("td", { text: job.progress_measure.label }), el("td", { text: spread(p.progress) })),
      el("tr", {}, el("td", { text: job.safety_measure.label }), el("td", { text: spread(p.safety) })),
      el("tr", {}, el("td", { text: "episodes (failed)" }), el("td", { text: `${p.episodes} (${p.failures})` })),
      el("tr", {}, el("td", { text: "on the front" }), el("td", { text: p.on_front ? "yes" : "no" })))),
    el("div", { class: "muted", text: `${job.spec.planner} on ${job.spec.scenario}, seeds ${job.spec.seeds.join(",")}` +
      (job.spec.human_speeds_mps.length ? `, walkers ${job.spec.human_speeds_mps.join(",")} m/s` : "") }),
    el("ul", { class: "tuning-episodes", "aria-label": "episodes" }, ...(p.runs || []).map((r) => episodeRow(p, r))));
  }

  // One episode of the selected point: seed, walker speed, outcome, and its replay once recorded.
  function episodeRow(p, r) {
    const url = state.opened.get(r.key);
    const label = `seed ${r.seed}` + (r.human_speed_mps == null ? "" : ` · walkers ${fmt(r.human_speed_mps)} m/s`) +
      ` · ${r.outcome} `;
    const row = el("li", { "data-key": r.key, title: `episode ${r.key}` }, label);
    if (url) row.append(el("a", { class: "tuning-replay", href: url, target: "_blank", rel: "noopener",
      text: "replay" }));
    else {
      const button = el("button", { class: "tuning-open", text: url === "" ? "recording…" : "open episode",
        title: "run this episode again with the recorder (deterministic) and open its replay" });
      if (url === "") button.disabled = true;
      button.addEventListener("click", () => openEpisode(p, r));
      row.append(button);
    }
    return row;
  }

  async function openEpisode(p, r) {
    if (!state.job || state.opened.has(r.key)) return;
    const jobId = state.job.id;
    state.opened.set(r.key, "");
    showPoint(p);
    const out = await api("POST", `/api/tuning/${jobId}/recording`,
      { setting: p.setting, seed: r.seed, human_speed_mps: r.human_speed_mps }).catch(() => null);
    if (out) state.opened.set(r.key, out.replay_url); else state.opened.delete(r.key);
    if (out && out.note) flash(`episode ${r.key}: ${out.note}`);
    if (state.selected && same(state.selected.setting, p.setting)) showPoint(state.selected);
    if (out) window.open(out.replay_url, "_blank", "noopener");  // a blocked pop-up leaves the link
  }

  async function apply() {
    if (!state.selected) return;
    const out = await api("PATCH", "/api/params", state.selected.setting).catch(() => null);
    if (out && typeof syncSliders === "function") syncSliders(out.params, out.version, out.planner);
    if (out && state.job) refresh(state.job.id);
  }

  // Screen position of the i-th front point (in order of progress), for tests and tours.
  function frontPoint(i) {
    const c = num("tuning-plot"), r = c.getBoundingClientRect();
    const front = state.pixels.filter((px) => px.point.on_front).sort((a, b) => a.point.progress.mean - b.point.progress.mean);
    const px = front[i];
    return px ? { x: r.left + px.x * (r.width / c.width), y: r.top + px.y * (r.height / c.height), setting: px.point.setting } : null;
  }

  init();
  return { frontPoint, state };
})();
