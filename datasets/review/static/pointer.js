// The pointer on the traces: hover, drag a handle, zoom, pan; the camera at the cursor.
"use strict";

// ---- the pointer: hover, drag, zoom, pan -------------------------------------------------

function hit(x, y, L) {
  if (!S.data.labels || y < L.lane.y0 || y > L.panels[L.panels.length - 1].y1) return null;
  const flag = S.flagBox;
  if (flag && x >= flag.x0 && x <= flag.x1 && y >= flag.y0 && y <= flag.y1) {
    return handles().find((h) => h.slip === null);
  }
  const near = handles()
    .map((h) => ({ ...h, d: Math.abs(xOf(h.ns, L) - x) }))
    .filter((h) => h.d <= HIT_PX)
    .sort((p, q) => p.d - q.d);
  // lines on one spot (a slip that ends at the failure): the first move says which
  if (near.length > 1 && near[1].d - near[0].d < 1) {
    return { ...near[0], kind: "pending", candidates: near.filter((h) => h.d - near[0].d < 1) };
  }
  if (near.length) return near[0];
  if (y <= L.lane.y1) {
    const t = nsOf(x, L);
    const i = effectiveSlips(S.edits).findIndex(([a, b]) => t >= a && t <= b);
    if (i >= 0) return { kind: "slip", slip: i, edge: "body", ns: t };
  }
  return null;
}

function startDrag(h, x, L) {
  const origin = h.kind === "slip" ? S.edits.slips[h.slip].slice() : null;
  if (h.kind === "slip") S.selected = h.slip;
  S.drag = { ...h, startNs: nsOf(x, L), startX: x, origin };
}

function pointer(event) {
  const box = canvas.getBoundingClientRect();
  return { x: event.clientX - box.left, y: event.clientY - box.top };
}

canvas.addEventListener("pointerdown", (event) => {
  if (!S.data || event.button !== 0) return;
  const L = layout();
  const { x, y } = pointer(event);
  const h = hit(x, y, L);
  canvas.setPointerCapture(event.pointerId);
  if (h) {
    // a slip cut by the ending is dragged as it is shown, then stored as shown
    S.edits.slips = effectiveSlips(S.edits);
    if (h.kind === "pending") S.drag = { ...h, startX: x };
    else startDrag(h, x, L);
  } else {
    S.drag = { kind: "pan", startX: x, view: { ...S.view } };
    S.selected = null;
  }
  S.cursorNs = clamp(snap(nsOf(x, L)), S.data.span_ns[0], S.data.span_ns[1]);
  showFrame();
  draw();
});

canvas.addEventListener("pointermove", (event) => {
  if (!S.data) return;
  const L = layout();
  const { x, y } = pointer(event);
  if (x >= L.x0 && x <= L.x1) {
    S.cursorNs = clamp(snap(nsOf(x, L)), S.data.span_ns[0], S.data.span_ns[1]);
    showFrame();
  }
  if (S.drag) drag(S.drag, x, L);
  else {
    S.hover = hit(x, y, L);
    canvas.style.cursor = S.hover ? (S.hover.edge === "body" ? "grab" : "ew-resize") : "crosshair";
    if (S.hover && S.hover.kind === "pending") S.hover = null;
  }
  draw();
});

function endDrag(event) {
  if (!S.drag) return;
  if (canvas.hasPointerCapture(event.pointerId)) canvas.releasePointerCapture(event.pointerId);
  const moved = S.drag.moved;
  S.drag = null;
  if (moved) changed(); else { renderEditor(); draw(); }
}
canvas.addEventListener("pointerup", endDrag);
canvas.addEventListener("pointercancel", endDrag);

function drag(d, x, L) {
  const t = nsOf(x, L);
  if (d.kind === "pan") {
    const shift = ((d.startX - x) / (L.x1 - L.x0)) * (d.view.b - d.view.a);
    const width = d.view.b - d.view.a;
    const a = clamp(d.view.a + shift, S.data.span_ns[0], S.data.span_ns[1] - width);
    S.view = { a, b: a + width };
    return;
  }
  if (d.kind === "pending") {
    if (Math.abs(x - d.startX) < 2) return;
    const startX = d.startX;
    startDrag(choose(d.candidates, Math.sign(x - startX)), startX, L);
    d = S.drag;
  }
  const [lo, hi] = limits(d);
  if (d.kind === "slip") {
    const slips = S.edits.slips;
    if (d.edge === "start") slips[d.slip][0] = snap(clamp(t, lo, hi));
    else if (d.edge === "end") slips[d.slip][1] = snap(clamp(t, lo, hi));
    else {
      const start = snap(clamp(d.origin[0] + (t - d.startNs), lo, hi));
      slips[d.slip] = [start, start + (d.origin[1] - d.origin[0])];
    }
  } else {
    S.edits.endingNs = snap(clamp(t, lo, hi));
  }
  d.moved = true;
}

canvas.addEventListener("wheel", (event) => {
  if (!S.data) return;
  event.preventDefault();
  const L = layout();
  const at = nsOf(pointer(event).x, L);
  zoom(event.deltaY < 0 ? 1 / 1.25 : 1.25, at);
}, { passive: false });

canvas.addEventListener("dblclick", () => {
  S.view = { a: S.data.span_ns[0], b: S.data.span_ns[1] };
  draw();
});

function zoom(factor, at) {
  const [first, last] = S.data.span_ns;
  const width = clamp((S.view.b - S.view.a) * factor, 0.2e9, last - first);
  const share = (at - S.view.a) / (S.view.b - S.view.a);
  const a = clamp(at - share * width, first, last - width);
  S.view = { a, b: a + width };
  draw();
}

// ---- the camera at the cursor -------------------------------------------------------------

function showFrame() {
  const times = S.data.camera_ns;
  const readout = $("cursor-readout");
  if (!times.length) {
    readout.textContent = "this trial has no camera frames";
    return;
  }
  const at = S.cursorNs ?? times[0];
  let k = 0;
  while (k + 1 < times.length && times[k + 1] <= at) k++;
  const codes = S.data.labels ? classesOf(S.edits, [at]) : null;
  const state = codes ? S.session.classes[codes[0]] : "no labels";
  readout.textContent = `${(at / 1e9).toFixed(3)} s · frame ${k + 1} of ${times.length} · ${state.replace("_", " ")}`;
  readout.dataset.frame = String(k);
  S.frameWanted = k;
  loadFrame();
}

function loadFrame() {
  if (S.frameLoading || S.frameWanted === S.frameShown) return;
  const k = S.frameWanted;
  const img = $("frame");
  S.frameLoading = true;
  img.onload = img.onerror = () => {
    S.frameLoading = false;
    S.frameShown = k;
    img.dataset.frame = String(k);
    loadFrame();
  };
  img.src = `api/trials/${S.data.trial}/frames/${k}?token=${encodeURIComponent(TOKEN)}`;
}

function stepFrame(by) {
  const times = S.data.camera_ns;
  if (!times.length) return;
  const k = clamp(Number($("cursor-readout").dataset.frame || 0) + by, 0, times.length - 1);
  S.cursorNs = times[k];
  showFrame();
  draw();
}
