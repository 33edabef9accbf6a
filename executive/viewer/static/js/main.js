// The viewer page: wires the server's API (/api/*, /api/stream) to the tree, the panels, the
// plots, the 3D view, the time scrubber and the debugger controls.
//
// Two modes share one path: a recording (every view comes from /api/state?t=) and a live run
// (the stream's tick messages are applied while the view follows the end; scrubbing back shows
// the past through /api/state like a recording, "follow live" returns). Every buffer is bounded:
// the page keeps the current state, at most EVENT_LIMIT log lines and maxPoints per plotted
// series, and asks the server for history, so its cost does not grow with the run's length.

import { getJson, latestOnly, openStream, sendJson } from "./api.js";
import { clear, el, secs } from "./dom.js";
import { renderBlackboard, renderEvents, renderNode, renderTickSummary } from "./panels.js";
import { Plot } from "./plot.js";
import { SceneView } from "./scene3d.js";
import { TreeView } from "./treeview.js";

const EVENT_LIMIT = 300;
const DEFAULT_SIGNALS = 3;
const $ = (id) => document.getElementById(id);
const startedAt = performance.now();

const app = {
  meta: null,
  nodes: [],
  byUid: new Map(),
  follow: false,
  shown: { t: 0, tick: 0 },
  statuses: [],
  feedback: [],
  blackboard: new Map(),
  events: [],
  signalsOn: new Set(),
  breakpoints: new Map(),
  paused: null,
  outcome: null,
  liveStats: null,
  stream: null,
  streamCount: 0,
  // loadMs: page start to the tree drawn; fetchMs of it waiting for /api/meta and /api/tree;
  // buildMs the page's own work (table, layout, first draw); updates: live ticks with changes
  perf: { loadMs: null, fetchMs: null, buildMs: null, lastUpdateMs: null, maxUpdateMs: 0, updates: 0 },
  ready: false,
  errors: [],
  liveLog: [],
};
window.ambidexViewer = app;
const LIVE_LOG_LIMIT = 500;

const tree = new TreeView($("tree-canvas"), { onSelect: (id) => selectNode(id) });
const scene = new SceneView($("scene-canvas"));
const signalPlot = new Plot($("sig-canvas"), {
  onView: (t0, t1) => loadSignals(t0, t1),
  onPick: (t) => seek({ t }),
});
const tickPlot = new Plot($("tick-canvas"), {
  yLabel: "tick duration [ms]",
  onView: (t0, t1) => loadTicks(t0, t1),
  onPick: (t) => seek({ t }),
});
app.views = { tree, scene, signalPlot, tickPlot };

function report(err) {
  app.errors.push(String(err?.message ?? err));
  console.warn(err);
}

const fetchState = latestOnly((q) => getJson("/api/state", q), (s) => showState(s), (err) => {
  app.sinceFetch = null;
  report(err);
});
const fetchRobot = latestOnly((t) => getJson("/api/robot/at", { t }), (line) => scene.setLine(line), report);
const fetchEvents = latestOnly((q) => getJson("/api/events", q), (r) => {
  app.events = (r.events ?? []).slice(-EVENT_LIMIT);
  renderEvents($("ev-table").tBodies[0], app.events, app.shown.t);
}, report);

/** Show the time given by {t} or {tick}: leaves live following unless asked to follow. */
function seek(q, { follow = false } = {}) {
  app.follow = follow && app.meta.live;
  // ticks streamed while the state is fetched are applied on top of it when it arrives
  app.sinceFetch = app.follow ? [] : null;
  $("btn-follow").hidden = !app.meta.live || app.follow;
  const query = q.tick !== undefined ? { tick: Math.max(0, q.tick) } : { t: clamp(q.t) };
  fetchState(query);
}

function clamp(t) {
  return Math.max(app.meta.t0 ?? 0, Math.min(app.meta.t_end ?? 0, Number(t) || 0));
}

/** A full state from /api/state: the tree, the blackboard and the time cursors show it. */
function showState(state) {
  app.shown = { t: state.t, tick: state.tick };
  const n = app.nodes.length;
  for (let id = 0; id < n; id++) {
    app.statuses[id] = state.statuses?.[id] ?? "INVALID";
    app.feedback[id] = state.feedback?.[id] ?? "";
  }
  tree.setState(state);
  app.blackboard = new Map((state.blackboard ?? []).map((r) => [r.key, r]));
  const later = (app.follow && app.sinceFetch) ? app.sinceFetch.filter((m) => m.tick > state.tick) : [];
  app.sinceFetch = null;
  for (const m of later) applyTick(m);
  showTime();
  renderBlackboardNow();
  refreshSelected();
  // following a live run, the stream brings the robot's latest state
  if (app.meta.has_robot && (!app.follow || !scene.line)) fetchRobot(state.t);
  loadEvents();
  writeHash();
}

function showTime() {
  const { t, tick } = app.shown;
  $("scrubber").max = String(app.meta.t_end ?? 0);
  $("scrubber").value = String(t);
  if (document.activeElement !== $("time-input")) $("time-input").value = secs(t);
  $("tick-label").textContent = `tick ${tick} of ${app.meta.n_ticks ?? "?"}, end ${secs(app.meta.t_end)} s`;
  signalPlot.setCursor(t);
  tickPlot.setCursor(t);
  if (!app.follow) signalLegend();
}

let bbFrame = 0;
function renderBlackboardNow() {
  if (bbFrame) return;
  bbFrame = requestAnimationFrame(() => {
    bbFrame = 0;
    renderBlackboard($("bb-table").tBodies[0], app.blackboard.values(), app.shown.t,
      $("bb-filter").value, writerName);
  });
}

function writerName(writer) {
  if (writer === null || writer === undefined) return "";
  const node = app.byUid.get(writer) ?? (typeof writer === "number" ? app.nodes[writer] : null);
  return node ? node.name : String(writer);
}

let selected = null;
function selectNode(id, reveal = false) {
  selected = id;
  tree.select(id, { reveal });
  refreshSelected();
  writeHash();
}

function refreshSelected() {
  const node = selected === null ? null : app.nodes[selected];
  renderNode($("node-details"), node, app.statuses[selected] ?? "INVALID", app.feedback[selected] ?? "", {
    live: app.meta.live && !app.outcome,
    breakpoint: app.breakpoints.get(selected),
    onBreakpoint: setBreakpoint,
    onReveal: (id) => tree.reveal(id),
    onToggle: (id) => tree.toggleCollapse(id),
  });
}

async function setBreakpoint(id, on) {
  try {
    if (on.length) await sendJson("POST", "/api/debug/breakpoints", { node: id, on });
    else await sendJson("DELETE", "/api/debug/breakpoints", null, { node: id });
    await loadBreakpoints();
  } catch (err) { report(err); }
}

async function loadBreakpoints() {
  const r = await getJson("/api/debug/breakpoints");
  // {"breakpoints": {"<node id>": ["FAILURE", ...]}}
  app.breakpoints = new Map(Object.entries(r.breakpoints ?? {}).map(([id, on]) => [Number(id), on]));
  tree.setBreakpoints(app.breakpoints.keys());
}

function loadEvents() {
  const q = { kind: $("ev-kind").value, source: $("ev-source").value, name: $("ev-name").value,
    limit: EVENT_LIMIT };
  if ($("ev-upto").checked) q.t1 = app.shown.t;
  fetchEvents(q);
}

function writeHash() {
  const h = new URLSearchParams();
  if (selected !== null && app.nodes[selected]?.uid) h.set("node", app.nodes[selected].uid);
  if (!app.follow) h.set("t", secs(app.shown.t));
  if (app.signalsOn.size) h.set("signals", [...app.signalsOn].join(","));
  history.replaceState(null, "", "#" + h.toString());
}

function signalMenu() {
  const list = $("sig-list");
  clear(list);
  const names = app.meta.signals ?? [];
  if (!names.length) list.append(el("p", { class: "muted" }, "no signals recorded"));
  names.forEach((name) => {
    const box = el("input", { type: "checkbox", checked: app.signalsOn.has(name) });
    box.addEventListener("change", () => {
      if (box.checked) app.signalsOn.add(name); else app.signalsOn.delete(name);
      loadSignals(signalPlot.t0, signalPlot.t1);
      writeHash();
    });
    list.append(el("label", { title: name }, box, " " + name));
  });
}

const fetchSignals = latestOnly((q) => getJson("/api/signals", q), (r) => {
  signalPlot.setSeries(r.series ?? {});
  signalLegend();
}, report);

function loadSignals(t0, t1) {
  if (!app.signalsOn.size) { signalPlot.setSeries({}); signalLegend(); return; }
  const width = $("sig-canvas").clientWidth || 800;
  fetchSignals({ names: [...app.signalsOn].join(","), t0, t1, max_points: Math.max(200, 2 * width) });
}

function signalLegend() {
  const legend = $("sig-legend");
  clear(legend);
  for (const name of signalPlot.names()) {
    const v = signalPlot.valueAt(name, app.shown.t);
    const item = el("span", {}, `${name} = ${v === null ? "\u2014" : Number(v).toPrecision(5)}`);
    item.style.setProperty("--c", signalPlot.colour(name));
    legend.append(item);
  }
}

const fetchTicks = latestOnly((q) => getJson("/api/ticks", q), (r) => {
  tickPlot.setSeries({ duration_ms: { t: r.t ?? [], v: r.duration_ms ?? [] },
    overruns: { t: r.t ?? [], v: (r.overruns ?? []).map((o) => Number(o) || 0) } }, { overruns: "bars" });
  renderTickSummary($("tick-summary"), r, app.liveStats);
}, report);

function loadTicks(t0, t1) { fetchTicks({ t0, t1 }); }

function onStream(m) {
  app.streamCount += 1;
  if (m.type === "tick") onTick(m);
  else if (m.type === "paused") {
    app.paused = m;
    const node = app.nodes[m.node];
    $("pause-banner").hidden = false;
    $("pause-banner").textContent = `paused before tick ${m.tick + 1} (t = ${secs(m.t)} s)` +
      (node ? `: ${node.name} turned ${m.status}` : "") + (m.reason ? ` \u2014 ${m.reason}` : "");
    if (app.follow) seek({ tick: m.tick }, { follow: true });
  } else if (m.type === "resumed") {
    app.paused = null;
    $("pause-banner").hidden = true;
  } else if (m.type === "finished") {
    app.outcome = m.outcome ?? "finished";
    $("outcome-badge").hidden = false;
    $("outcome-badge").textContent = app.outcome;
    $("outcome-badge").className = `badge ${String(app.outcome).toUpperCase()}`;
    $("debug-controls").hidden = true;
    $("live-badge").hidden = true;
    app.stream?.close(); // nothing follows; no reconnecting to a server that may be gone
    refreshSelected();
  }
}

let lastSlow = 0;
function onTick(m) {
  const began = performance.now();
  app.meta.t_end = Math.max(app.meta.t_end ?? 0, m.t);
  app.meta.n_ticks = Math.max(app.meta.n_ticks ?? 0, (m.tick ?? 0) + 1);
  if (m.stats) app.liveStats = m.stats;
  if (!app.follow) {
    $("scrubber").max = String(app.meta.t_end);
    return;
  }
  if (app.sinceFetch) {
    if (app.sinceFetch.length < 400) app.sinceFetch.push(m);
    return;
  }
  applyTick(m, began);
}

/** Apply one streamed tick to the followed view; `began`: when its handling started [ms]. */
function applyTick(m, began = performance.now()) {
  app.shown = { t: m.t, tick: m.tick };
  for (const [id, status, fb] of m.changes ?? []) {
    if (app.statuses[id] !== status) app.liveLog.push([m.tick, id, status]);
    app.statuses[id] = status;
    app.feedback[id] = fb ?? "";
  }
  if (app.liveLog.length > LIVE_LOG_LIMIT) app.liveLog.splice(0, app.liveLog.length - LIVE_LOG_LIMIT);
  if ((m.changes ?? []).length) {
    tree.applyChanges(m.changes);
    if ((m.changes ?? []).some(([id]) => id === selected)) refreshSelected();
  }
  for (const r of m.blackboard ?? []) app.blackboard.set(r.key, { ...r, t_changed: r.t_changed ?? r.t });
  if ((m.blackboard ?? []).length) renderBlackboardNow();
  for (const [name, v] of Object.entries(m.signals ?? {})) {
    if (Array.isArray(v)) v.forEach((x, i) => { if (app.signalsOn.has(name)) signalPlot.append(`${name}[${i}]`, m.t, x); });
    else if (app.signalsOn.has(name) && typeof v === "number") signalPlot.append(name, m.t, v);
  }
  signalPlot.setRange(app.meta.t0 ?? 0, app.meta.t_end, true);
  if (m.robot) scene.setLine(m.robot);
  showTime();
  if ((m.changes ?? []).length) {
    tree.draw(); // measured: the cost of one live update including the redraw
    const ms = performance.now() - began;
    app.perf.lastUpdateMs = ms;
    app.perf.maxUpdateMs = Math.max(app.perf.maxUpdateMs, ms);
    app.perf.updates += 1;
  }
  if (began - lastSlow > 1000) {
    lastSlow = began;
    loadEvents();
    tickPlot.setRange(app.meta.t0 ?? 0, m.t, true);
    fetchTicks({ t0: Math.max(0, m.t - 30), t1: m.t });
    signalLegend();
  }
}

async function injectButtons() {
  const box = $("inject-buttons");
  clear(box);
  let names;
  try { names = (await getJson("/api/inject")).names ?? []; } catch (err) { report(err); return; }
  if (names.length) box.append(el("span", { class: "muted" }, "inject:"));
  for (const name of names) {
    box.append(el("button", { dataset: { inject: name }, onclick: () =>
      sendJson("POST", "/api/inject", { name, source: "viewer", value: null }).catch(report) }, name));
  }
}

function bindControls() {
  let scrubTimer = 0;
  $("scrubber").addEventListener("input", () => {
    clearTimeout(scrubTimer);
    const t = Number($("scrubber").value);
    scrubTimer = setTimeout(() => seek({ t }, { follow: app.meta.live && t >= app.meta.t_end - 1e-9 }), 15);
  });
  $("time-input").addEventListener("change", () => seek({ t: Number($("time-input").value) }));
  // a step right after a drag acts on the drag's last position, not on a scrub still pending
  $("btn-prev-tick").addEventListener("click", () => { clearTimeout(scrubTimer); seek({ tick: app.shown.tick - 1 }); });
  $("btn-next-tick").addEventListener("click", () => { clearTimeout(scrubTimer); seek({ tick: app.shown.tick + 1 }); });
  $("btn-follow").addEventListener("click", () => seek({ t: app.meta.t_end }, { follow: true }));
  const jump = async (dir) => {
    const change = $("seek-change").value;
    if (change !== "any_failure" && selected === null) { report("select a node to jump to its changes"); return; }
    try {
      const r = await getJson("/api/seek", { from: app.shown.t, node: change === "any_failure" ? null : selected, change, dir });
      if (r.t !== null && r.t !== undefined) seek({ tick: r.tick });
    } catch (err) { report(err); }
  };
  $("btn-seek-back").addEventListener("click", () => jump(-1));
  $("btn-seek-fwd").addEventListener("click", () => jump(1));
  for (const [id, path] of [["btn-pause", "pause"], ["btn-step", "step"], ["btn-resume", "resume"]]) {
    $(id).addEventListener("click", () => sendJson("POST", `/api/debug/${path}`, {}).catch(report));
  }
  $("btn-fit").addEventListener("click", () => tree.fit());
  $("btn-expand").addEventListener("click", () => tree.expandAll());
  $("btn-focus").addEventListener("click", () => tree.focusRunning());
  $("tree-search").addEventListener("change", () => {
    const hits = tree.find($("tree-search").value);
    $("tree-info").textContent = $("tree-search").value ? `${hits.length} found` : "";
    if (hits.length) selectNode(hits[0], true);
  });
  $("bb-filter").addEventListener("input", renderBlackboardNow);
  for (const id of ["ev-kind", "ev-source", "ev-name", "ev-upto"]) $(id).addEventListener("change", loadEvents);
  document.querySelectorAll("#tabs button").forEach((b) => b.addEventListener("click", () => {
    document.querySelectorAll("#tabs button").forEach((o) => o.classList.toggle("active", o === b));
    document.querySelectorAll(".tab").forEach((t) => { t.hidden = t.id !== `tab-${b.dataset.tab}`; });
  }));
  document.addEventListener("keydown", (e) => {
    if (e.target instanceof HTMLInputElement || e.target instanceof HTMLSelectElement) return;
    if (e.key === "ArrowLeft") seek({ tick: app.shown.tick - 1 });
    if (e.key === "ArrowRight") seek({ tick: app.shown.tick + 1 });
  });
}

async function init() {
  bindControls();
  const fetchBegan = performance.now();
  const [meta, treeData] = await Promise.all([getJson("/api/meta"), getJson("/api/tree")]);
  const buildBegan = performance.now();
  app.perf.fetchMs = buildBegan - fetchBegan;
  app.meta = meta;
  app.nodes = [];
  for (const r of treeData.nodes) app.nodes[r.id] = r;
  for (const r of treeData.nodes) if (r.uid) app.byUid.set(r.uid, r);
  app.statuses = app.nodes.map(() => "INVALID");
  app.feedback = app.nodes.map(() => "");
  $("run-name").textContent = `${meta.tree ?? ""}  ${meta.run_dir ?? ""}`;
  document.title = `ambidex: ${meta.tree ?? "viewer"}`;
  tree.setTree(treeData.nodes);
  $("tree-info").textContent = `${treeData.nodes.length} nodes`;
  tree.draw();
  app.perf.buildMs = performance.now() - buildBegan;
  app.perf.loadMs = performance.now() - startedAt;
  const hash = new URLSearchParams(window.location.hash.slice(1));
  const uid = hash.get("node");
  if (uid && app.byUid.has(uid)) selectNode(app.byUid.get(uid).id, true);
  const known = new Set(meta.signals ?? []);
  const wanted = (hash.get("signals") ?? "").split(",").filter((n) => known.has(n));
  const initial = wanted.length ? wanted : (meta.signals ?? []).filter((n) => !n.startsWith("bb:")).slice(0, DEFAULT_SIGNALS);
  initial.forEach((n) => app.signalsOn.add(n));
  signalMenu();
  signalPlot.setRange(meta.t0 ?? 0, meta.t_end ?? 1);
  tickPlot.setRange(meta.t0 ?? 0, meta.t_end ?? 1);
  if (meta.has_robot) scene.setHeader(await getJson("/api/robot"));
  if (meta.live) {
    $("live-badge").hidden = false;
    $("debug-controls").hidden = false;
    await Promise.all([injectButtons(), loadBreakpoints().catch(report)]);
    if (meta.paused && meta.pause) onStream({ type: "paused", ...meta.pause });
    app.stream = openStream(onStream);
  }
  loadSignals(meta.t0 ?? 0, meta.t_end ?? 1);
  loadTicks(meta.t0 ?? 0, meta.t_end ?? 1);
  const t = hash.get("t");
  if (t !== null) seek({ t: Number(t) });
  else if (meta.live) seek({ t: meta.t_end }, { follow: true });
  else seek({ t: meta.t_end });
  app.ready = true;
}

init().catch((err) => {
  report(err);
  $("pause-banner").hidden = false;
  $("pause-banner").textContent = `the viewer could not load: ${err.message ?? err}`;
});
