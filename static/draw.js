// Top-down map of the hallway: costmap, unseen region, humans, predictions, Psi,
// candidate fan, chosen plan, the fail-safe's reachable front and stored contingency. World frame W: x along the hallway, y across (up on screen).
"use strict";

class MapView {
  constructor(canvas) {
    this.canvas = canvas;
    this.ctx = canvas.getContext("2d");
    this.pxPerM = 60;            // zoom [px/m]
    this.lookAheadM = 4;         // the view centre leads the robot [m]
    this.center = { x: 8, y: 0 };
    this.layers = {};
    this.grid = null;            // { origin, resolution, rows, cols, image (canvas) }
    this.gridPending = 0;
    this.frame = null;
    canvas.addEventListener("wheel", (ev) => {
      ev.preventDefault();
      const f = ev.deltaY < 0 ? 1.15 : 1 / 1.15;
      this.pxPerM = Math.min(400, Math.max(8, this.pxPerM * f));
      this.draw();
    }, { passive: false });
  }

  // world [m] -> canvas pixel
  sx(x) { return (x - this.center.x) * this.pxPerM + this.canvas.width / 2; }
  sy(y) { return this.canvas.height / 2 - (y - this.center.y) * this.pxPerM; }

  // client (CSS) pixel -> world [m]
  clientToWorld(clientX, clientY) {
    const r = this.canvas.getBoundingClientRect();
    const px = (clientX - r.left) * (this.canvas.width / r.width);
    const py = (clientY - r.top) * (this.canvas.height / r.height);
    return {
      x: (px - this.canvas.width / 2) / this.pxPerM + this.center.x,
      y: (this.canvas.height / 2 - py) / this.pxPerM + this.center.y,
    };
  }

  // Decode the RGB PNG (R: static cost, G: visible, B: static obstacle) into a coloured image.
  setGrid(msg) {
    const token = ++this.gridPending;
    const img = new Image();
    img.onload = () => {
      if (token !== this.gridPending) return;      // a newer grid already arrived
      const src = document.createElement("canvas");
      src.width = msg.cols; src.height = msg.rows;
      const sctx = src.getContext("2d");
      sctx.drawImage(img, 0, 0);
      const data = sctx.getImageData(0, 0, msg.cols, msg.rows);
      const out = sctx.createImageData(msg.cols, msg.rows);
      const costs = sctx.createImageData(msg.cols, msg.rows);
      const unseen = sctx.createImageData(msg.cols, msg.rows);
      const d = data.data, o = out.data, c = costs.data, u = unseen.data;
      for (let i = 0; i < d.length; i += 4) {
        const cost = d[i], visible = d[i + 1] > 127, wall = d[i + 2] > 127;
        o[i + 3] = 255;
        if (wall) { o[i] = 60; o[i + 1] = 64; o[i + 2] = 72; continue; }
        o[i] = 232; o[i + 1] = 232; o[i + 2] = 232;
        if (cost) { c[i] = 192; c[i + 1] = 57; c[i + 2] = 43; c[i + 3] = Math.round(cost * 0.8); }
        if (!visible) { u[i] = 70; u[i + 1] = 76; u[i + 2] = 90; u[i + 3] = 150; }
      }
      const image = (pixels) => {
        const cv = document.createElement("canvas");
        cv.width = msg.cols; cv.height = msg.rows;
        cv.getContext("2d").putImageData(pixels, 0, 0);
        return cv;
      };
      const base = image(out), cost = image(costs), shade = image(unseen);
      this.grid = { origin: msg.origin, resolution: msg.resolution, rows: msg.rows, cols: msg.cols,
                    base, cost, shade, version: msg.version };
      this.draw();
    };
    img.src = "data:image/png;base64," + msg.png;
  }

  setFrame(frame) {
    this.frame = frame;
    if (frame.robot) {
      const halfW = this.canvas.width / 2 / this.pxPerM;
      let cx = frame.robot.x + this.lookAheadM;
      if (frame.hallway) cx = Math.max(Math.min(cx, frame.hallway.length + 1 - halfW), halfW - 1);
      // Off the main hallway (a bend's leg, a cross corridor) the view follows the robot across too.
      const halfWidth = frame.hallway ? frame.hallway.width / 2 : Infinity;
      this.center = { x: cx, y: Math.abs(frame.robot.y) > halfWidth ? frame.robot.y : 0 };
    }
    this.draw();
  }

  on(layer) { return this.layers[layer] !== false; }

  drawGridImage(image) {
    const g = this.grid, ctx = this.ctx;
    ctx.save();
    ctx.imageSmoothingEnabled = false;
    ctx.translate(this.sx(g.origin[0]), this.sy(g.origin[1]));
    ctx.scale(g.resolution * this.pxPerM, -g.resolution * this.pxPerM);
    ctx.drawImage(image, 0, 0);
    ctx.restore();
  }

  polyline(points, color, width, alpha = 1) {
    if (!points || points.length < 2) return;
    const ctx = this.ctx;
    ctx.globalAlpha = alpha;
    ctx.strokeStyle = color; ctx.lineWidth = width;
    ctx.beginPath();
    ctx.moveTo(this.sx(points[0][0]), this.sy(points[0][1]));
    for (let i = 1; i < points.length; i++) ctx.lineTo(this.sx(points[i][0]), this.sy(points[i][1]));
    ctx.stroke();
    ctx.globalAlpha = 1;
  }

  disc(x, y, r, fill, stroke) {
    const ctx = this.ctx;
    ctx.beginPath();
    ctx.arc(this.sx(x), this.sy(y), Math.max(2, r * this.pxPerM), 0, 2 * Math.PI);
    if (fill) { ctx.fillStyle = fill; ctx.fill(); }
    if (stroke) { ctx.strokeStyle = stroke; ctx.lineWidth = 1.5; ctx.stroke(); }
  }

  static costColor(t) {              // t in [0, 1]: green -> yellow -> red
    const r = t < 0.5 ? Math.round(46 + 2 * t * (241 - 46)) : 231;
    const g = t < 0.5 ? 204 : Math.round(196 - 2 * (t - 0.5) * (196 - 76));
    return `rgb(${r},${g},${t < 0.5 ? 113 - Math.round(2 * t * 98) : 60})`;
  }

  draw() {
    const ctx = this.ctx, f = this.frame, W = this.canvas.width, H = this.canvas.height;
    ctx.fillStyle = "#2b2f36";
    ctx.fillRect(0, 0, W, H);
    if (this.grid) {
      this.drawGridImage(this.grid.base);
      if (this.on("costmap")) this.drawGridImage(this.grid.cost);
      if (this.on("unseen")) this.drawGridImage(this.grid.shade);
    }
    this.drawMetreTicks();
    if (!f) return;
    if (this.on("laser") && f.laser) {
      ctx.fillStyle = "#e74c3c";
      for (const [x, y] of f.laser) ctx.fillRect(this.sx(x) - 1, this.sy(y) - 1, 2, 2);
    }
    if (this.on("truth") && f.truth) {
      for (const [x, y, r] of f.truth) this.disc(x, y, r, "rgba(243,156,18,0.18)", "rgba(243,156,18,0.5)");
    }
    ctx.save();
    if (this.grid) {  // rollouts are drawn inside the mapped area only
      const g = this.grid;
      ctx.beginPath();
      ctx.rect(this.sx(g.origin[0]), this.sy(g.origin[1] + g.rows * g.resolution),
               g.cols * g.resolution * this.pxPerM, g.rows * g.resolution * this.pxPerM);
      ctx.clip();
    }
    // A held robot is not following its plan (e-stop, fault, hold, timeout): the plan is not drawn.
    const planShown = !f.held;
    if (planShown && this.on("psi") && f.psi) {
      for (const traj of f.psi) {
        this.polyline(traj, "#16a085", 1, 0.35);
        const end = traj[traj.length - 1];
        ctx.fillStyle = "#16a085";
        ctx.fillRect(this.sx(traj[0][0]) - 2, this.sy(traj[0][1]) - 2, 4, 4);
        ctx.fillRect(this.sx(end[0]) - 1, this.sy(end[1]) - 1, 2, 2);
      }
    }
    if (planShown && this.on("predicted") && f.predicted) {
      for (const human of f.predicted) for (const sample of human) this.polyline(sample, "#9b59b6", 1, 0.45);
    }
    ctx.restore();
    if (planShown && this.on("candidates") && f.candidates && f.candidates.length) {
      const totals = f.candidates.map((c) => c.total).filter((t) => t !== null);
      const lo = Math.min(...totals), hi = Math.max(...totals);
      for (let i = f.candidates.length - 1; i >= 0; i--) {
        const c = f.candidates[i];
        const t = hi > lo && c.total !== null ? (c.total - lo) / (hi - lo) : 0;
        this.polyline(c.xy, MapView.costColor(t), 1.5, 0.8);
      }
    }
    if (planShown && this.on("chosen") && f.chosen) this.polyline(f.chosen.xy, "#2e86de", 4, 0.95);
    this.drawFailsafe(f.failsafe && this.on("failsafe") ? f.failsafe : null);
    if (this.on("humans") && f.humans) {
      for (const h of f.humans) {
        this.disc(h.x, h.y, h.r, "#f39c12", "#7e5109");
        this.polyline([[h.x, h.y], [h.x + h.vx, h.y + h.vy]], "#7e5109", 2);
      }
    }
    if (f.mission) {
      const [gx, gy] = f.mission.goal;
      ctx.strokeStyle = "#27ae60"; ctx.lineWidth = 3;
      const X = this.sx(gx), Y = this.sy(gy);
      ctx.beginPath(); ctx.moveTo(X - 8, Y - 8); ctx.lineTo(X + 8, Y + 8);
      ctx.moveTo(X + 8, Y - 8); ctx.lineTo(X - 8, Y + 8); ctx.stroke();
    }
    if (f.robot) {
      const r = f.robot;
      this.disc(r.x, r.y, r.radius || 0.3, "#2e86de", "#0b3d75");
      const hx = r.x + Math.cos(r.theta) * (r.radius || 0.3) * 1.6;
      const hy = r.y + Math.sin(r.theta) * (r.radius || 0.3) * 1.6;
      this.polyline([[r.x, r.y], [hx, hy]], "#ffffff", 3);
      ctx.fillStyle = "#ffffff";
      ctx.font = "bold 14px system-ui, sans-serif";
      const label = f.held ? (MapView.HELD_LABELS[f.held.kind] || f.held.kind) : f.maneuver;
      ctx.fillText(label, this.sx(r.x) - 20, this.sy(r.y) - (r.radius || 0.3) * this.pxPerM - 10);
    }
    if (f.estop || f.held) {
      const kind = f.held ? f.held.kind : "estop";
      ctx.fillStyle = MapView.HELD_COLOURS[kind] || MapView.HELD_COLOURS.estop;
      ctx.fillRect(0, 0, W, 34);
      ctx.fillStyle = "#fff"; ctx.font = "bold 20px system-ui, sans-serif";
      ctx.fillText(kind === "estop" ? "E-STOP LATCHED" : `${MapView.HELD_LABELS[kind] || kind}: ${f.held.reason}`, 12, 24);
    }
  }

  // The planner's fail-safe: cells a hidden person may occupy now (the reachable front, dots) and
  // the stored contingency (the chosen tick, then braking to rest; dashed, red while it runs).
  // What was drawn is on the canvas's data-front-points / data-contingency-points (browser tests).
  drawFailsafe(fs) {
    const ctx = this.ctx, ds = this.canvas.dataset;
    const metres = (cm) => (cm || []).map(([x, y]) => [x / 100, y / 100]);  // the frame's integer cm
    const front = fs ? metres(fs.front_cm) : [], path = fs ? metres(fs.contingency_cm) : [];
    ds.frontPoints = String(front.length);
    ds.contingencyPoints = String(path.length);
    ds.contingencyRunning = fs && fs.running ? "1" : "0";
    if (!fs) return;
    ctx.fillStyle = "rgba(231,76,60,0.8)";
    for (const [x, y] of front) ctx.fillRect(this.sx(x) - 1.5, this.sy(y) - 1.5, 3, 3);
    ctx.save();
    ctx.setLineDash([6, 4]);
    this.polyline(path, fs.running ? "#e74c3c" : "#f1c40f", 3, 0.95);
    ctx.restore();
    if (path.length) {
      const [x, y] = path[path.length - 1];
      this.disc(x, y, 0.08, fs.running ? "#e74c3c" : "#f1c40f", "#000");
    }
  }

  // What holds the robot (the frame's `held.kind`): label and colour, shared with the header.
  static HELD_LABELS = { estop: "E-STOP", fault: "FAULT", hold: "ON HOLD", timeout: "NO COMMAND" };
  static HELD_COLOURS = { estop: "rgba(208,2,27,0.85)", fault: "rgba(192,57,43,0.85)",
    hold: "rgba(214,137,16,0.85)", timeout: "rgba(82,96,109,0.85)" };

  drawMetreTicks() {
    const ctx = this.ctx, H = this.canvas.height;
    const halfW = this.canvas.width / 2 / this.pxPerM;
    const step = this.pxPerM > 30 ? 1 : 5;
    ctx.fillStyle = "#aab2bd"; ctx.font = "11px system-ui, sans-serif";
    for (let x = Math.ceil((this.center.x - halfW) / step) * step; x < this.center.x + halfW; x += step) {
      ctx.fillRect(this.sx(x), H - 8, 1, 8);
      if (x % (step * 5) === 0) ctx.fillText(`${x} m`, this.sx(x) + 3, H - 2);
    }
  }
}

// Speed over the last `windowS` seconds: commanded and measured.
class SpeedPlot {
  constructor(canvas, windowS = 30) {
    this.canvas = canvas; this.ctx = canvas.getContext("2d"); this.windowS = windowS; this.points = [];
  }

  add(t, v, cmd) {
    if (t === null || t === undefined) return;
    if (this.points.length && t < this.points[this.points.length - 1].t) this.points = [];  // sim reset
    this.points.push({ t, v, cmd });
    while (this.points.length && this.points[0].t < t - this.windowS) this.points.shift();
  }

  draw(vMax = 3) {
    const ctx = this.ctx, W = this.canvas.width, H = this.canvas.height, pad = 24;
    ctx.clearRect(0, 0, W, H);
    ctx.strokeStyle = "#d9dde3"; ctx.fillStyle = "#6b7280"; ctx.font = "11px system-ui, sans-serif";
    for (let v = 0; v <= vMax; v += 1) {
      const y = H - pad - (v / vMax) * (H - 2 * pad);
      ctx.beginPath(); ctx.moveTo(pad, y); ctx.lineTo(W - 4, y); ctx.stroke();
      ctx.fillText(`${v}`, 4, y + 4);
    }
    ctx.fillText("m/s", 4, 12);
    if (this.points.length < 2) return;
    const t1 = this.points[this.points.length - 1].t, t0 = t1 - this.windowS;
    const X = (t) => pad + ((t - t0) / this.windowS) * (W - pad - 4);
    const Y = (v) => H - pad - (Math.max(0, Math.min(vMax, Math.abs(v))) / vMax) * (H - 2 * pad);
    for (const [key, color] of [["cmd", "#f39c12"], ["v", "#2e86de"]]) {
      ctx.strokeStyle = color; ctx.lineWidth = 2; ctx.beginPath();
      this.points.forEach((p, i) => (i ? ctx.lineTo(X(p.t), Y(p[key])) : ctx.moveTo(X(p.t), Y(p[key]))));
      ctx.stroke();
    }
    ctx.fillStyle = "#2e86de"; ctx.fillText("measured", W - 130, 12);
    ctx.fillStyle = "#f39c12"; ctx.fillText("commanded", W - 70, 12);
  }
}

window.MapView = MapView;
window.SpeedPlot = SpeedPlot;
