// The review page of `rig label serve`: one trial's traces on one time axis, its labelled
// events as handles to drag, the per-sample classes they imply, and the camera frame at
// the cursor. This script talks to the server and keeps the side panel and the keys;
// state.js, edits.js, plot.js and pointer.js, loaded before it, hold the rest.
"use strict";

// ---- the server --------------------------------------------------------------------------

async function api(path, options = {}) {
  const headers = { "X-Rig-Token": TOKEN, ...(options.headers || {}) };
  const response = await fetch(path, { ...options, headers, cache: "no-store" });
  const body = await response.json().catch(() => ({ error: response.statusText }));
  if (!response.ok) throw new Error(body.error || `${response.status} ${response.statusText}`);
  return body;
}

async function start() {
  S.session = await api("api/session");
  $("session").textContent = S.session.session;
  $("reviewer").value = localStorage.getItem("rig-reviewer") || S.session.reviewer || "";
  if (S.session.reviewer) $("reviewer").value = S.session.reviewer;
  S.trials = S.session.trials;
  renderTrialList();
  if (!S.trials.length) {
    $("trial-title").textContent = "this session has no finished trials";
    document.body.dataset.state = "ready";
    return;
  }
  const wanted = Number(new URLSearchParams(location.search).get("trial"));
  const at = S.trials.findIndex((t) => t.trial === wanted);
  await show(at >= 0 ? at : 0);
}

async function show(index) {
  if (index < 0 || index >= S.trials.length) return;
  document.body.dataset.state = "loading";
  const n = S.trials[index].trial;
  try {
    S.data = await api(`api/trials/${n}`);
  } catch (e) {
    say(e.message, true);
    document.body.dataset.state = "ready";
    return;
  }
  S.index = index;
  S.data.board_ns = S.data.timelines.board;
  for (const panel of S.data.panels) for (const trace of panel.lines) trace.t_ns = S.data.timelines[trace.timeline];
  S.trials[index] = S.data.summary;
  S.edits = S.drafts.get(n) || { ...fromLabels(S.data.labels), note: noteOf(S.data.summary) };
  S.view = { a: S.data.span_ns[0], b: S.data.span_ns[1] };
  S.selected = null;
  S.frameShown = -1;
  S.cursorNs = S.cursorNs === null ? null : clamp(S.cursorNs, S.view.a, S.view.b);
  $("reject-form").hidden = true;
  renderHeader();
  renderTrialList();
  renderEditor();
  resize();
  showFrame();
  document.body.dataset.trial = String(n);
  document.body.dataset.state = "ready";
}

async function save(verdict) {
  const labels = S.data && S.data.labels;
  if (!labels || S.busy) return;
  const reviewer = $("reviewer").value.trim();
  if (!reviewer) {
    say("type your name as reviewer first", true);
    $("reviewer").focus();
    return;
  }
  const reason = $("reason").value.trim();
  if (verdict === "reject" && !reason) {
    say("a rejected trial needs the reason", true);
    $("reason").focus();
    return;
  }
  localStorage.setItem("rig-reviewer", reviewer);
  const end = endingNs(S.edits);
  const body = {
    reviewer,
    based_on_revision: S.trials[S.index].revision,
    slips: effectiveSlips(S.edits).map(([a, b]) => [a / 1e9, b / 1e9]),
    ending: S.edits.ending,
    ending_s: end === null ? null : end / 1e9,
    verdict,
    reason: verdict === "reject" ? reason : "",
    note: S.edits.note,
  };
  S.busy = true;
  try {
    const n = S.data.trial;
    const answer = await api(`api/trials/${n}/review`, {
      method: "POST",
      headers: { "Content-Type": "application/json" },
      body: JSON.stringify(body),
    });
    S.drafts.delete(n);
    S.trials[S.index] = answer.summary;
    S.data.summary = answer.summary;
    S.data.labels = answer.labels;
    S.edits = { ...fromLabels(answer.labels), note: noteOf(answer.summary) };
    $("reason").value = "";
    const what = verdict === "reject" ? "rejected" : "accepted";
    const text = `trial ${pad(n)} ${what}: revision ${answer.summary.revision} by ${answer.summary.labeller}`;
    if (S.index + 1 < S.trials.length) await show(S.index + 1);
    else { renderHeader(); renderTrialList(); renderEditor(); draw(); }
    say(text);
  } catch (e) {
    say(e.message, true);
  } finally {
    S.busy = false;
  }
}

// ---- the side panel ----------------------------------------------------------------------

function renderHeader() {
  const s = S.trials[S.index];
  $("trial-title").textContent = `trial ${pad(s.trial)} · ${S.index + 1} of ${S.trials.length} · ${s.file}`;
  const badge = $("trial-status");
  badge.className = "badge";
  if (!s.labelled) {
    badge.textContent = "no labels yet: run `rig label` on the session first";
    badge.classList.add("bad");
  } else if (s.qa === "fail") {
    badge.textContent = `rejected by ${s.labeller}: ${s.note} (revision ${s.revision})`;
    badge.classList.add("bad");
  } else if (s.reviewed) {
    badge.textContent = `reviewed by ${s.labeller}, revision ${s.revision}`;
    badge.classList.add("good");
  } else {
    badge.textContent = `automatic labels, revision ${s.revision}`;
  }
  $("dirty").hidden = !(S.edits && S.edits.dirty);
  const labelled = Boolean(S.data && S.data.labels);
  for (const id of ["accept", "reject", "revert", "add-slip"]) $(id).disabled = !labelled;
  $("note").value = S.edits ? S.edits.note : "";
}

function renderEditor() {
  const body = $("slips").tBodies[0];
  body.replaceChildren();
  if (!S.data || !S.data.labels) return;
  const slips = effectiveSlips(S.edits);
  if (!slips.length) {
    const row = body.insertRow();
    row.insertCell().textContent = "no slips";
    row.cells[0].colSpan = 4;
    row.className = "none";
  }
  slips.forEach(([a, b], i) => {
    const row = body.insertRow();
    row.className = S.selected === i ? "selected" : "";
    row.insertCell().textContent = `slip ${i + 1}`;
    row.insertCell().append(timeInput(a, (ns) => editSlip(i, 0, ns)), " – ", timeInput(b, (ns) => editSlip(i, 1, ns)));
    row.insertCell().textContent = `${Math.round((b - a) / 1e6)} ms`;
    const remove = document.createElement("button");
    remove.type = "button";
    remove.textContent = "×";
    remove.title = "remove this slip";
    remove.addEventListener("click", () => removeSlip(i));
    row.insertCell().append(remove);
    row.addEventListener("click", (e) => {
      if (e.target.tagName !== "INPUT" && e.target.tagName !== "BUTTON") { S.selected = i; renderEditor(); draw(); }
    });
  });
  for (const radio of document.querySelectorAll("input[name=ending]")) radio.checked = radio.value === S.edits.ending;
  const end = $("ending-s");
  end.disabled = S.edits.ending === "held";
  end.value = S.edits.ending === "held" ? "" : (S.edits.endingNs / 1e9).toFixed(3);
}

function timeInput(ns, apply) {
  const input = document.createElement("input");
  input.type = "number";
  input.step = "0.001";
  input.value = (ns / 1e9).toFixed(3);
  input.addEventListener("change", () => {
    const s = Number(input.value);
    if (Number.isFinite(s)) apply(Math.round(s * 1e9));
  });
  return input;
}

function editSlip(i, edge, ns) {
  const slips = S.edits.slips = effectiveSlips(S.edits);
  const next = slips.map((s) => s.slice());
  next[i][edge] = snap(ns);
  const ok = next.every(([a, b], j) => b > a && (j === 0 || a >= next[j - 1][1]));
  if (!ok) { say("slips must not be empty, reversed or overlapping", true); renderEditor(); return; }
  S.edits.slips = next;
  changed();
}

function renderTrialList() {
  const body = $("trials");
  body.replaceChildren();
  S.trials.forEach((s, i) => {
    const row = body.insertRow();
    row.className = i === S.index ? "current" : "";
    row.dataset.trial = String(s.trial);
    const draft = S.drafts.has(s.trial) || (i === S.index && S.edits && S.edits.dirty);
    row.insertCell().textContent = `${pad(s.trial)}${draft ? " •" : ""}`;
    const outcome = !s.labelled ? "no labels" : s.qa === "fail" ? "rejected" : shortOutcome(s);
    const cell = row.insertCell();
    cell.textContent = outcome;
    if (s.labelled && s.qa !== "fail") {
      const swatch = document.createElement("span");
      swatch.className = "swatch";
      swatch.style.background = S.session.colours[s.outcome === "no_slip" ? (s.slips ? "slip" : "no_slip") : s.outcome];
      cell.prepend(swatch);
    }
    row.insertCell().textContent = s.labelled ? `${s.reviewed ? s.labeller : "auto"} r${s.revision}` : "";
    row.addEventListener("click", () => show(i));
  });
}

function shortOutcome(s) {
  const ending = { no_slip: "held", failed_grasp: "failed", successful_pick: "picked" }[s.outcome];
  return s.slips ? `${ending}, ${s.slips} slip${s.slips > 1 ? "s" : ""}` : ending;
}

let messageTimer = null;
function say(text, bad = false) {
  const m = $("message");
  m.textContent = text;
  m.className = bad ? "bad" : "good";
  clearTimeout(messageTimer);
  messageTimer = setTimeout(() => { m.textContent = ""; }, bad ? 12000 : 6000);
}

// ---- wiring ------------------------------------------------------------------------------

$("add-slip").addEventListener("click", addSlip);
$("accept").addEventListener("click", () => save("accept"));
$("reject").addEventListener("click", openReject);
$("revert").addEventListener("click", revert);
$("reject-form").addEventListener("submit", (e) => { e.preventDefault(); save("reject"); });
for (const radio of document.querySelectorAll("input[name=ending]")) {
  // then blurred, so that the arrow keys go on moving between trials, not radio buttons
  radio.addEventListener("change", () => { setEnding(radio.value); radio.blur(); });
}
$("ending-s").addEventListener("change", () => {
  const s = Number($("ending-s").value);
  if (Number.isFinite(s) && S.edits.ending !== "held") setEnding(S.edits.ending, Math.round(s * 1e9));
});
$("note").addEventListener("input", () => {
  if (!S.edits) return;
  S.edits.note = $("note").value;
  markDirty();
  renderTrialList();
});

// a note is kept with accepted labels; a rejection's note is its reason
function noteOf(summary) {
  return summary.labelled && summary.qa !== "fail" ? summary.note || "" : "";
}

function openReject() {
  if (!S.data || !S.data.labels) return;
  $("reject-form").hidden = false;
  $("reason").focus();
}

function revert() {
  if (!S.data) return;
  S.drafts.delete(S.data.trial);
  S.edits = { ...fromLabels(S.data.labels), note: noteOf(S.data.summary) };
  S.selected = null;
  $("dirty").hidden = true;
  $("note").value = S.edits.note;
  renderEditor();
  renderTrialList();
  draw();
}

document.addEventListener("keydown", (event) => {
  if (!S.data || event.ctrlKey || event.metaKey || event.altKey) return;
  const field = document.activeElement;
  // a focused button takes its own Enter and space
  if (field.tagName === "BUTTON" && (event.key === "Enter" || event.key === " ")) return;
  if (["INPUT", "TEXTAREA", "SELECT"].includes(field.tagName)) {
    if (event.key === "Escape") { field.blur(); $("reject-form").hidden = true; }
    // Enter is done with a field (the reason's Enter submits the rejection)
    if (event.key === "Enter" && field.id !== "reason") field.blur();
    return;
  }
  const keys = {
    ArrowRight: () => show(S.index + 1), PageDown: () => show(S.index + 1),
    ArrowLeft: () => show(S.index - 1), PageUp: () => show(S.index - 1),
    a: () => save("accept"), Enter: () => save("accept"), r: openReject,
    s: addSlip, Delete: () => removeSlip(S.selected), Backspace: () => removeSlip(S.selected),
    d: () => removeSlip(S.selected),
    x: () => setEnding("separation", S.cursorNs), f: () => setEnding("failure", S.cursorNs),
    h: () => setEnding("held"), u: revert, ",": () => stepFrame(-1), ".": () => stepFrame(1),
    "+": () => zoom(1 / 1.5, S.cursorNs ?? (S.view.a + S.view.b) / 2),
    "-": () => zoom(1.5, S.cursorNs ?? (S.view.a + S.view.b) / 2),
    0: () => { S.view = { a: S.data.span_ns[0], b: S.data.span_ns[1] }; draw(); },
  };
  const act = keys[event.key];
  if (act) {
    event.preventDefault();
    act();
  }
});

window.addEventListener("resize", () => { if (S.data) resize(); });
window.addEventListener("beforeunload", (event) => {
  if (S.drafts.size) event.preventDefault();
});

start().catch((e) => say(e.message, true));

// what the browser test reads: where a time is on screen, and what the page would save
window.rigReview = {
  xOfSeconds(s) { return canvas.getBoundingClientRect().left + xOf(s * 1e9, layout()); },
  laneY() { const L = layout(); return canvas.getBoundingClientRect().top + (L.lane.y0 + L.lane.y1) / 2; },
  panelY(i) { const p = layout().panels[i]; return canvas.getBoundingClientRect().top + (p.y0 + p.y1) / 2; },
  edits() {
    const end = endingNs(S.edits);
    return { slips_s: effectiveSlips(S.edits).map(([a, b]) => [a / 1e9, b / 1e9]), ending: S.edits.ending, ending_s: end === null ? null : end / 1e9 };
  },
  classes() { return Array.from(classesOf(S.edits, S.data.board_ns)); },
  trial() { return S.data.trial; },
};

start().catch((e) => say(e.message, true));
