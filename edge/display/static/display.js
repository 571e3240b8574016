// gesturelink operator display: one page, no framework, no build step. It reads /api/config once and then
// /api/stream (server-sent events, one JSON snapshot per message) and draws: per station the hand, the model's
// probabilities and gesture, the grammar state, liveliness and heartbeat; the cell's twin, holds, refusals, events,
// and the legend. Every element a test reads has an id or a data-station attribute.
"use strict";

const EDGES = [[0, 1], [1, 2], [2, 3], [0, 4], [4, 5], [5, 6], [6, 7], [0, 8], [8, 9], [9, 10], [10, 11],
  [0, 12], [12, 13], [13, 14], [14, 15], [0, 16], [16, 17], [17, 18], [18, 19]];  // edge.skeleton.EDGES
const params = new URLSearchParams(location.search);
const onlyStation = params.get("station");  // ?station=s1: one station's page
let CONFIG = null;
const views = {};  // canvas id -> {yaw, pitch}: each 3-D view turns on its own

// ---- a small orthographic 3-D view ---------------------------------------------------------------------------------

function viewOf(canvas, yaw, pitch) {
  if (!views[canvas.id || canvas.dataset.key]) {
    const v = views[canvas.id || canvas.dataset.key] = {yaw, pitch};
    let drag = null;
    canvas.addEventListener("pointerdown", e => { drag = [e.clientX, e.clientY]; canvas.setPointerCapture(e.pointerId); });
    canvas.addEventListener("pointerup", () => { drag = null; });
    canvas.addEventListener("pointermove", e => {
      if (!drag) return;
      v.yaw += (e.clientX - drag[0]) * 0.01;
      v.pitch = Math.max(-1.5, Math.min(1.5, v.pitch + (e.clientY - drag[1]) * 0.01));
      drag = [e.clientX, e.clientY];
    });
  }
  return views[canvas.id || canvas.dataset.key];
}

// p = [right, up, depth] -> [screen x, screen y, depth after rotation]
function project(p, c, v, scale, w, h) {
  const x = p[0] - c[0], y = p[1] - c[1], z = p[2] - c[2];
  const cy = Math.cos(v.yaw), sy = Math.sin(v.yaw), cp = Math.cos(v.pitch), sp = Math.sin(v.pitch);
  const x1 = cy * x + sy * z, z1 = -sy * x + cy * z;
  const y2 = cp * y - sp * z1, z2 = sp * y + cp * z1;
  return [w / 2 + x1 * scale, h / 2 - y2 * scale, z2];
}

function handPoints(flat) {  // 60 numbers, mm, sensor frame (x right, y up, z towards the operator)
  const pts = [];
  for (let i = 0; i < flat.length; i += 3) pts.push([flat[i], flat[i + 1], flat[i + 2]]);
  return pts;
}

function drawSkeleton(ctx, pts, c, v, scale, w, h, colour, width) {
  const s = pts.map(p => project(p, c, v, scale, w, h));
  ctx.strokeStyle = colour; ctx.lineWidth = width; ctx.lineCap = "round";
  for (const [a, b] of EDGES) { ctx.beginPath(); ctx.moveTo(s[a][0], s[a][1]); ctx.lineTo(s[b][0], s[b][1]); ctx.stroke(); }
  ctx.fillStyle = colour;
  for (const q of s) { ctx.beginPath(); ctx.arc(q[0], q[1], width * 0.9, 0, 7); ctx.fill(); }
}

function drawHand(canvas, flat, text) {
  const ctx = canvas.getContext("2d"), w = canvas.width, h = canvas.height;
  ctx.clearRect(0, 0, w, h);
  const v = viewOf(canvas, 0.0, 0.0);
  if (!flat) return;
  const pts = handPoints(flat);
  const centre = [0, 1, 2].map(i => pts.reduce((s, p) => s + p[i], 0) / pts.length);
  drawSkeleton(ctx, pts, centre, v, Math.min(w, h) / 170, w, h, "#e8ebef", 3);
}

function drawLegendPicture(canvas, item) {
  const ctx = canvas.getContext("2d"), w = canvas.width, h = canvas.height;
  // a static sign: its middle pose; a moving one: where it starts (dim) and ends (bright), with its paths
  const all_poses = item.poses_mm.map(handPoints);
  const poses = item.category === "static" ? [all_poses[Math.floor(all_poses.length / 2)]] : [all_poses[0], all_poses[all_poses.length - 1]];
  const all = all_poses.flat().concat(item.palm_path_mm, item.tip_path_mm);
  const lo = [0, 1, 2].map(i => Math.min(...all.map(p => p[i]))), hi = [0, 1, 2].map(i => Math.max(...all.map(p => p[i])));
  const c = lo.map((l, i) => (l + hi[i]) / 2);
  const scale = 0.85 * Math.min(w / (hi[0] - lo[0]), h / (hi[1] - lo[1]));
  const v = {yaw: 0, pitch: 0};
  ctx.clearRect(0, 0, w, h);
  poses.forEach((pose, i) => {
    const t = poses.length > 1 ? i / (poses.length - 1) : 1;
    drawSkeleton(ctx, pose, c, v, scale, w, h, `rgb(${Math.round(80 + 175 * t)},${Math.round(160 - 60 * t)},${Math.round(255 - 200 * t)})`, 1.5);
  });
  for (const [path, colour] of item.category === "static" ? [] : [[item.palm_path_mm, "#f0b429"], [item.tip_path_mm, "#3fbf6f"]]) {
    ctx.strokeStyle = colour; ctx.lineWidth = 1.5; ctx.beginPath();
    path.forEach((p, i) => { const q = project(p, c, v, scale, w, h); i ? ctx.lineTo(q[0], q[1]) : ctx.moveTo(q[0], q[1]); });
    ctx.stroke();
  }
}

// ---- the twin: the bench, the rack, the zones and the arm, from the layout and the cobot's joints -------------------

function world(p) { return [p[1], p[2], p[0]]; }  // world (x, y, z up) seen from the operators' side: right = +y

function drawTwin(canvas, cobot) {
  const L = CONFIG.layout, ctx = canvas.getContext("2d"), w = canvas.width, h = canvas.height;
  const v = viewOf(canvas, -0.5, 0.45), c = world([-0.2, 0.0, 0.85]), scale = 230;
  const P = p => project(world(p), c, v, scale, w, h);
  ctx.clearRect(0, 0, w, h);
  const z = L.bench_z, bx = L.bench.x, by = L.bench.y;
  poly(ctx, [[bx[0], by[0], z], [bx[1], by[0], z], [bx[1], by[1], z], [bx[0], by[1], z]].map(P), "#3a3128", "#5a4a3a");
  const hz = L.zone_half_m;
  for (const [sid, [x, y]] of Object.entries(L.stations)) {
    poly(ctx, [[x - hz, y - hz, z], [x + hz, y - hz, z], [x + hz, y + hz, z], [x - hz, y + hz, z]].map(P), "#4a3a10", "#f0b429");
    const q = P([x + hz + 0.03, y, z]); ctx.fillStyle = "#f0b429"; ctx.font = "12px sans-serif"; ctx.fillText(sid, q[0], q[1]);
  }
  const arm = cobot && cobot.arm;
  const tcp = arm ? arm[arm.length - 1] : null;
  for (const [n, slot] of Object.entries(L.slots)) {
    const tool = L.tools[n], at = cobot ? cobot.tool_at[n] : "slot";
    let base = slot;
    if (at === "gripper" && tcp) base = [tcp[0], tcp[1], tcp[2] - tool.height_m / 2];
    else if (L.stations[at]) base = L.stations[at];
    else if (at !== "slot") continue;  // "bench": somewhere the twin cannot say; the tools line says so
    const a = P(base), b = P([base[0], base[1], base[2] + tool.height_m]);
    ctx.strokeStyle = `rgb(${tool.rgb.join(",")})`; ctx.lineWidth = 7; ctx.lineCap = "butt";
    ctx.beginPath(); ctx.moveTo(a[0], a[1]); ctx.lineTo(b[0], b[1]); ctx.stroke();
  }
  if (arm) {
    const s = arm.map(P);
    ctx.strokeStyle = cobot.mode === "holding" ? "#ef4e4e" : "#e8ebef"; ctx.lineWidth = 6; ctx.lineCap = "round";
    ctx.beginPath(); s.forEach((q, i) => i ? ctx.lineTo(q[0], q[1]) : ctx.moveTo(q[0], q[1])); ctx.stroke();
    ctx.fillStyle = "#4ea8ef"; for (const q of s) { ctx.beginPath(); ctx.arc(q[0], q[1], 4, 0, 7); ctx.fill(); }
  }
}

function poly(ctx, pts, fill, stroke) {
  ctx.beginPath(); pts.forEach((q, i) => i ? ctx.lineTo(q[0], q[1]) : ctx.moveTo(q[0], q[1])); ctx.closePath();
  ctx.fillStyle = fill; ctx.fill(); ctx.strokeStyle = stroke; ctx.lineWidth = 1; ctx.stroke();
}

// ---- the page ------------------------------------------------------------------------------------------------------

function el(tag, cls, text) { const e = document.createElement(tag); if (cls) e.className = cls; if (text != null) e.textContent = text; return e; }

function stationCard(sid) {
  let card = document.querySelector(`.station[data-station="${sid}"]`);
  if (card) return card;
  card = document.getElementById("station-template").content.firstElementChild.cloneNode(true);
  card.dataset.station = sid;
  card.id = `station-${sid}`;
  card.querySelector(".sid").textContent = sid;
  card.querySelector("canvas.hand").id = `hand-${sid}`;
  for (const part of ["gesture", "sensor", "grammar", "recent", "alive", "heartbeat", "probs"]) card.querySelector(`.${part}`).id = `${part}-${sid}`;
  const probs = card.querySelector(".probs");
  CONFIG.classes.forEach((name, i) => {
    probs.append(el("span", null, name));
    const bar = el("div", "bar"); bar.append(el("i")); const t = CONFIG.thresholds && CONFIG.thresholds[i];
    if (t != null && name !== "NO_GESTURE") { const b = el("b"); b.style.left = `${100 * t}%`; b.title = `threshold ${t.toFixed(2)}`; bar.append(b); }
    probs.append(bar, el("span", "pv", ""));
  });
  if (CONFIG.keyboard) {
    const keys = card.querySelector(".keys"); keys.hidden = false;
    for (const [k, what] of [["1", "tool 1"], ["2", "tool 2"], ["3", "tool 3"], ["4", "tool 4"], ["g", "fetch"], ["e", "return"], ["d", "cancel"], ["x", "HOLD"], ["o", "resume"]]) {
      const b = el("button", null, `${k}: ${what}`); b.dataset.key = k;
      b.onclick = () => press(sid, k, card); keys.append(b);
    }
    keys.append(el("span", "keyline"));
  }
  document.getElementById("stations").append(card);
  return card;
}

// The keyboard's login: the token from the URL the display printed (#token=...), kept for this tab only and taken
// out of the address bar; asked for once when the page was opened without it.
function keyToken(ask = true) {
  const given = new URLSearchParams(location.hash.slice(1)).get("token");
  if (given) { sessionStorage.setItem("gesturelink-token", given); history.replaceState(null, "", location.pathname + location.search); }
  let token = sessionStorage.getItem("gesturelink-token");
  if (!token && ask) { token = prompt("The display's keyboard token (printed when the display started):") || ""; if (token) sessionStorage.setItem("gesturelink-token", token); }
  return token;
}

async function press(sid, key, card) {
  const r = await fetch("/api/keys", {method: "POST", headers: {"Content-Type": "application/json", "Authorization": `Bearer ${keyToken()}`}, body: JSON.stringify({station: sid, key})});
  const body = await r.json();
  if (r.status === 401) sessionStorage.removeItem("gesturelink-token");  // asked again on the next key
  card.querySelector(".keyline").textContent = body.sent === false && body.error ? `refused: ${body.error}` : body.line || body.error;
}

function showStation(sid, st) {
  const card = stationCard(sid);
  const alive = card.querySelector(".alive");
  alive.textContent = st.alive === true ? "● alive" : st.alive === false ? "● gone" : "● never seen";
  alive.className = `alive ${st.alive ? "yes" : "no"}`;
  const hb = card.querySelector(".heartbeat");
  if (!st.heartbeat) { hb.textContent = "no heartbeat"; hb.className = "heartbeat"; }
  else {
    const ms = Math.round(1000 * st.heartbeat.age_s);
    hb.textContent = st.heartbeat.silent ? `heartbeat silent ${ms} ms` : `heartbeat ${ms} ms ago`;
    hb.className = `heartbeat ${st.heartbeat.silent ? "silent" : ""}`;
  }
  const sensor = card.querySelector(".sensor");
  sensor.textContent = st.sensor === "hand" ? "hand" : st.sensor;
  sensor.className = `sensor ${st.sensor.replace(" ", "-")}`;
  drawHand(card.querySelector("canvas.hand"), st.hand_mm);
  const g = card.querySelector(".gesture");
  if (st.gesture) {
    g.querySelector(".label").textContent = st.gesture.label;
    g.querySelector(".score").textContent = `${st.gesture.score.toFixed(2)} ≥ ${st.gesture.threshold.toFixed(2)} · #${st.gesture.seq} · ${st.gesture.age_s.toFixed(0)} s ago`;
    g.classList.toggle("old", st.gesture.age_s > 3);
  }
  card.querySelector(".recent").textContent = st.recent.length ? `recognised: ${st.recent.join(" → ")}` : "";
  const probs = st.probabilities, rows = card.querySelectorAll(".probs .bar"), vals = card.querySelectorAll(".probs .pv");
  rows.forEach((bar, i) => {
    const p = probs ? probs[i] : 0, t = CONFIG.thresholds ? CONFIG.thresholds[i] : 1;
    const fill = bar.querySelector("i"); fill.style.width = `${100 * p}%`;
    fill.classList.toggle("over", CONFIG.classes[i] !== "NO_GESTURE" && p >= t);
    vals[i].textContent = probs ? p.toFixed(2) : "";
  });
  card.querySelector(".grammar").textContent = st.grammar;
}

function show(snap) {
  document.getElementById("cell").textContent = snap.cell;
  for (const [sid, st] of Object.entries(snap.stations)) if (!onlyStation || sid === onlyStation) showStation(sid, st);
  const [cid, cobot] = Object.entries(snap.cobots)[0] || [null, null];
  const mode = document.getElementById("cobot-mode");
  mode.textContent = cobot ? `${cid} ${cobot.mode}` : "no cobot yet";
  mode.className = `mode ${cobot ? cobot.mode : ""}`;
  document.getElementById("cobot-task").textContent = cobot ? (cobot.task ? `task: ${cobot.task}` : "no task") + (cobot.queued ? ` (+${cobot.queued} queued)` : "") : "";
  drawTwin(document.getElementById("twin"), cobot);
  document.getElementById("command").textContent = snap.command ? `last command: ${snap.command.text} (${snap.command.origin}, ${snap.command.age_s.toFixed(0)} s ago)` : "no command yet";
  const holds = document.getElementById("holds"); holds.replaceChildren();
  if (cobot) for (const [sid, why] of Object.entries(cobot.holds)) {
    const reason = [...snap.events].find(e => e.event === "held" && e.station === sid);
    holds.append(el("div", "hold", `HELD: ${reason && reason.reason ? reason.reason : why === "lost" ? `station ${sid} lost` : `${why} from ${sid}`}`));
  }
  document.getElementById("tools").textContent = cobot ? "tools: " + Object.entries(cobot.tool_at).map(([n, at]) => `${n} ${at}`).join(", ") : "";
  const ref = document.getElementById("refusals"); ref.replaceChildren();
  for (const r of snap.refusals.slice(0, 3)) ref.append(el("div", "refusal", `refused${r.station ? ` (${r.station})` : ""}: ${r.text}`));
  const events = document.getElementById("events"); events.replaceChildren();
  for (const e of snap.events.slice(0, 14)) events.append(el("li", e.event, `${e.age_s.toFixed(0).padStart(3)} s  ${e.text}`));
}

function legend() {
  const box = document.getElementById("legend");
  for (const item of CONFIG.legend) {
    const fig = el("figure"); const c = el("canvas"); c.width = 120; c.height = 90; c.dataset.key = `legend-${item.label}`;
    fig.append(c, el("b", null, item.label), el("span", null, item.does)); box.append(fig);
    drawLegendPicture(c, item);
  }
}

async function main() {
  CONFIG = await (await fetch("/api/config")).json();
  if (CONFIG.keyboard) keyToken(false);  // first: the token leaves the address bar at once
  for (const sid of CONFIG.stations) if (!onlyStation || sid === onlyStation) stationCard(sid);
  legend();
  const link = document.getElementById("link");
  const source = new EventSource("/api/stream");
  source.onopen = () => { link.textContent = "live"; link.className = "link up"; };
  source.onerror = () => { link.textContent = "display server lost: reconnecting…"; link.className = "link down"; };
  source.onmessage = m => show(JSON.parse(m.data));
}

main();
