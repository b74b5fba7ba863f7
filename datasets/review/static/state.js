// The review page's shared state, loaded first; the other scripts of the page read it.
"use strict";

const TOKEN = new URLSearchParams(location.search).get("token") || "";
const HIT_PX = 7;                            // how near a line the pointer must be to grab it
const NEW_SLIP_NS = 300e6;

const S = {
  session: null, trials: [], index: 0, data: null, edits: null, drafts: new Map(),
  view: null, cursorNs: null, selected: null, drag: null, hover: null, frameShown: -1,
  frameWanted: -1, frameLoading: false, busy: false,
};
const $ = (id) => document.getElementById(id);

function clamp(v, lo, hi) {
  return Math.min(Math.max(v, lo), hi);
}

function pad(n) {
  return String(n).padStart(4, "0");
}
