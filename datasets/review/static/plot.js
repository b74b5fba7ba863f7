// The traces, the class shading, the event lines and handles, on one canvas.
// Plain canvas: a trial is a few thousand samples per trace, and the handles, the class
// shading and the camera scrub are most of the code whatever draws the lines.
"use strict";

const LANE = { top: 22, height: 44 };     // event handles and the class strip, over the traces
const MARGIN = { left: 84, right: 18, bottom: 34, gap: 10 };
// the classes behind the traces in the colours of `rig label plot`, a little lighter so that
// the traces stay readable over a long failure
const SHADE_ALPHA = 0.35;
const INK = {
  trace: "#1d3f8a",
  imu: ["#1f77b4", "#8e3fb2", "#3b3b3b"],
  slip: "#b35900",
  separation: "#1b7a33",
  failure: "#b3261e",
  marker: "#7a7a7a",
  grid: "#e6e6e6",
  axis: "#555",
  selected: "#1a5fd0",
};
const MIN_SPAN = { counts: 40, N: 0.5, "m/s²": 2, "°/s": 2 };  // the least y range shown
const MARKER_NAMES = {
  pull_started: "pull start", release_fired: "release", pull_finished: "pull end",
  gripper_opened: "opened",
};
const canvas = $("plot");
const ctx = canvas.getContext("2d");

// ---- the layout: where a time and a panel are on the canvas ------------------------------

function layout() {
  const w = canvas.clientWidth, h = canvas.clientHeight;
  const panels = S.data.panels.length;
  const plotTop = LANE.top + LANE.height + MARGIN.gap;
  const each = (h - plotTop - MARGIN.bottom - MARGIN.gap * (panels - 1)) / panels;
  return {
    w, h, x0: MARGIN.left, x1: w - MARGIN.right,
    panels: S.data.panels.map((_, i) => ({ y0: plotTop + i * (each + MARGIN.gap), y1: plotTop + i * (each + MARGIN.gap) + each })),
    lane: { y0: LANE.top, y1: LANE.top + LANE.height },
  };
}

function xOf(ns, L) {
  return L.x0 + ((ns - S.view.a) / (S.view.b - S.view.a)) * (L.x1 - L.x0);
}

function nsOf(x, L) {
  return S.view.a + ((x - L.x0) / (L.x1 - L.x0)) * (S.view.b - S.view.a);
}

function resize() {
  const dpr = window.devicePixelRatio || 1;
  const box = $("plot-area").getBoundingClientRect();
  canvas.style.width = `${box.width}px`;
  canvas.style.height = `${box.height}px`;
  canvas.width = Math.round(box.width * dpr);
  canvas.height = Math.round(box.height * dpr);
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  draw();
}

// ---- drawing -----------------------------------------------------------------------------

let queued = false;
function draw() {
  if (queued) return;
  queued = true;
  requestAnimationFrame(() => { queued = false; paint(); });
}

function paint() {
  if (!S.data) return;
  const L = layout();
  ctx.clearRect(0, 0, L.w, L.h);
  const codes = S.data.labels ? classesOf(S.edits, S.data.board_ns) : null;
  S.data.panels.forEach((panel, i) => paintPanel(panel, L.panels[i], L, codes));
  paintLane(L, codes);
  paintMarkers(L);
  paintEventLines(L);
  paintTimeAxis(L);
  if (S.cursorNs !== null && S.cursorNs >= S.view.a && S.cursorNs <= S.view.b) {
    const x = Math.round(xOf(S.cursorNs, L)) + 0.5;
    ctx.strokeStyle = "rgba(0,0,0,0.45)";
    ctx.lineWidth = 1;
    ctx.setLineDash([]);
    line(x, L.lane.y0, x, L.panels[L.panels.length - 1].y1);
  }
}

function shade(codes, L, y0, y1, alpha) {
  const t = S.data.board_ns;
  let start = 0;
  for (let i = 1; i <= codes.length; i++) {
    if (i < codes.length && codes[i] === codes[start]) continue;
    const name = S.session.classes[codes[start]];
    if (name !== "no_slip" || alpha === 1) {
      const a = xOf(t[start], L), b = xOf(t[Math.min(i, codes.length - 1)], L);
      ctx.globalAlpha = alpha;
      ctx.fillStyle = S.session.colours[name];
      ctx.fillRect(a, y0, Math.max(b - a, 1), y1 - y0);
      ctx.globalAlpha = 1;
    }
    start = i;
  }
}

function paintPanel(panel, box, L, codes) {
  ctx.save();
  ctx.beginPath();
  ctx.rect(L.x0, box.y0, L.x1 - L.x0, box.y1 - box.y0);
  ctx.clip();
  ctx.fillStyle = "#fff";
  ctx.fillRect(L.x0, box.y0, L.x1 - L.x0, box.y1 - box.y0);
  if (codes) shade(codes, L, box.y0, box.y1, SHADE_ALPHA);
  const [lo, hi] = visibleRange(panel);
  const ticks = niceTicks(lo, hi, Math.max(2, Math.floor((box.y1 - box.y0) / 34)));
  const yOf = (v) => box.y1 - 4 - ((v - lo) / (hi - lo)) * (box.y1 - box.y0 - 8);
  ctx.strokeStyle = INK.grid;
  ctx.lineWidth = 1;
  for (const v of ticks) line(L.x0, Math.round(yOf(v)) + 0.5, L.x1, Math.round(yOf(v)) + 0.5);
  panel.lines.forEach((trace, k) => {
    ctx.strokeStyle = panel.lines.length > 1 ? INK.imu[k % INK.imu.length] : INK.trace;
    ctx.lineWidth = 1.3;
    ctx.beginPath();
    const [i0, i1] = indexRange(trace.t_ns);
    let pen = false;
    for (let i = i0; i <= i1; i++) {
      const v = trace.values[i];
      if (v === null) { pen = false; continue; }
      const x = xOf(trace.t_ns[i], L), y = yOf(v);
      if (pen) ctx.lineTo(x, y); else ctx.moveTo(x, y);
      pen = true;
    }
    ctx.stroke();
  });
  ctx.restore();
  ctx.strokeStyle = "#b8b8b8";
  ctx.strokeRect(L.x0 + 0.5, box.y0 + 0.5, L.x1 - L.x0 - 1, box.y1 - box.y0 - 1);
  ctx.fillStyle = INK.axis;
  ctx.font = "11px system-ui, sans-serif";
  ctx.textAlign = "right";
  ctx.textBaseline = "middle";
  for (const v of ticks) ctx.fillText(format(v), L.x0 - 6, yOf(v));
  ctx.save();
  ctx.translate(14, (box.y0 + box.y1) / 2);
  ctx.rotate(-Math.PI / 2);
  ctx.textAlign = "center";
  ctx.font = "600 12px system-ui, sans-serif";
  ctx.fillStyle = "#222";
  ctx.fillText(`${panel.title} (${panel.unit})`, 0, 0);
  ctx.restore();
  if (panel.lines.length > 1) {
    ctx.font = "11px system-ui, sans-serif";
    ctx.textBaseline = "top";
    let x = L.x1 - 8;
    for (let k = panel.lines.length - 1; k >= 0; k--) {
      const name = panel.lines[k].name;
      ctx.textAlign = "right";
      ctx.fillStyle = "rgba(255,255,255,0.85)";
      const w = ctx.measureText(name).width;
      ctx.fillRect(x - w - 22, box.y0 + 4, w + 24, 16);
      ctx.fillStyle = INK.imu[k % INK.imu.length];
      ctx.fillRect(x - w - 18, box.y0 + 11, 12, 3);
      ctx.fillStyle = "#222";
      ctx.fillText(name, x, box.y0 + 6);
      x -= w + 30;
    }
  }
}

function paintLane(L, codes) {
  const { y0, y1 } = L.lane;
  ctx.fillStyle = "#f5f5f3";
  ctx.fillRect(L.x0, y0, L.x1 - L.x0, y1 - y0);
  const strip = { y0: y1 - 9, y1 };
  if (codes) {
    ctx.save();
    ctx.beginPath();
    ctx.rect(L.x0, strip.y0, L.x1 - L.x0, strip.y1 - strip.y0);
    ctx.clip();
    shade(codes, L, strip.y0, strip.y1, 1);
    ctx.restore();
  }
  ctx.strokeStyle = "#b8b8b8";
  ctx.lineWidth = 1;
  ctx.strokeRect(L.x0 + 0.5, y0 + 0.5, L.x1 - L.x0 - 1, y1 - y0 - 1);
  ctx.fillStyle = "#222";
  ctx.font = "600 12px system-ui, sans-serif";
  ctx.textAlign = "right";
  ctx.textBaseline = "middle";
  ctx.fillText("labels", L.x0 - 6, (y0 + strip.y0) / 2);
  ctx.font = "10px system-ui, sans-serif";
  ctx.fillText("classes", L.x0 - 6, (strip.y0 + strip.y1) / 2);
  if (!S.data.labels) return;
  ctx.save();
  ctx.beginPath();
  ctx.rect(L.x0, y0, L.x1 - L.x0, y1 - y0);
  ctx.clip();
  const bar = { y0: y0 + 5, y1: strip.y0 - 5 };
  effectiveSlips(S.edits).forEach(([a, b], i) => {
    const xa = xOf(a, L), xb = xOf(b, L);
    ctx.fillStyle = S.session.colours.slip;
    ctx.fillRect(xa, bar.y0, xb - xa, bar.y1 - bar.y0);
    const chosen = S.selected === i;
    ctx.strokeStyle = chosen ? INK.selected : INK.slip;
    ctx.lineWidth = chosen ? 2.5 : 1.2;
    ctx.strokeRect(xa, bar.y0, xb - xa, bar.y1 - bar.y0);
    ctx.fillStyle = INK.slip;
    for (const x of [xa, xb]) ctx.fillRect(x - 3, bar.y0 - 2, 6, bar.y1 - bar.y0 + 4);
    ctx.fillStyle = "#3b2000";
    ctx.font = "600 11px system-ui, sans-serif";
    ctx.textAlign = "center";
    if (xb - xa > 36) ctx.fillText(`slip ${i + 1}`, (xa + xb) / 2, (bar.y0 + bar.y1) / 2);
  });
  const end = endingNs(S.edits);
  S.flagBox = null;
  if (end !== null) {
    const x = xOf(end, L);
    const kind = S.edits.ending;
    const text = `${kind} ${(end / 1e9).toFixed(3)} s`;
    ctx.font = "600 11px system-ui, sans-serif";
    const w = ctx.measureText(text).width + 14;
    const left = x + w + 4 > L.x1 ? x - w - 4 : x + 4;
    ctx.fillStyle = S.session.colours[kind === "failure" ? "failed_grasp" : "successful_pick"];
    ctx.strokeStyle = INK[kind];
    ctx.lineWidth = 1.5;
    ctx.fillRect(left, bar.y0, w, bar.y1 - bar.y0);
    ctx.strokeRect(left, bar.y0, w, bar.y1 - bar.y0);
    S.flagBox = { x0: Math.min(left, x), x1: Math.max(left + w, x), y0: bar.y0, y1: bar.y1 };
    ctx.fillStyle = "#111";
    ctx.textAlign = "left";
    ctx.fillText(text, left + 7, (bar.y0 + bar.y1) / 2);
    ctx.fillStyle = INK[kind];
    ctx.beginPath();
    ctx.moveTo(x - 6, y0 + 1);
    ctx.lineTo(x + 6, y0 + 1);
    ctx.lineTo(x, y0 + 9);
    ctx.fill();
  }
  ctx.restore();
}

function paintMarkers(L) {
  ctx.font = "10px system-ui, sans-serif";
  ctx.textBaseline = "bottom";
  ctx.textAlign = "center";
  const bottom = L.panels[L.panels.length - 1].y1;
  for (const m of S.data.markers) {
    if (m.t_ns < S.view.a || m.t_ns > S.view.b) continue;
    const x = Math.round(xOf(m.t_ns, L)) + 0.5;
    ctx.strokeStyle = INK.marker;
    ctx.setLineDash([2, 3]);
    ctx.lineWidth = 1;
    line(x, L.lane.y1, x, bottom);
    ctx.setLineDash([]);
    ctx.fillStyle = "#555";
    ctx.fillText(MARKER_NAMES[m.kind] || m.kind, x, LANE.top - 4);
  }
}

function paintEventLines(L) {
  if (!S.data.labels) return;
  const bottom = L.panels[L.panels.length - 1].y1;
  const lines = handles();
  for (const h of lines) {
    if (h.ns < S.view.a || h.ns > S.view.b) continue;
    const hot = S.hover && S.hover.kind === h.kind && S.hover.slip === h.slip && S.hover.edge === h.edge;
    const dragged = S.drag && S.drag.kind === h.kind && S.drag.slip === h.slip && S.drag.edge === h.edge;
    ctx.strokeStyle = h.kind === "slip" ? INK.slip : INK[h.kind];
    ctx.lineWidth = hot || dragged ? 3 : h.kind === "slip" ? 1.5 : 2;
    const x = xOf(h.ns, L);
    line(x, L.lane.y0 + 2, x, bottom);
  }
}

function paintTimeAxis(L) {
  const y = L.panels[L.panels.length - 1].y1;
  const ticks = niceTicks(S.view.a / 1e9, S.view.b / 1e9, Math.max(4, Math.floor((L.x1 - L.x0) / 90)));
  ctx.fillStyle = INK.axis;
  ctx.strokeStyle = INK.axis;
  ctx.font = "11px system-ui, sans-serif";
  ctx.textAlign = "center";
  ctx.textBaseline = "top";
  ctx.lineWidth = 1;
  for (const s of ticks) {
    const x = Math.round(xOf(s * 1e9, L)) + 0.5;
    line(x, y, x, y + 4);
    ctx.fillText(format(s), x, y + 6);
  }
  ctx.font = "12px system-ui, sans-serif";
  ctx.fillText("time since the trial started (s)", (L.x0 + L.x1) / 2, y + 19);
}

function line(xa, ya, xb, yb) {
  ctx.beginPath();
  ctx.moveTo(xa, ya);
  ctx.lineTo(xb, yb);
  ctx.stroke();
}

function indexRange(times) {
  let i0 = 0, i1 = times.length - 1;
  while (i0 < i1 && times[i0 + 1] < S.view.a) i0++;
  while (i1 > i0 && times[i1 - 1] > S.view.b) i1--;
  return [i0, i1];
}

function visibleRange(panel) {
  let lo = Infinity, hi = -Infinity;
  for (const trace of panel.lines) {
    const [i0, i1] = indexRange(trace.t_ns);
    for (let i = i0; i <= i1; i++) {
      const v = trace.values[i];
      if (v === null) continue;
      if (v < lo) lo = v;
      if (v > hi) hi = v;
    }
  }
  if (!Number.isFinite(lo)) return [0, 1];
  // a panel with limits (the gyros': their shocks would flatten the bending) stays within
  if (panel.clip) {
    [lo, hi] = [Math.max(lo, panel.clip[0]), Math.min(hi, panel.clip[1])];
    if (hi < lo) [lo, hi] = panel.clip; // every visible sample beyond one limit
  }
  // a flat trace stays flat on screen: ADC noise is not drawn as if it were a signal
  const least = MIN_SPAN[panel.unit] ?? 1e-9;
  if (hi - lo < least) {
    const mid = (hi + lo) / 2;
    [lo, hi] = [mid - least / 2, mid + least / 2];
  }
  const pad = (hi - lo) * 0.06;
  return [lo - pad, hi + pad];
}

function niceTicks(lo, hi, count) {
  const raw = (hi - lo) / count;
  const mag = 10 ** Math.floor(Math.log10(raw));
  const step = [1, 2, 5, 10].map((m) => m * mag).find((s) => s >= raw) || 10 * mag;
  const out = [];
  for (let v = Math.ceil(lo / step) * step; v <= hi + step * 1e-9; v += step) out.push(Math.abs(v) < step * 1e-9 ? 0 : v);
  return out;
}

function format(v) {
  const a = Math.abs(v);
  if (a >= 1000) return v.toFixed(0);
  if (a >= 10) return String(Math.round(v * 10) / 10);
  return String(Math.round(v * 1000) / 1000);
}
