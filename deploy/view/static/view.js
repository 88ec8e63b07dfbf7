// verifsa view: every panel shows the run as it was at one time T. Live, T follows the newest
// message; for a recorded log, the slider sets T and all panels move together. Events come from
// the server's WebSocket (deploy/view/server.py); each panel's data-t is the time (us) of the
// message it shows.
"use strict";

const $ = (id) => document.getElementById(id);
const KINDS = ["status", "props", "action", "cmd", "arm", "truth", "frame", "reject", "fault", "budget", "beyond", "drift", "contradiction", "a1", "bad", "spoofed"];
let meta = null;
const by = {};            // kind -> events in time order
for (const k of KINDS) by[k] = [];
const propsBySeq = new Map();
let all = [];             // every event, in time order
let T = 0;                // the time shown [us]
let follow = true;        // live: T is the newest event
let t0 = 0;
let playing = null;

function lastBefore(list, t) {       // index of the last event with e.t <= t, -1 if none
  let lo = 0, hi = list.length - 1, ans = -1;
  while (lo <= hi) {
    const mid = (lo + hi) >> 1;
    if (list[mid].t <= t) { ans = mid; lo = mid + 1; } else hi = mid - 1;
  }
  return ans;
}
const at = (k, t) => { const i = lastBefore(by[k], t); return i >= 0 ? by[k][i] : null; };
const secs = (t) => ((t - t0) / 1e6).toFixed(2);
const esc = (s) => String(s).replace(/[&<>"]/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;" }[c]));

function ingest(events) {
  for (const e of events) {
    if (!by[e.k]) continue;
    by[e.k].push(e);
    all.push(e);
    if (e.k === "props") propsBySeq.set(e.seq, e);
  }
  if (!t0 && all.length) t0 = all[0].t;
  if (meta && meta.mode === "live" && all.length > 51000) {   // as the server: the last 50 000 events
    const cut = all[all.length - 50000].t;
    all = all.slice(-50000);
    for (const k of KINDS) by[k] = by[k].filter((e) => e.t >= cut);
  }
}

// --- the diagram -----------------------------------------------------------------------------
let nodes = {};           // state id -> <g class="node">
let edgeEls = [];         // [{el, info}]
function setupDiagram() {
  $("diagram").innerHTML = meta.svg.replace(/^[\s\S]*?(<svg)/, "$1");
  for (const g of $("diagram").querySelectorAll("g.node")) {
    const title = g.querySelector("title");
    const m = title && /^s(\d+)$/.exec(title.textContent.trim());
    if (m) { nodes[+m[1]] = g; g.dataset.state = meta.states[+m[1]].name; }
  }
  for (const [id, info] of Object.entries(meta.svg_edges)) {
    const el = $("diagram").querySelector(`g.edge#${id}`);
    if (el) edgeEls.push({ el, info });
  }
}

function renderDiagram(st, act) {
  for (const g of Object.values(nodes)) g.classList.remove("current", "unc", "blocked");
  for (const { el } of edgeEls) el.classList.remove("taken", "taken-unc");
  // the state by the executor's latest word: its status (5 Hz and on every mode change) or,
  // when newer, its latest decision (a step without an action changes no mode)
  const byAct = act && (!st || act.t >= st.t);
  const q = byAct ? act.to : (st ? st.state : meta.initial);
  const stateT = byAct ? act.t : (st ? st.t : "");
  if (act && act.from !== q) act = null;   // the latest decision was made in another state
  if (nodes[q]) {
    nodes[q].classList.add("current");
    if (act && act.kind === "UNC") nodes[q].classList.add("unc");
    if (act && act.kind === "BLOCKED") nodes[q].classList.add("blocked");
  }
  $("state-name").textContent = meta.states[q] ? meta.states[q].name : `?${q}`;
  $("exec-mode").textContent = st ? st.mode_name : "no status yet";
  $("state").dataset.t = stateT;
  const take = lastTake(T);
  if (take) {
    for (const { el, info } of edgeEls)
      if (!info.start && !info.unc && info.src === take.from && info.k === take.edge) el.classList.add("taken");
  }
  if (act && act.kind === "UNC") {
    for (const { el, info } of edgeEls) if (info.unc && info.src === act.from) el.classList.add("taken-unc");
  }
  const halt = $("halt");
  halt.className = "halt";
  if (st && st.mode_name === "FAULT") {
    halt.hidden = false; halt.classList.add("fault");
    halt.textContent = `FAULT: ${st.fault || "(no reason)"}`;
  } else if (st && st.mode_name === "BUDGET") {
    halt.hidden = false; halt.classList.add("fault");
    halt.textContent = `BUDGET: ${st.fault || "N_crit at the budget"}; the guarantee's budget is spent, does nothing`;
  } else if (st && st.mode_name === "DRIFT") {
    halt.hidden = false; halt.classList.add("fault");
    halt.textContent = `DRIFT: ${st.fault || "the drift monitor fired"}; perception no longer looks like its calibration, does nothing until a person restarts it`;
  } else if (act && act.kind === "UNC") {
    halt.hidden = false;
    halt.textContent = `HALT (uncertain) at ${act.from_name}: ${uncertainText(act)}; stays, does nothing`;
  } else if (act && act.kind === "BLOCKED") {
    halt.hidden = false; halt.classList.add("blocked");
    halt.textContent = `BLOCKED at ${act.from_name}: no guard holds; stays`;
  } else if (st && st.mode_name === "STALE") {
    halt.hidden = false;
    halt.textContent = "HALT (stale): no fresh propositions; stays, does nothing";
  } else halt.hidden = true;
}

function lastTake(t) {
  for (let i = lastBefore(by.action, t); i >= 0; i--) if (by.action[i].kind === "TAKE") return by.action[i];
  return null;
}

function uncertainText(act) {
  const p = propsBySeq.get(act.props_seq);
  const reads = (meta.states[act.from] || { reads: [] }).reads;
  if (!p) return `props #${act.props_seq}`;
  const u = reads.filter((name) => p.values[meta.props.indexOf(name)] === "U");
  // none of them U: the executor found the props older than its stale limit (decided as all U)
  return (u.length ? u.map((n) => `${n} = U`).join(", ") : `props #${p.seq} too old (stale: all U)`);
}

// --- the other panels -------------------------------------------------------------------------
function renderProps(p, truth) {
  const th = meta.thresholds;
  const rows = meta.props.map((name, k) => {
    const v = p ? p.values[k] : "U", s = p ? p.scores[k] : null;
    const tv = truth ? truth.values[k] : "";
    return `<tr data-prop="${esc(name)}"><td>${esc(name)}</td><td class="v ${v}">${v}</td>` +
      `<td>${s === null ? "–" : s.toFixed(2)}</td>` +
      `<td><div class="bar" style="--f:${th.f * 100}%;--t:${th.t * 100}%;--s:${(s || 0) * 100}%"><i></i></div></td>` +
      `<td>${tv}</td></tr>`;
  });
  $("props").querySelector("tbody").innerHTML = rows.join("");
  $("props").dataset.t = p ? p.t : "";
  $("thresholds").textContent = `T if score ≥ t = ${th.t}, F if ≤ f = ${th.f}, else U (${th.from})` +
    (p ? ` · props #${p.seq}` : "");
}

function dl(pairs) { return "<dl>" + pairs.map(([k, v]) => `<dt>${esc(k)}</dt><dd>${esc(v)}</dd>`).join("") + "</dl>"; }

function renderBound(st) {
  $("bound").dataset.t = st ? st.t : "";
  if (!st) { $("bound").innerHTML = "no executor status yet"; return; }
  const rej = Object.keys(st).filter((k) => k.startsWith("rej_")).map((k) => `${k.slice(4)} ${st[k]}`).join(", ");
  $("bound").innerHTML = dl([
    ["N (certain evaluations)", st.n_certain],
    ["N_crit (critical ones) of the budget", `${st.n_crit} of ${st.budget}`
      + (st.beyond_guarantee ? " BEYOND THE GUARANTEE (on_budget: warn)" : "")],
    ["running bound p^N_crit", Number(st.bound).toFixed(4)],
    ["drift monitor", !(st.drift_h > 0) ? "off (no per-prop calibration)"
      : (st.drift ? `FIRED: ${st.fault}` : "watching") + ` (threshold ${Number(st.drift_h).toFixed(2)}; effect checks `
        + `${st.effect_checks}, contradicted ${st.contradictions})`],
    ["p_min", Number(st.p_min).toFixed(4)], ["verified table", st.verified ? "yes" : "NO"],
    ["decisions", `${st.decisions} (uncertain ${st.unc_steps}, blocked ${st.blocked})`],
    ["actions", st.actions], ["props received", st.received],
    ["rejected", `${st.rejected} (${rej})`], ["stale", st.stale],
  ]);
}

function renderArm(cmd, arm) {
  $("arm").dataset.t = Math.max(cmd ? cmd.t : 0, arm ? arm.t : 0) || "";
  $("arm").innerHTML = dl([
    ["command", cmd ? `#${cmd.seq} ${cmd.name} (timeout ${cmd.timeout_ms} ms) at ${secs(cmd.t)} s` : "none yet"],
    ["status", arm ? `${arm.state} for #${arm.seq}` + (arm.error ? ` error ${arm.error}: ${arm.reason}` : "") : "none yet"],
  ]);
}

const camImgs = {};
function renderCams(t) {
  const cams = [...new Set(by.frame.map((f) => f.cam))].sort();
  let newest = 0;
  for (const cam of cams) {
    let f = null;
    for (let i = lastBefore(by.frame, t); i >= 0; i--) if (by.frame[i].cam === cam) { f = by.frame[i]; break; }
    if (!f) continue;
    newest = Math.max(newest, f.t);
    if (!camImgs[cam]) {
      const fig = document.createElement("figure");
      fig.innerHTML = `<img alt="camera ${esc(cam)}" data-cam="${esc(cam)}"><figcaption></figcaption>`;
      $("cams").appendChild(fig);
      camImgs[cam] = fig;
    }
    const img = camImgs[cam].querySelector("img");
    if (img.dataset.id !== String(f.id)) {
      img.dataset.id = f.id; img.dataset.t = f.t;
      img.src = `/frame/${f.id}.jpg?t=${f.t}`;
      camImgs[cam].querySelector("figcaption").textContent = `${cam} frame #${f.seq} at ${secs(f.t)} s`;
    }
  }
  $("cams").dataset.t = newest || "";
}

function logRow(e) {
  switch (e.k) {
    case "action":
      if (e.kind === "UNC") return ["unc", `halt (uncertain) at ${e.from_name}: ${uncertainText(e)}`];
      if (e.kind === "BLOCKED") return ["blocked", `blocked at ${e.from_name}: no guard holds`];
      if (e.action !== "noop") return ["action", `action ${e.action}: ${e.from_name} -> ${e.to_name}`];
      if (e.from !== e.to) return ["action", `step ${e.from_name} -> ${e.to_name} (no action)`];
      return null;
    case "reject":   // rej_old is the protocol working (captured before the action finished), not bad input
      return e.reason === "old" ? ["old", `dropped ${e.n} captured before the action finished, ${e.total} so far`]
        : ["reject", `rejected ${e.n} (${e.reason}), ${e.total} so far`];
    case "fault": return ["fault", `FAULT: ${e.reason || "(no reason)"}`];
    case "budget": return ["fault", `BUDGET: ${e.reason || "N_crit at the budget"} (not taken; nothing acts any more)`];
    case "drift": return ["fault", `DRIFT: ${e.signal} of ${e.prop} at decision ${e.at_decision}: ${e.reason}` +
      (e.halted ? " (nothing acts until restart)" : " (on_drift: warn, goes on)")];
    case "contradiction": return ["a1", `effect contradicted: after ${e.action}, ${e.prop} (${e.total} so far)`];
    case "beyond": return ["fault", `beyond the guarantee: N_crit ${e.n_crit} > budget ${e.budget} (on_budget: warn, goes on)`];
    case "a1": return ["a1", `A1 violation: ${e.prop} = ${e.value} acted on, truth ${e.truth} (props #${e.props_seq})`];
    case "bad": return ["bad", `undecodable ${e.channel}: ${e.error}`];
    // a message whose tag the server found missing or wrong: never shown as what it claims
    case "spoofed": return ["spoofed", `not authentic, not shown: ${e.channel} from sender ${e.sender} (${e.why}), ${e.n} so far`];
    case "arm": return e.state === "FAILED" ? ["fault", `arm FAILED #${e.seq}: ${e.reason}`] : null;
    case "truth": return null;
    default: return null;
  }
}

let simRows = [];   // sim events (nevents changes), derived once per truth event
function simEvents() {
  simRows = [];
  let n = -1;
  for (const e of by.truth) { if (e.nevents !== n && e.event) simRows.push(e); n = e.nevents; }
}

function renderLog(t) {
  const rows = [];
  const end = lastBefore(all, t);
  for (let i = end; i >= 0 && rows.length < 300; i--) {
    const e = all[i];
    const r = logRow(e);
    if (r) rows.push([e.t, r[0], r[1]]);
  }
  for (const e of simRows) if (e.t <= t) rows.push([e.t, "sim", `sim: ${e.event}`]);
  rows.sort((a, b) => a[0] - b[0]);
  const shown = rows.slice(-300);
  $("log").innerHTML = shown.map(([tt, cls, text]) => `<li class="${cls}" data-t="${tt}">[${secs(tt)} s] ${esc(text)}</li>`).join("");
  $("log").dataset.t = shown.length ? shown[shown.length - 1][0] : "";
  $("log").scrollTop = $("log").scrollHeight;
}

function render() {
  if (!meta) return;
  if (follow && all.length) T = all[all.length - 1].t;
  simEvents();
  const st = at("status", T), act = at("action", T);
  renderDiagram(st, act);
  renderProps(at("props", T), at("truth", T));
  renderBound(st);
  renderArm(at("cmd", T), at("arm", T));
  renderCams(T);
  renderLog(T);
  $("clock").textContent = all.length ? `t = ${secs(T)} s` : "t = –";
  $("clock").dataset.t = all.length ? T : "";
  if (meta.mode === "replay") $("slider").value = T;
}

let pending = false;
function schedule() { if (!pending) { pending = true; requestAnimationFrame(() => { pending = false; render(); }); } }

// --- replay controls --------------------------------------------------------------------------
function seek(t) { follow = false; T = t; render(); }
function nextWhere(pred, dir = 1) {
  const list = all.filter(pred);
  if (dir > 0) { const e = list.find((x) => x.t > T); if (e) seek(e.t); }
  else { const e = [...list].reverse().find((x) => x.t < T); if (e) seek(e.t); }
}
function setupReplay() {
  $("replay").hidden = false;
  const s = $("slider");
  s.min = meta.span[0]; s.max = meta.span[1]; s.step = "any";
  follow = false; T = meta.span[0];
  s.addEventListener("input", () => seek(Number(s.value)));
  $("next-halt").onclick = () => nextWhere((e) => e.k === "action" && e.kind === "UNC");
  $("prev-halt").onclick = () => nextWhere((e) => e.k === "action" && e.kind === "UNC", -1);
  $("next-action").onclick = () => nextWhere((e) => e.k === "action" && e.action !== "noop");
  $("next-a1").onclick = () => nextWhere((e) => e.k === "a1");
  $("play").onclick = () => {
    if (playing) { clearInterval(playing); playing = null; $("play").textContent = "▶"; return; }
    $("play").textContent = "❚❚";
    playing = setInterval(() => {
      if (T >= meta.span[1]) { clearInterval(playing); playing = null; $("play").textContent = "▶"; return; }
      seek(Math.min(meta.span[1], T + 100000));
    }, 100);
  };
}

async function start() {
  meta = await (await fetch("/meta.json")).json();
  $("task").textContent = meta.task;
  $("mode-badge").textContent = meta.mode === "live" ? "LIVE" : "REPLAY";
  $("mode-badge").classList.toggle("live", meta.mode === "live");
  $("auth-badge").textContent = meta.auth ? "tags checked" : "TAGS NOT CHECKED (no key)";
  $("auth-badge").classList.toggle("unchecked", !meta.auth);
  setupDiagram();
  if (meta.mode === "replay") setupReplay();
  const ws = new WebSocket(`ws://${location.host}/ws`);
  ws.onopen = () => { $("conn").textContent = meta.mode === "live" ? "receiving" : "log loaded"; };
  ws.onclose = () => { $("conn").textContent = meta.mode === "live" ? "run ended (server closed)" : "server closed"; };
  ws.onmessage = (m) => {
    const msg = JSON.parse(m.data);
    ingest(msg.events);
    if (msg.initial && meta.mode === "replay") { T = meta.span[0]; }
    schedule();
  };
  render();
}
start();
