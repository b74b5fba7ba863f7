// The edits of one trial and the class rule they imply; where each handle may go.
"use strict";

// ---- the edits and the class rule --------------------------------------------------------

function fromLabels(labels) {
  if (!labels) return { slips: [], ending: "held", endingNs: null, dirty: false };
  const ending = labels.failure_ns !== null ? "failure" : labels.separation_ns !== null ? "separation" : "held";
  const endingNs = ending === "failure" ? labels.failure_ns : ending === "separation" ? labels.separation_ns : null;
  return { slips: labels.slips_ns.map((s) => s.slice()), ending, endingNs, dirty: false };
}

function endingNs(edits) {
  return edits.ending === "held" ? null : edits.endingNs;
}

// what will be saved: a slip ends with the grasp, as `rig label review` cuts it
function effectiveSlips(edits) {
  const end = endingNs(edits);
  if (end === null) return edits.slips.map((s) => s.slice());
  return edits.slips.filter(([a]) => a < end).map(([a, b]) => [a, Math.min(b, end)]);
}

// the class rule of datasets/labels.py: failure, else separation, else inside a slip
function classesOf(edits, times) {
  const code = Object.fromEntries(S.session.classes.map((name, i) => [name, i]));
  const out = new Int8Array(times.length).fill(code.no_slip);
  const end = endingNs(edits);
  const ended = code[edits.ending === "failure" ? "failed_grasp" : "successful_pick"];
  const slips = effectiveSlips(edits);
  for (let i = 0; i < times.length; i++) {
    const t = times[i];
    if (end !== null && t >= end) out[i] = ended;
    else if (slips.some(([a, b]) => t >= a && t < b)) out[i] = code.slip;
  }
  return out;
}

function changed() {
  markDirty();
  renderEditor();
  renderTrialList();
  draw();
}

// an edited trial keeps its edits, unsaved, while the reviewer looks at others
function markDirty() {
  S.edits.dirty = true;
  S.drafts.set(S.data.trial, S.edits);
  $("dirty").hidden = false;
}

function snap(ns) {
  const t = S.data.board_ns;
  let lo = 0, hi = t.length - 1;
  ns = clamp(ns, t[0], t[hi]);
  while (hi - lo > 1) {
    const mid = (lo + hi) >> 1;
    if (t[mid] <= ns) lo = mid; else hi = mid;
  }
  return ns - t[lo] <= t[hi] - ns ? t[lo] : t[hi];
}

function sampleNs() {
  const t = S.data.board_ns;
  return t.length > 1 ? (t[t.length - 1] - t[0]) / (t.length - 1) : 1e9 / 150;
}

function addSlip() {
  if (!S.data.labels) return;
  const at = snap(S.cursorNs ?? (S.view.a + S.view.b) / 2);
  const slips = S.edits.slips;
  if (slips.some(([a, b]) => at >= a && at < b)) return say("the cursor is inside a slip already", true);
  const next = slips.filter(([a]) => a > at).map(([a]) => a);
  const limit = Math.min(...next, endingNs(S.edits) ?? Infinity, S.data.span_ns[1]);
  const end = snap(Math.min(at + NEW_SLIP_NS, limit));
  if (end <= at) return say("no room for a slip at the cursor", true);
  slips.push([at, end]);
  slips.sort((p, q) => p[0] - q[0]);
  S.selected = slips.findIndex(([a]) => a === at);
  changed();
}

function removeSlip(i) {
  if (i === null || i === undefined || !S.edits.slips[i]) return;
  S.edits.slips.splice(i, 1);
  S.selected = null;
  changed();
}

function setEnding(kind, ns) {
  if (!S.data.labels) return;
  S.edits.ending = kind;
  if (kind !== "held") {
    const fallback = S.edits.endingNs ?? S.cursorNs ?? (S.view.a + S.view.b) / 2;
    S.edits.endingNs = snap(ns ?? fallback);
  }
  changed();
}

function handles() {
  const out = [];
  effectiveSlips(S.edits).forEach(([a, b], i) => {
    out.push({ kind: "slip", slip: i, edge: "start", ns: a });
    out.push({ kind: "slip", slip: i, edge: "end", ns: b });
  });
  const end = endingNs(S.edits);
  if (end !== null) out.push({ kind: S.edits.ending, slip: null, edge: null, ns: end });
  return out;
}

// how far a handle may go: slips stay apart and inside the grasp, all inside the trial
function limits(h) {
  const [first, last] = S.data.span_ns;
  if (h.kind !== "slip") return [first, last];
  const one = sampleNs();
  const slips = S.edits.slips;
  const [a, b] = slips[h.slip];
  const before = h.slip > 0 ? slips[h.slip - 1][1] : first;
  const after = h.slip + 1 < slips.length ? slips[h.slip + 1][0] : (endingNs(S.edits) ?? last);
  if (h.edge === "start") return [before, b - one];
  if (h.edge === "end") return [a + one, after];
  return [before, after - (b - a)];
}

// of handles on one spot, the one that can go the way the pointer went; to the right the
// ending first, to the left a slip's edge first (the ending's flag moves it alone)
function choose(candidates, direction) {
  const order = [...candidates].sort((p, q) => {
    const rank = (h) => (h.kind === "slip" ? 1 : 0) * (direction > 0 ? 1 : -1);
    return rank(p) - rank(q);
  });
  const movable = order.find((h) => {
    const [lo, hi] = limits(h);
    return direction > 0 ? hi > h.ns : lo < h.ns;
  });
  return movable || order[0];
}
