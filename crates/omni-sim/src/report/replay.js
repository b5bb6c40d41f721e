// The replay of an omni-sim run: a top-down canvas view and time-series charts, linked by
// one clock. Everything it draws comes from the JSON embedded in the page (written by
// omni-sim's report.rs); it loads nothing. Frames: world x right, y up; body x forward,
// y left; angles counter-clockwise in radians; wheels numbered from 0 as in the log.
"use strict";
(function () {
  const $ = (id) => document.getElementById(id);
  const D = JSON.parse($("omni-data").textContent);
  const F = D.frames;
  const NF = F.t.length;
  const T0 = F.t[0];
  const T1 = F.t[NF - 1];
  const G = D.geometry;
  const NW = G.wheels.length;
  const PALETTE = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f"];
  const OTHER = ["#222222", "#9467bd", "#17becf", "#bcbd22"];
  const CURSOR = "#e6007e";
  const CHART = { left: 56, right: 12, top: 8, bottom: 20 };
  const FREQUENT_BITS = [32, 64]; // voltage saturated, traction limited: operating conditions
  const EVENTS = (D.events && D.events.list) || [];

  const state = {
    t: T0, playing: false, speed: 1, wall: null, raf: null,
    follow: false, zoom: 1, pan: [0, 0], wheelOn: new Array(NW).fill(true), drawn: null,
  };

  // ---------- helpers ----------
  const fin = (v) => typeof v === "number" && isFinite(v);
  const clamp = (v, a, b) => Math.min(b, Math.max(a, v));
  const wrap = (a) => Math.atan2(Math.sin(a), Math.cos(a));
  function fmt(v, digits) {
    if (v === null || v === undefined) return "n/a";
    if (typeof v === "boolean") return v ? "yes" : "no";
    if (typeof v !== "number") return String(v);
    if (!isFinite(v)) return "n/a";
    if (Number.isInteger(v)) return String(v);
    return String(Number(v.toPrecision(digits || 4)));
  }
  function el(tag, attrs, text) {
    const e = document.createElement(tag);
    for (const k in attrs || {}) e.setAttribute(k, attrs[k]);
    if (text !== undefined) e.textContent = text;
    return e;
  }
  // Index i and fraction a with F.t[i] <= t <= F.t[i + 1].
  function frameAt(t) {
    if (!(t > T0)) return [0, 0];
    if (t >= T1) return [NF - 1, 0];
    let lo = 0, hi = NF - 1;
    while (hi - lo > 1) {
      const m = (lo + hi) >> 1;
      if (F.t[m] <= t) lo = m; else hi = m;
    }
    return [lo, (t - F.t[lo]) / (F.t[hi] - F.t[lo])];
  }
  function lerp(col, i, a) {
    if (!col) return null;
    const v0 = col[i];
    if (a === 0 || i + 1 >= NF) return v0;
    const v1 = col[i + 1];
    if (!fin(v0)) return v1;
    if (!fin(v1)) return v0;
    return v0 + (v1 - v0) * a;
  }
  function lerpAngle(col, i, a) {
    if (!col) return null;
    const v0 = col[i];
    if (a === 0 || i + 1 >= NF || !fin(col[i + 1])) return v0;
    return v0 + wrap(col[i + 1] - v0) * a;
  }
  // The frame whose interval (previous frame, this frame] holds t (per-interval maxima).
  function intervalFrame(i, a) { return a > 0 && i + 1 < NF ? i + 1 : i; }
  function pose(t, px, py, ph) {
    const [i, a] = frameAt(t);
    return { x: lerp(F[px], i, a), y: lerp(F[py], i, a), heading: lerpAngle(F[ph], i, a) };
  }
  function shareColor(s) {
    if (!fin(s)) return "#999";
    if (s > 1.0001) return "#7f0000";
    const stops = [[0, [44, 160, 44]], [0.5, [44, 160, 44]], [0.8, [230, 184, 0]], [1, [214, 39, 40]]];
    for (let k = 1; k < stops.length; k++) {
      if (s <= stops[k][0]) {
        const [s0, c0] = stops[k - 1], [s1, c1] = stops[k];
        const f = (s - s0) / (s1 - s0 || 1);
        return "rgb(" + c0.map((c, j) => Math.round(c + (c1[j] - c) * f)).join(",") + ")";
      }
    }
    return "rgb(214,39,40)";
  }
  function niceTicks(lo, hi, count) {
    const span = hi - lo;
    if (!(span > 0)) return [lo];
    const raw = span / count;
    const mag = Math.pow(10, Math.floor(Math.log10(raw)));
    const step = [1, 2, 5, 10].map((m) => m * mag).find((s) => s >= raw) || 10 * mag;
    const out = [];
    for (let v = Math.ceil(lo / step) * step; v <= hi + 1e-9 * span; v += step) out.push(Math.abs(v) < step * 1e-9 ? 0 : v);
    return out;
  }
  function sizeCanvas(c, cssW, cssH) {
    const dpr = window.devicePixelRatio || 1;
    c.style.width = cssW + "px";
    c.style.height = cssH + "px";
    c.width = Math.max(1, Math.round(cssW * dpr));
    c.height = Math.max(1, Math.round(cssH * dpr));
    const ctx = c.getContext("2d");
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    return ctx;
  }
  function arrow(ctx, x0, y0, x1, y1, color, width, dash) {
    const dx = x1 - x0, dy = y1 - y0, len = Math.hypot(dx, dy);
    if (!(len > 1)) return;
    const head = Math.min(9, 0.45 * len), ux = dx / len, uy = dy / len;
    ctx.save();
    ctx.strokeStyle = color; ctx.fillStyle = color; ctx.lineWidth = width;
    ctx.setLineDash(dash || []);
    ctx.beginPath(); ctx.moveTo(x0, y0); ctx.lineTo(x1 - ux * head * 0.8, y1 - uy * head * 0.8); ctx.stroke();
    ctx.setLineDash([]);
    ctx.beginPath();
    ctx.moveTo(x1, y1);
    ctx.lineTo(x1 - ux * head - uy * head * 0.5, y1 - uy * head + ux * head * 0.5);
    ctx.lineTo(x1 - ux * head + uy * head * 0.5, y1 - uy * head - ux * head * 0.5);
    ctx.closePath(); ctx.fill();
    ctx.restore();
  }
  function haloText(ctx, text, x, y, color, align) {
    ctx.save();
    ctx.font = "11px system-ui, sans-serif";
    ctx.textAlign = align || "center"; ctx.textBaseline = "middle";
    ctx.lineWidth = 3; ctx.strokeStyle = "rgba(255,255,255,0.85)"; ctx.strokeText(text, x, y);
    ctx.fillStyle = color; ctx.fillText(text, x, y);
    ctx.restore();
  }

  // ---------- scheduled faults and status ----------
  const scheduled = EVENTS.filter((e) => e.kind === "scheduled");
  function activeScheduled(t, kind) {
    return scheduled.filter((e) => e.fault === kind && t >= e.t0 && (e.t1 === null || t < e.t1));
  }
  function bitName(bit) {
    const b = (D.fault_bits || []).find((f) => f.bit === bit);
    return b ? b.name : "bit " + bit;
  }

  // ---------- the top-down view ----------
  const view = $("view");
  let vctx = null, vw = 0, vh = 0;
  const bounds = (function () {
    let x0 = Infinity, x1 = -Infinity, y0 = Infinity, y1 = -Infinity;
    const add = (x, y) => { if (fin(x) && fin(y)) { x0 = Math.min(x0, x); x1 = Math.max(x1, x); y0 = Math.min(y0, y); y1 = Math.max(y1, y); } };
    for (let i = 0; i < NF; i++) add(F.x[i], F.y[i]);
    if (!isFinite(x0)) { x0 = -1; x1 = 1; y0 = -1; y1 = 1; }
    // The commanded and estimated paths count, but may not blow the view up (an open-loop
    // command can drift far): at most one run's extent beyond the true path.
    const ext = Math.max(1, x1 - x0, y1 - y0);
    const lim = [x0 - ext, x1 + ext, y0 - ext, y1 + ext];
    const addLimited = (x, y) => { if (fin(x) && fin(y)) add(clamp(x, lim[0], lim[1]), clamp(y, lim[2], lim[3])); };
    for (const [cx, cy] of [["ideal_x", "ideal_y"], ["est_x", "est_y"]]) {
      if (F[cx] && F[cy]) for (let i = 0; i < NF; i++) addLimited(F[cx][i], F[cy][i]);
    }
    for (const w of D.waypoints || []) addLimited(w.x, w.y);
    const pad = 2.2 * G.radius + 0.05;
    return [x0 - pad, x1 + pad, y0 - pad, y1 + pad];
  })();
  const maxLimit = (function () {
    let m = 0;
    for (const col of F.limit || []) if (col) for (const v of col) if (fin(v)) m = Math.max(m, v);
    if (m > 0) return m;
    for (const col of F.force || []) if (col) for (const v of col) if (fin(v)) m = Math.max(m, Math.abs(v));
    return m > 0 ? m : 1;
  })();
  const maxSpeed = (function () {
    let m = 0;
    if (F.vx && F.vy) for (let i = 0; i < NF; i++) if (fin(F.vx[i]) && fin(F.vy[i])) m = Math.max(m, Math.hypot(F.vx[i], F.vy[i]));
    return Math.max(m, 0.05);
  })();
  const FORCE_SCALE = (0.9 * G.radius) / maxLimit; // m of arrow per N: the largest limit is 0.9 R
  const SPEED_SCALE = (2.5 * G.radius) / maxSpeed; // m of arrow per m/s: the top speed is 2.5 R

  function transform() {
    const [bx0, bx1, by0, by1] = bounds;
    const fit = Math.min(vw / (bx1 - bx0), vh / (by1 - by0));
    const scale = fit * state.zoom;
    let cx = (bx0 + bx1) / 2 + state.pan[0], cy = (by0 + by1) / 2 + state.pan[1];
    if (state.follow && state.drawn && fin(state.drawn.x)) { cx = state.drawn.x; cy = state.drawn.y; }
    return { scale, cx, cy, px: (x) => vw / 2 + (x - cx) * scale, py: (y) => vh / 2 - (y - cy) * scale };
  }
  function body(p, bx, by) {
    const c = Math.cos(p.heading), s = Math.sin(p.heading);
    return [p.x + c * bx - s * by, p.y + s * bx + c * by];
  }
  function polyline(ctx, T, xs, ys, upto) {
    ctx.beginPath();
    let pen = false;
    const n = upto === undefined ? xs.length : upto;
    for (let i = 0; i < n; i++) {
      if (!fin(xs[i]) || !fin(ys[i])) { pen = false; continue; }
      const X = T.px(xs[i]), Y = T.py(ys[i]);
      if (pen) ctx.lineTo(X, Y); else { ctx.moveTo(X, Y); pen = true; }
    }
    ctx.stroke();
  }
  function drawGrid(ctx, T) {
    const w0 = T.cx - vw / 2 / T.scale, w1 = T.cx + vw / 2 / T.scale;
    const h0 = T.cy - vh / 2 / T.scale, h1 = T.cy + vh / 2 / T.scale;
    const ticksX = niceTicks(w0, w1, Math.max(2, vw / 80)), ticksY = niceTicks(h0, h1, Math.max(2, vh / 80));
    ctx.save();
    ctx.strokeStyle = "#eee"; ctx.lineWidth = 1;
    for (const x of ticksX) { ctx.beginPath(); ctx.moveTo(Math.round(T.px(x)) + 0.5, 0); ctx.lineTo(Math.round(T.px(x)) + 0.5, vh); ctx.stroke(); }
    for (const y of ticksY) { ctx.beginPath(); ctx.moveTo(0, Math.round(T.py(y)) + 0.5); ctx.lineTo(vw, Math.round(T.py(y)) + 0.5); ctx.stroke(); }
    ctx.fillStyle = "#999"; ctx.font = "10px system-ui, sans-serif";
    ctx.textAlign = "center"; ctx.textBaseline = "bottom";
    for (const x of ticksX) ctx.fillText(fmt(x, 3) + " m", T.px(x), vh - 2);
    ctx.textAlign = "left"; ctx.textBaseline = "middle";
    for (const y of ticksY) ctx.fillText(fmt(y, 3) + " m", 3, T.py(y));
    // World axes at the origin: x red, y green.
    const ox = T.px(0), oy = T.py(0), L = 0.1 * T.scale;
    arrow(ctx, ox, oy, ox + L, oy, "rgba(214,39,40,0.6)", 1.5);
    arrow(ctx, ox, oy, ox, oy - L, "rgba(44,160,44,0.6)", 1.5);
    ctx.restore();
  }
  function drawPatches(ctx, T) {
    ctx.save();
    for (const p of (D.floor && D.floor.patches) || []) {
      const x0 = clamp(T.px(p.x_min), -10, vw + 10), x1 = clamp(T.px(p.x_max), -10, vw + 10);
      const y0 = clamp(T.py(p.y_max), -10, vh + 10), y1 = clamp(T.py(p.y_min), -10, vh + 10);
      if (x1 <= x0 || y1 <= y0) continue;
      ctx.fillStyle = p.mu < D.floor.mu ? "rgba(70,130,180,0.16)" : "rgba(160,110,40,0.16)";
      ctx.strokeStyle = "rgba(70,130,180,0.6)";
      ctx.fillRect(x0, y0, x1 - x0, y1 - y0);
      ctx.strokeRect(x0 + 0.5, y0 + 0.5, x1 - x0 - 1, y1 - y0 - 1);
      haloText(ctx, "floor μ = " + fmt(p.mu, 3), clamp((x0 + x1) / 2, 40, vw - 40), clamp(y0 + 10, 10, vh - 10), "#2a5d8a");
    }
    ctx.restore();
  }
  function drawWaypoints(ctx, T) {
    ctx.save();
    (D.waypoints || []).forEach((w, k) => {
      const X = T.px(w.x), Y = T.py(w.y);
      ctx.strokeStyle = "#555"; ctx.lineWidth = 1.5;
      ctx.beginPath(); ctx.moveTo(X - 5, Y - 5); ctx.lineTo(X + 5, Y + 5); ctx.moveTo(X - 5, Y + 5); ctx.lineTo(X + 5, Y - 5); ctx.stroke();
      arrow(ctx, X, Y, X + 16 * Math.cos(w.heading), Y - 16 * Math.sin(w.heading), "#999", 1);
      haloText(ctx, "waypoint " + k, X + 8, Y + 10, "#555", "left");
    });
    ctx.restore();
  }
  function drawPaths(ctx, T, i) {
    ctx.save();
    ctx.lineJoin = "round";
    if (F.ideal_x && F.ideal_y) {
      ctx.strokeStyle = "#888"; ctx.lineWidth = 1.5; ctx.setLineDash([6, 4]);
      polyline(ctx, T, F.ideal_x, F.ideal_y);
    }
    if (F.est_x && F.est_y) {
      ctx.strokeStyle = "#9467bd"; ctx.lineWidth = 1.5; ctx.setLineDash([2, 3]);
      polyline(ctx, T, F.est_x, F.est_y, i + 1);
    }
    ctx.setLineDash([]);
    ctx.strokeStyle = "#c6dbef"; ctx.lineWidth = 1.5;
    polyline(ctx, T, F.x, F.y);
    ctx.strokeStyle = "#1f77b4"; ctx.lineWidth = 2.5;
    polyline(ctx, T, F.x, F.y, i + 1);
    if (Array.isArray(D.vision)) {
      ctx.fillStyle = "rgba(23,190,207,0.8)";
      for (const [t, x, y] of D.vision) {
        if (t > state.t) break;
        ctx.fillRect(T.px(x) - 1.5, T.py(y) - 1.5, 3, 3);
      }
    }
    ctx.restore();
  }
  function drawMarkers(ctx, T) {
    const marked = EVENTS.filter((e) => Array.isArray(e.at) && !(e.kind === "fault" && FREQUENT_BITS.includes(e.bit)));
    // Labels of the events nearest in time first; a label that would overlap one already
    // drawn is left out (its marker stays).
    marked.sort((p, q) => Math.abs(p.t0 - state.t) - Math.abs(q.t0 - state.t));
    const boxes = [];
    const label = (text, x, y, color) => {
      const w = 6 * text.length + 4, box = [x - 2, y - 7, x + w, y + 7];
      if (boxes.some((b) => box[0] < b[2] && b[0] < box[2] && box[1] < b[3] && b[1] < box[3])) return;
      boxes.push(box);
      haloText(ctx, text, x, y, color, "left");
    };
    const wheelText = (w) => (w !== null && w !== undefined ? " wheel " + w : "");
    ctx.save();
    for (const e of marked) {
      const X = T.px(e.at[0]), Y = T.py(e.at[1]);
      ctx.globalAlpha = e.t0 <= state.t ? 1 : 0.3;
      if (e.kind === "slip") {
        ctx.fillStyle = "#ff7f0e";
        ctx.beginPath(); ctx.moveTo(X, Y - 7); ctx.lineTo(X + 6, Y + 4); ctx.lineTo(X - 6, Y + 4); ctx.closePath(); ctx.fill();
        label("slip" + (e.wheels && e.wheels.length ? wheelText(e.wheels.join(",")) : ""), X + 8, Y - 8, "#b35900");
      } else if (e.kind === "detection") {
        ctx.strokeStyle = "#d62728"; ctx.lineWidth = 2;
        ctx.beginPath(); ctx.arc(X, Y, 6, 0, 2 * Math.PI); ctx.stroke();
        label("detected" + wheelText(e.wheel), X + 8, Y + 9, "#d62728");
      } else if (e.kind === "fault") {
        ctx.fillStyle = "#333";
        ctx.beginPath(); ctx.moveTo(X, Y - 6); ctx.lineTo(X + 6, Y); ctx.lineTo(X, Y + 6); ctx.lineTo(X - 6, Y); ctx.closePath(); ctx.fill();
        label(e.name, X + 8, Y, "#333");
      } else if (e.kind === "scheduled") {
        ctx.strokeStyle = "#000"; ctx.lineWidth = 2.5;
        ctx.beginPath(); ctx.moveTo(X - 6, Y - 6); ctx.lineTo(X + 6, Y + 6); ctx.moveTo(X - 6, Y + 6); ctx.lineTo(X + 6, Y - 6); ctx.stroke();
        label(String(e.fault).replace(/_/g, " ") + wheelText(e.wheel), X + 9, Y - 9, "#000");
      }
    }
    // The frequent controller flags: small dots where they began.
    ctx.globalAlpha = 0.7;
    for (const e of EVENTS) {
      if (e.kind !== "fault" || !FREQUENT_BITS.includes(e.bit) || !Array.isArray(e.at) || e.t0 > state.t) continue;
      ctx.fillStyle = e.bit === 64 ? "#8c564b" : "#bcbd22";
      ctx.fillRect(T.px(e.at[0]) - 1.5, T.py(e.at[1]) - 1.5, 3, 3);
    }
    ctx.restore();
  }
  function footprint(w) {
    const c = Math.cos(w.drive), s = Math.sin(w.drive), l = G.wheel_radius, h = 0.4 * G.wheel_radius;
    return [[l, h], [-l, h], [-l, -h], [l, -h]].map(([a, b]) => [w.x + a * c - b * s, w.y + a * s + b * c]);
  }
  function drawRobot(ctx, T, p, ghost) {
    const P = (bx, by) => { const [x, y] = body(p, bx, by); return [T.px(x), T.py(y)]; };
    ctx.save();
    ctx.lineWidth = ghost ? 1.2 : 1.5;
    ctx.strokeStyle = ghost ? "#9467bd" : "#333";
    ctx.fillStyle = ghost ? "rgba(0,0,0,0)" : "rgba(190,190,190,0.55)";
    if (ghost) ctx.setLineDash([4, 3]);
    ctx.beginPath();
    if (G.outline.kind === "circle") {
      const [X, Y] = P(0, 0);
      ctx.arc(X, Y, G.outline.radius * T.scale, 0, 2 * Math.PI);
    } else {
      G.outline.points.forEach(([bx, by], k) => { const [X, Y] = P(bx, by); if (k) ctx.lineTo(X, Y); else ctx.moveTo(X, Y); });
      ctx.closePath();
    }
    ctx.fill(); ctx.stroke();
    // The front: a bar from half the radius to the rim along body x.
    const [fx0, fy0] = P(0.45 * G.radius, 0), [fx1, fy1] = P(G.radius, 0);
    ctx.lineWidth = ghost ? 1.2 : 3; ctx.beginPath(); ctx.moveTo(fx0, fy0); ctx.lineTo(fx1, fy1); ctx.stroke();
    ctx.restore();
  }
  function drawWheels(ctx, T, p, fi) {
    const slipThr = D.slip_truth_speed;
    const failed = activeScheduled(state.t, "motor_failure").map((e) => e.wheel);
    const lifted = activeScheduled(state.t, "lifted_wheel").map((e) => e.wheel);
    const named = F.slip_flag && F.slip_wheel && F.slip_flag[fi] > 0.5 ? F.slip_wheel[fi] : -1;
    const P = (bx, by) => { const [x, y] = body(p, bx, by); return [T.px(x), T.py(y)]; };
    G.wheels.forEach((w, k) => {
      const corners = footprint(w).map(([a, b]) => P(a, b));
      const slipping = F.slip && F.slip[k] && fin(F.slip[k][fi]) && F.slip[k][fi] > slipThr;
      ctx.save();
      ctx.beginPath();
      corners.forEach(([X, Y], j) => (j ? ctx.lineTo(X, Y) : ctx.moveTo(X, Y)));
      ctx.closePath();
      if (lifted.includes(k)) { ctx.setLineDash([3, 2]); ctx.fillStyle = "rgba(0,0,0,0)"; } else ctx.fillStyle = failed.includes(k) ? "#c8c8c8" : "#444";
      ctx.fill();
      ctx.lineWidth = slipping ? 3 : 1;
      ctx.strokeStyle = slipping ? "#ff7f0e" : "#222";
      ctx.stroke();
      ctx.setLineDash([]);
      // Stripes along the direction the rollers let the wheel slide (drive + roller + 90 deg).
      const a = w.drive + w.roller + Math.PI / 2, c = Math.cos(a), s = Math.sin(a), dc = Math.cos(w.drive), ds = Math.sin(w.drive);
      ctx.strokeStyle = failed.includes(k) ? "#888" : "#bbb"; ctx.lineWidth = 1;
      for (const f of [-0.55, 0, 0.55]) {
        const mx = w.x + f * G.wheel_radius * dc, my = w.y + f * G.wheel_radius * ds, h = 0.3 * G.wheel_radius;
        const [X0, Y0] = P(mx - h * c, my - h * s), [X1, Y1] = P(mx + h * c, my + h * s);
        ctx.beginPath(); ctx.moveTo(X0, Y0); ctx.lineTo(X1, Y1); ctx.stroke();
      }
      if (failed.includes(k)) {
        ctx.strokeStyle = "#d62728"; ctx.lineWidth = 2;
        ctx.beginPath(); ctx.moveTo(corners[0][0], corners[0][1]); ctx.lineTo(corners[2][0], corners[2][1]);
        ctx.moveTo(corners[1][0], corners[1][1]); ctx.lineTo(corners[3][0], corners[3][1]); ctx.stroke();
      }
      // Label outside the wheel, upright.
      const r = Math.hypot(w.x, w.y) || 1;
      const off = G.wheel_radius + 12 / T.scale;
      const [LX, LY] = P(w.x + (w.x / r) * off, w.y + (w.y / r) * off);
      haloText(ctx, String(k) + (named === k ? "!" : ""), LX, LY, named === k ? "#d62728" : "#000");
      ctx.restore();
    });
  }
  function drawForces(ctx, T, p, i, a, fi) {
    if (!F.force) return;
    G.wheels.forEach((w, k) => {
      const f = lerp(F.force[k], i, a);
      if (!fin(f)) return;
      const share = F.share && F.share[k] ? F.share[k][fi] : null;
      const L = f * FORCE_SCALE;
      const [x0, y0] = body(p, w.x, w.y);
      const [x1, y1] = body(p, w.x + L * Math.cos(w.drive), w.y + L * Math.sin(w.drive));
      arrow(ctx, T.px(x0), T.py(y0), T.px(x1), T.py(y1), shareColor(share), 3);
    });
  }
  function drawVelocity(ctx, T, p, i, a) {
    const c = Math.cos(p.heading), s = Math.sin(p.heading);
    const X = T.px(p.x), Y = T.py(p.y);
    if (F.cmd_vx && F.cmd_vy) {
      const vx = lerp(F.cmd_vx, i, a), vy = lerp(F.cmd_vy, i, a);
      if (fin(vx) && fin(vy)) arrow(ctx, X, Y, T.px(p.x + (c * vx - s * vy) * SPEED_SCALE), T.py(p.y + (s * vx + c * vy) * SPEED_SCALE), "#777", 1.5, [4, 3]);
    }
    if (F.vx && F.vy) {
      const vx = lerp(F.vx, i, a), vy = lerp(F.vy, i, a);
      if (fin(vx) && fin(vy)) arrow(ctx, X, Y, T.px(p.x + (c * vx - s * vy) * SPEED_SCALE), T.py(p.y + (s * vx + c * vy) * SPEED_SCALE), "#1f77b4", 2.5);
    }
  }
  function drawView() {
    if (!vctx) return;
    const [i, a] = frameAt(state.t);
    const fi = intervalFrame(i, a);
    const p = pose(state.t, "x", "y", "heading");
    state.drawn = { t: state.t, x: p.x, y: p.y, heading: p.heading };
    const T = transform();
    const ctx = vctx;
    ctx.clearRect(0, 0, vw, vh);
    ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, vw, vh);
    drawGrid(ctx, T);
    drawPatches(ctx, T);
    drawWaypoints(ctx, T);
    drawPaths(ctx, T, i);
    drawMarkers(ctx, T);
    if (F.est_x && F.est_y && F.est_heading) {
      const e = pose(state.t, "est_x", "est_y", "est_heading");
      if (fin(e.x) && fin(e.y) && fin(e.heading)) drawRobot(ctx, T, e, true);
    }
    if (fin(p.x) && fin(p.y) && fin(p.heading)) {
      drawRobot(ctx, T, p, false);
      drawWheels(ctx, T, p, fi);
      drawForces(ctx, T, p, i, a, fi);
      drawVelocity(ctx, T, p, i, a);
    }
    ctx.fillStyle = "rgba(255,255,255,0.85)"; ctx.fillRect(0, 0, 84, 20);
    haloText(ctx, "t = " + state.t.toFixed(3) + " s", 6, 10, "#000", "left");
  }

  // ---------- the event timeline ----------
  const timeline = $("timeline");
  let tctx = null, tw = 0;
  const rows = [];
  (function () {
    const slip = EVENTS.filter((e) => e.kind === "slip");
    const det = EVENTS.filter((e) => e.kind === "detection");
    if (slip.length || F.slip) rows.push({ label: "slipping", color: "#ff7f0e", spans: slip.map((e) => [e.t0, e.t1]) });
    if (det.length || F.slip_flag) rows.push({ label: "detected", color: "#d62728", spans: det.map((e) => [e.t0, e.t0]) });
    const bits = [...new Set(EVENTS.filter((e) => e.kind === "fault").map((e) => e.bit))].sort((x, y) => x - y);
    for (const b of bits) {
      rows.push({ label: bitName(b), color: b === 64 ? "#8c564b" : b === 32 ? "#bcbd22" : "#333",
        spans: EVENTS.filter((e) => e.kind === "fault" && e.bit === b).map((e) => [e.t0, e.t1]) });
    }
    for (const e of scheduled) {
      rows.push({ label: String(e.fault).replace(/_/g, " ") + (e.wheel !== null && e.wheel !== undefined ? " " + e.wheel : ""), color: "#000",
        spans: [[e.t0, e.t1 === null ? T1 : e.t1]] });
    }
  })();
  const ROW_H = 11, TL = 112; // row height and label width of the timeline, px
  const tx = (t) => TL + ((t - T0) / (T1 - T0 || 1)) * (tw - TL - CHART.right);
  const xt = (x) => T0 + ((x - TL) / Math.max(1, tw - TL - CHART.right)) * (T1 - T0);
  function drawTimeline() {
    if (!tctx) return;
    const ctx = tctx, h = rows.length * ROW_H + 4;
    ctx.clearRect(0, 0, tw, h);
    ctx.font = "10px system-ui, sans-serif"; ctx.textBaseline = "middle"; ctx.textAlign = "right";
    rows.forEach((r, k) => {
      const y = 2 + k * ROW_H;
      ctx.fillStyle = "#f4f4f4"; ctx.fillRect(TL, y, tw - TL - CHART.right, ROW_H - 2);
      ctx.fillStyle = "#555"; ctx.fillText(r.label.length > 21 ? r.label.slice(0, 20) + "…" : r.label, TL - 4, y + ROW_H / 2);
      ctx.fillStyle = r.color;
      for (const [a, b] of r.spans) {
        if (!fin(a)) continue;
        const x0 = tx(a), x1 = tx(fin(b) ? b : a);
        ctx.fillRect(x0, y, Math.max(1.5, x1 - x0), ROW_H - 2);
      }
    });
    const X = Math.round(tx(state.t)) + 0.5;
    ctx.strokeStyle = CURSOR; ctx.lineWidth = 2;
    ctx.beginPath(); ctx.moveTo(X, 0); ctx.lineTo(X, h); ctx.stroke();
  }

  // ---------- time-series charts ----------
  const BT = D.bins.t;
  const charts = [];
  function binAt(t) {
    let lo = 0, hi = BT.length - 1;
    if (t <= BT[0]) return 0;
    if (t >= BT[hi]) return hi;
    while (hi - lo > 1) { const m = (lo + hi) >> 1; if (BT[m] <= t) lo = m; else hi = m; }
    return t - BT[lo] < BT[hi] - t ? lo : hi;
  }
  function seriesColor(s, k) { return s.wheel !== null && s.wheel !== undefined ? PALETTE[s.wheel % PALETTE.length] : OTHER[k % OTHER.length]; }
  function visible(s) { return !s.hidden && (s.wheel === null || s.wheel === undefined || state.wheelOn[s.wheel]); }
  function makeChart(panel) {
    const box = el("div", { class: "chart", "data-panel": panel.id });
    const h3 = el("h3", {}, panel.title + " ");
    h3.appendChild(el("span", { class: "unit" }, "(" + panel.unit + ")"));
    box.appendChild(h3);
    const legend = el("div", { class: "legend" });
    box.appendChild(legend);
    const canvas = el("canvas", { class: "chart" });
    box.appendChild(canvas);
    $("charts").appendChild(box);
    const chart = { panel, canvas, ctx: null, cache: null, w: 0, h: 150, y0: 0, y1: 1, cursorT: null, items: [], lastBin: -1 };
    let other = 0;
    panel.series.forEach((s) => {
      s.color = seriesColor(s, s.wheel === null || s.wheel === undefined ? other++ : 0);
      const item = el("span", { class: "series" + (s.hidden ? " off" : "") });
      const sw = el("span", { class: "swatch" });
      sw.style.borderTopColor = s.color;
      sw.style.borderTopStyle = s.style === "dash" ? "dashed" : s.style === "dot" ? "dotted" : "solid";
      item.appendChild(sw);
      item.appendChild(document.createTextNode(s.label));
      const val = el("span", { class: "val" });
      item.appendChild(val);
      item.addEventListener("click", () => { s.hidden = !s.hidden; item.classList.toggle("off", s.hidden); rebuild(chart); render(); });
      legend.appendChild(item);
      chart.items.push({ s, val, item });
    });
    for (const l of panel.lines) {
      const item = el("span", { class: "series" });
      const sw = el("span", { class: "swatch" }); sw.style.borderTopColor = "#999"; sw.style.borderTopStyle = "dashed";
      item.appendChild(sw); item.appendChild(document.createTextNode(l.label + " " + fmt(l.value) + " " + panel.unit));
      legend.appendChild(item);
    }
    for (const b of panel.bands) {
      const item = el("span", { class: "series" });
      const sw = el("span", { class: "swatch" }); sw.style.borderTop = "8px solid " + b.color; sw.style.opacity = "0.35";
      item.appendChild(sw); item.appendChild(document.createTextNode(b.label + " (" + b.spans.length + ")"));
      legend.appendChild(item);
    }
    let dragging = false;
    const seekAt = (ev) => { const r = canvas.getBoundingClientRect(); seek(chartT(chart, ev.clientX - r.left)); };
    canvas.addEventListener("pointerdown", (ev) => { dragging = true; canvas.setPointerCapture(ev.pointerId); seekAt(ev); });
    canvas.addEventListener("pointermove", (ev) => { if (dragging) seekAt(ev); });
    canvas.addEventListener("pointerup", () => { dragging = false; });
    charts.push(chart);
    return chart;
  }
  const chartX = (c, t) => CHART.left + ((t - T0) / (T1 - T0 || 1)) * (c.w - CHART.left - CHART.right);
  const chartT = (c, x) => clamp(T0 + ((x - CHART.left) / Math.max(1, c.w - CHART.left - CHART.right)) * (T1 - T0), T0, T1);
  function yRange(c) {
    let lo = Infinity, hi = -Infinity;
    const take = (v, m) => { if (fin(v)) { lo = Math.min(lo, v, m ? -v : v); hi = Math.max(hi, v, m ? -v : v); } };
    for (const s of c.panel.series) {
      if (!visible(s)) continue;
      for (const v of s.lo || s.v) take(v, s.mirror);
      for (const v of s.hi || s.v) take(v, s.mirror);
    }
    for (const l of c.panel.lines) if (fin(l.value) && isFinite(lo)) { take(l.value, l.mirror); }
    if (!isFinite(lo)) { lo = 0; hi = 1; }
    if (hi - lo < 1e-9) { lo -= 1; hi += 1; }
    const pad = 0.06 * (hi - lo);
    return [lo - pad, hi + pad];
  }
  function rebuild(c) {
    const cssW = Math.max(200, Math.floor(c.canvas.parentElement.clientWidth));
    c.w = cssW;
    c.ctx = sizeCanvas(c.canvas, cssW, c.h);
    c.cache = document.createElement("canvas");
    c.cache.width = c.canvas.width; c.cache.height = c.canvas.height;
    const dpr = c.canvas.width / cssW;
    const ctx = c.cache.getContext("2d");
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    [c.y0, c.y1] = yRange(c);
    const X = (t) => chartX(c, t);
    const Y = (v) => CHART.top + (1 - (v - c.y0) / (c.y1 - c.y0)) * (c.h - CHART.top - CHART.bottom);
    const right = c.w - CHART.right, bottom = c.h - CHART.bottom;
    ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, c.w, c.h);
    for (const b of c.panel.bands) {
      ctx.fillStyle = b.color; ctx.globalAlpha = 0.18;
      for (const [a, e] of b.spans) ctx.fillRect(X(a), CHART.top, Math.max(1, X(e) - X(a)), bottom - CHART.top);
      ctx.globalAlpha = 1;
    }
    ctx.strokeStyle = "#eee"; ctx.lineWidth = 1;
    ctx.font = "10px system-ui, sans-serif"; ctx.fillStyle = "#777";
    ctx.textAlign = "right"; ctx.textBaseline = "middle";
    for (const v of niceTicks(c.y0, c.y1, 4)) {
      const y = Math.round(Y(v)) + 0.5;
      ctx.beginPath(); ctx.moveTo(CHART.left, y); ctx.lineTo(right, y); ctx.stroke();
      ctx.fillText(fmt(v, 3), CHART.left - 4, y);
    }
    ctx.textAlign = "center"; ctx.textBaseline = "top";
    for (const t of niceTicks(T0, T1, Math.max(2, c.w / 90))) {
      const x = Math.round(X(t)) + 0.5;
      ctx.beginPath(); ctx.moveTo(x, CHART.top); ctx.lineTo(x, bottom); ctx.stroke();
      ctx.fillText(fmt(t, 3) + " s", x, bottom + 3);
    }
    ctx.strokeStyle = "#bbb"; ctx.strokeRect(CHART.left + 0.5, CHART.top + 0.5, right - CHART.left - 1, bottom - CHART.top - 1);
    ctx.save();
    ctx.beginPath(); ctx.rect(CHART.left, CHART.top, right - CHART.left, bottom - CHART.top); ctx.clip();
    for (const l of c.panel.lines) {
      if (!fin(l.value)) continue;
      ctx.strokeStyle = "#999"; ctx.setLineDash([5, 4]); ctx.lineWidth = 1;
      for (const v of l.mirror ? [l.value, -l.value] : [l.value]) {
        ctx.beginPath(); ctx.moveTo(CHART.left, Y(v)); ctx.lineTo(right, Y(v)); ctx.stroke();
      }
    }
    for (const s of c.panel.series) {
      if (!visible(s)) continue;
      const lo = s.lo || s.v, hi = s.hi || s.v;
      ctx.strokeStyle = s.color;
      ctx.lineWidth = s.style === "thin" ? 1 : 1.5;
      ctx.globalAlpha = s.style === "thin" ? 0.7 : 1;
      ctx.setLineDash(s.style === "dash" ? [6, 3] : s.style === "dot" ? [2, 2] : []);
      for (const sign of s.mirror ? [1, -1] : [1]) {
        // Each bin: a vertical stroke from its minimum to its maximum, joined in time, so
        // a spike of one row survives any decimation.
        ctx.beginPath();
        let pen = false;
        for (let k = 0; k < BT.length; k++) {
          const a = lo[k], b = hi[k];
          if (!fin(a) || !fin(b)) { pen = false; continue; }
          const x = X(BT[k]);
          if (pen) ctx.lineTo(x, Y(sign * a)); else { ctx.moveTo(x, Y(sign * a)); pen = true; }
          if (b !== a) ctx.lineTo(x, Y(sign * b));
        }
        ctx.stroke();
      }
      ctx.globalAlpha = 1;
    }
    ctx.restore();
    c.lastBin = -1;
  }
  function drawChart(c) {
    if (!c.ctx) return;
    const ctx = c.ctx;
    ctx.save();
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.drawImage(c.cache, 0, 0);
    ctx.restore();
    const X = Math.round(chartX(c, state.t)) + 0.5;
    ctx.strokeStyle = CURSOR; ctx.lineWidth = 2; ctx.setLineDash([]);
    ctx.beginPath(); ctx.moveTo(X, CHART.top); ctx.lineTo(X, c.h - CHART.bottom); ctx.stroke();
    c.cursorT = state.t;
    const k = binAt(state.t);
    if (k !== c.lastBin) {
      c.lastBin = k;
      for (const it of c.items) {
        const lo = (it.s.lo || it.s.v)[k], hi = (it.s.hi || it.s.v)[k];
        it.val.textContent = !fin(lo) ? "" : lo === hi ? fmt(lo, 3) : fmt(lo, 3) + "…" + fmt(hi, 3);
      }
    }
  }

  // ---------- status line ----------
  function drawStatus() {
    const [i, a] = frameAt(state.t);
    const fi = intervalFrame(i, a);
    const parts = [];
    if (F.vx && F.vy) {
      const v = Math.hypot(lerp(F.vx, i, a), lerp(F.vy, i, a));
      parts.push(["speed " + fmt(v, 3) + " m/s" + (F.omega ? ", turn rate " + fmt(lerp(F.omega, i, a), 3) + " rad/s" : ""), false]);
    }
    if (state.drawn && fin(state.drawn.heading)) parts.push(["heading " + fmt((wrap(state.drawn.heading) * 180) / Math.PI, 4) + "°", false]);
    for (const e of scheduled) {
      if (state.t >= e.t0 && (e.t1 === null || state.t < e.t1)) {
        parts.push([String(e.fault).replace(/_/g, " ") + (e.wheel !== null && e.wheel !== undefined ? " on wheel " + e.wheel : "") + " since " + fmt(e.t0) + " s", true]);
      }
    }
    if (F.faults && fin(F.faults[fi]) && F.faults[fi] > 0) {
      const names = (D.fault_bits || []).filter((b) => (F.faults[fi] & b.bit) !== 0).map((b) => b.name);
      parts.push(["controller: " + names.join(", "), true]);
    }
    if (F.slip) {
      const s = [];
      for (let k = 0; k < NW; k++) if (F.slip[k] && fin(F.slip[k][fi]) && F.slip[k][fi] > D.slip_truth_speed) s.push("wheel " + k + " (" + fmt(F.slip[k][fi], 2) + " m/s)");
      if (s.length) parts.push(["slipping: " + s.join(", "), true]);
    }
    if (F.slip_flag && F.slip_flag[fi] > 0.5) {
      const w = F.slip_wheel ? F.slip_wheel[fi] : -1;
      parts.push(["slip detected" + (w >= 0 ? ", wheel " + w : ""), true]);
    }
    if (F.omnidirectional && F.omnidirectional[fi] === 0) parts.push(["no longer omnidirectional", true]);
    const st = $("status");
    st.textContent = "";
    parts.forEach(([text, bad], k) => {
      if (k) st.appendChild(document.createTextNode(" · "));
      st.appendChild(el("span", bad ? { class: "bad" } : {}, text));
    });
  }

  // ---------- the clock ----------
  const scrubber = $("scrubber");
  function render() {
    drawView();
    drawTimeline();
    for (const c of charts) drawChart(c);
    drawStatus();
    scrubber.value = String(state.t);
    $("clock").textContent = state.t.toFixed(3) + " s";
  }
  function seek(t) {
    state.t = clamp(Number(t), T0, T1);
    state.wall = null;
    render();
  }
  function frameLoop(now) {
    state.raf = null;
    if (!state.playing) return;
    if (state.wall !== null) state.t = Math.min(T1, state.t + ((now - state.wall) / 1000) * state.speed);
    state.wall = now;
    render();
    if (state.t >= T1) { pause(); return; }
    state.raf = requestAnimationFrame(frameLoop);
  }
  function play() {
    if (state.t >= T1) state.t = T0;
    state.playing = true;
    state.wall = null;
    $("play").textContent = "Pause";
    if (state.raf === null) state.raf = requestAnimationFrame(frameLoop);
  }
  function pause() {
    state.playing = false;
    state.wall = null;
    $("play").textContent = "Play";
    render();
  }
  function setSpeed(s) {
    const v = Number(s);
    if (fin(v) && v > 0) { state.speed = v; $("speed").value = String(v); }
  }

  // ---------- layout and input ----------
  function layout() {
    const w = Math.floor($("view-wrap").clientWidth);
    vw = w; vh = Math.round(clamp(w * 0.8, 320, Math.max(320, window.innerHeight - 220)));
    $("view-wrap").style.height = vh + 2 + "px";
    vctx = sizeCanvas(view, vw, vh);
    tw = Math.floor(timeline.parentElement.clientWidth);
    tctx = sizeCanvas(timeline, tw, rows.length * ROW_H + 4);
    for (const c of charts) rebuild(c);
    render();
  }
  function setup() {
    document.title = "omni-sim replay: " + D.name;
    $("title").textContent = "Replay: " + D.name;
    $("subtitle").textContent = NW + " wheels (numbered 0 to " + (NW - 1) + " as in the log), " + fmt(T1 - T0, 4) + " s simulated, " +
      D.rows + " log rows; replay at " + NF + " frames, charts at " + BT.length + " bins of " + D.bins.rows_per_bin +
      " rows (each bin's minimum and maximum).";
    const table = $("summary");
    for (const k of Object.keys(D.summary || {})) {
      const tr = el("tr");
      tr.appendChild(el("td", {}, k.replace(/_/g, " ")));
      tr.appendChild(el("td", {}, fmt(D.summary[k], 5)));
      table.appendChild(tr);
    }
    $("scenario-title").textContent = "Scenario (" + D.scenario_format + ")";
    $("scenario").textContent = D.scenario_text;
    const legend = $("legend");
    const key = (html) => { const s = el("span", { class: "key" }); html(s); legend.appendChild(s); };
    const swatch = (s, color, style, label) => { const sw = el("span", { class: "swatch" }); sw.style.borderTopColor = color; sw.style.borderTopStyle = style; s.appendChild(sw); s.appendChild(document.createTextNode(label)); };
    key((s) => swatch(s, "#1f77b4", "solid", "true path"));
    key((s) => swatch(s, "#888", "dashed", "commanded path"));
    if (F.est_x) key((s) => swatch(s, "#9467bd", "dotted", "estimated path and pose"));
    if (Array.isArray(D.vision)) key((s) => swatch(s, "#17becf", "dotted", "vision fixes"));
    key((s) => swatch(s, "#1f77b4", "solid", "velocity, an arrow of 10 cm is " + fmt(0.1 / SPEED_SCALE, 3) + " m/s (dashed grey: commanded)"));
    key((s) => { s.appendChild(document.createTextNode("wheel force, an arrow of 10 cm is " + fmt(0.1 / FORCE_SCALE, 3) + " N, coloured by its share of the traction limit: 0")); s.appendChild(el("span", { class: "ramp" })); s.appendChild(document.createTextNode("1, dark red above")); });
    key((s) => s.appendChild(document.createTextNode("wheel outline orange: slipping; grey with a red cross: motor failed; dashed: lifted; \"!\": named by the slip monitor; stripes: the rollers' free direction")));
    key((s) => s.appendChild(document.createTextNode("markers: ▲ slip, ○ detected, ◆ controller fault, ✕ scheduled fault (faded until they happen)")));
    const filter = $("wheel-filter");
    filter.appendChild(document.createTextNode("wheels in the charts: "));
    for (let k = 0; k < NW; k++) {
      const lab = el("label");
      const cb = el("input", { type: "checkbox" });
      cb.checked = true;
      cb.addEventListener("change", () => { state.wheelOn[k] = cb.checked; for (const c of charts) rebuild(c); render(); });
      lab.appendChild(cb);
      const sw = el("span", { class: "swatch" }); sw.style.borderTopColor = PALETTE[k % PALETTE.length];
      lab.appendChild(sw);
      lab.appendChild(document.createTextNode(String(k)));
      filter.appendChild(lab);
    }
    for (const p of D.panels) makeChart(p);
    scrubber.min = String(T0); scrubber.max = String(T1);
    scrubber.step = "0.001";
    scrubber.addEventListener("input", () => seek(parseFloat(scrubber.value)));
    $("play").addEventListener("click", () => (state.playing ? pause() : play()));
    $("speed").addEventListener("change", () => setSpeed($("speed").value));
    $("follow").addEventListener("change", () => { state.follow = $("follow").checked; if (state.follow) state.zoom = Math.max(state.zoom, 3); render(); });
    $("fit").addEventListener("click", () => { state.zoom = 1; state.pan = [0, 0]; state.follow = false; $("follow").checked = false; render(); });
    view.addEventListener("dblclick", () => $("fit").click());
    view.addEventListener("wheel", (ev) => {
      ev.preventDefault();
      const T = transform(), r = view.getBoundingClientRect();
      const wx = T.cx + (ev.clientX - r.left - vw / 2) / T.scale, wy = T.cy - (ev.clientY - r.top - vh / 2) / T.scale;
      const f = Math.exp(-ev.deltaY * 0.0015);
      state.zoom = clamp(state.zoom * f, 0.3, 60);
      if (!state.follow) {
        const T2 = transform();
        state.pan[0] += wx - (T2.cx + (ev.clientX - r.left - vw / 2) / T2.scale);
        state.pan[1] += wy - (T2.cy - (ev.clientY - r.top - vh / 2) / T2.scale);
      }
      render();
    }, { passive: false });
    let drag = null;
    view.addEventListener("pointerdown", (ev) => { drag = [ev.clientX, ev.clientY]; view.setPointerCapture(ev.pointerId); });
    view.addEventListener("pointermove", (ev) => {
      if (!drag || state.follow) return;
      const T = transform();
      state.pan[0] -= (ev.clientX - drag[0]) / T.scale; state.pan[1] += (ev.clientY - drag[1]) / T.scale;
      drag = [ev.clientX, ev.clientY];
      render();
    });
    view.addEventListener("pointerup", () => { drag = null; });
    let tdrag = false;
    const tseek = (ev) => { const r = timeline.getBoundingClientRect(); seek(xt(ev.clientX - r.left)); };
    timeline.addEventListener("pointerdown", (ev) => { tdrag = true; timeline.setPointerCapture(ev.pointerId); tseek(ev); });
    timeline.addEventListener("pointermove", (ev) => { if (tdrag) tseek(ev); });
    timeline.addEventListener("pointerup", () => { tdrag = false; });
    document.addEventListener("keydown", (ev) => {
      const tag = ev.target && ev.target.tagName;
      if (tag === "SELECT" || tag === "TEXTAREA") return;
      // Space on a button or a checkbox is theirs (a click), not play/pause.
      if (ev.key === " " && (tag === "BUTTON" || (tag === "INPUT" && ev.target.type !== "range"))) return;
      const step = ev.shiftKey ? 1 : NF > 1 ? (T1 - T0) / (NF - 1) : 0.01;
      if (ev.key === " ") { ev.preventDefault(); state.playing ? pause() : play(); }
      else if (ev.key === "ArrowRight") { ev.preventDefault(); seek(state.t + step); }
      else if (ev.key === "ArrowLeft") { ev.preventDefault(); seek(state.t - step); }
      else if (ev.key === "Home") { ev.preventDefault(); seek(T0); }
      else if (ev.key === "End") { ev.preventDefault(); seek(T1); }
    });
    window.addEventListener("resize", layout);
    layout();
  }

  try {
    setup();
  } catch (e) {
    const p = el("p", { id: "error" }, "The replay failed: " + e);
    document.body.insertBefore(p, document.body.firstChild);
    throw e;
  }

  // A small hook for tests and for driving the page from the console.
  window.omniReplay = {
    play, pause, seek, setSpeed,
    time: () => state.t,
    playing: () => state.playing,
    range: () => [T0, T1],
    frames: () => NF,
    wheels: () => NW,
    // The pose (m, m, rad) the view drew last, interpolated between frames.
    robotPose: () => (state.drawn ? Object.assign({}, state.drawn) : null),
    // The time at which each chart drew its cursor last.
    cursorTimes: () => charts.map((c) => c.cursorT),
    chartCount: () => charts.length,
    // A chart's plot area in page coordinates (CSS px) and the time span it shows.
    chartArea: (i) => {
      const c = charts[i], r = c.canvas.getBoundingClientRect();
      return { id: c.panel.id, left: r.left + CHART.left, right: r.left + c.w - CHART.right,
        top: r.top + CHART.top, bottom: r.top + c.h - CHART.bottom, t0: T0, t1: T1,
        // The same, relative to the canvas.
        plotLeft: CHART.left, plotRight: c.w - CHART.right, width: c.w, height: c.h };
    },
    cursorColor: CURSOR,
  };
  document.documentElement.setAttribute("data-omni-ready", "1");
})();
