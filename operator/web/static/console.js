// zenswarm web console: paints the scene the server streams (server-sent events) and sends the
// operator's edits as the CLI's acknowledged density edits (POST /api/density). No build step.
// Looking back (and a replay) paints past scenes instead (GET /api/scene?t=), the page moving the playhead.

const token = new URLSearchParams(location.search).get("token") || "";
const $ = (id) => document.getElementById(id);
const map = $("map"), ctx = map.getContext("2d");
const chart = $("chart"), cctx = chart.getContext("2d");
const stick = $("stick"), sctx = stick.getContext("2d");

let scene = null;          // the last scene from the server
let selected = null;       // name of the selected density component
let drag = null;           // {name, x, y, moved}
let view = null;           // world <-> pixel mapping of the last paint
let zoom = {k: 1, tx: 0, ty: 0};   // the operator's zoom and pan on top of the fitted map (pixels)
const pointers = new Map();        // touches (and the mouse) on the map: id -> [clientX, clientY]
let gesture = null;                // two fingers: {b: base point under their centre, d0, k0}
// live: paint the stream; past: paint the scene at playback.t (looking back, or a replay)
const playback = {mode: "live", t: null, playing: false, speed: 1, from: 0, to: 0, replay: false,
                  fetching: false, wanted: null, lastTick: null, at: null};
const heatCanvas = document.createElement("canvas");

// ---- the API ------------------------------------------------------------------------------------
async function post(path, body) {
  const r = await fetch(path, {method: "POST", headers: {"Content-Type": "application/json", "X-Zenswarm-Token": token},
                               body: JSON.stringify(body)});
  const data = await r.json().catch(() => ({error: `HTTP ${r.status}`}));
  return r.ok ? data : {accepted: false, reason: data.error || `HTTP ${r.status}`, t: null};
}

function densityEdit(body) {
  if (playback.mode !== "live") {   // the panel's buttons and the Delete key, while looking back
    const reply = {accepted: false, reason: playback.replay ? "a replay takes no edits" : "looking back: return to live to edit"};
    logEdit(body, reply);
    return Promise.resolve(reply);
  }
  return post("/api/density", body).then((reply) => { logEdit(body, reply); return reply; });
}

function logEdit(body, reply) {
  const li = document.createElement("li");
  li.className = reply.accepted ? "ok" : "bad";
  const what = `${body.op} ${body.name}` + (body.mean ? ` (${body.mean.map((v) => v.toFixed(2)).join(", ")})` : "")
    + (body.op === "weight" ? ` → ${body.weight}` : "");
  li.innerHTML = `<span class="what"></span><br>`;
  li.querySelector(".what").textContent = what;
  li.append(reply.accepted ? `accepted: v${reply.version}, in force from t = ${reply.t.toFixed(2)} s`
                           : `refused: ${reply.reason}`);
  $("edits").prepend(li);
}

// ---- world <-> pixels ---------------------------------------------------------------------------
function fit(world) {
  const dpr = window.devicePixelRatio || 1;
  const w = map.clientWidth, h = map.clientHeight;
  if (map.width !== Math.round(w * dpr) || map.height !== Math.round(h * dpr)) {
    map.width = Math.round(w * dpr); map.height = Math.round(h * dpr);
  }
  const [x0, x1, y0, y1] = world.window, m = 24;
  const s0 = Math.min((w - 2 * m) / (x1 - x0), (h - 2 * m) / (y1 - y0));
  const ox = (w - s0 * (x1 - x0)) / 2, oy = (h - s0 * (y1 - y0)) / 2;
  const {k, tx, ty} = zoom, s = s0 * k;     // fitted, then the operator's zoom k and pan (tx, ty)
  return {dpr, s, x0, y1, w, h,
          px: (x, y) => [k * (ox + (x - x0) * s0) + tx, k * (oy + (y1 - y) * s0) + ty],
          world: (u, v) => [x0 + ((u - tx) / k - ox) / s0, y1 - ((v - ty) / k - oy) / s0]};
}

function eventWorld(ev) {
  const r = map.getBoundingClientRect();
  return view.world(ev.clientX - r.left, ev.clientY - r.top);
}

// for scripts and tests: where on the page a world point is drawn
window.zenswarmConsole = {
  pagePoint(x, y) {
    const r = map.getBoundingClientRect(), [u, v] = view.px(x, y);
    return [r.left + u, r.top + v];
  },
  worldPoint(u, v) {
    const r = map.getBoundingClientRect();
    return view.world(u - r.left, v - r.top);
  },
  ready: () => scene !== null && view !== null,
  zoom: () => ({...zoom}),
  playback: () => ({mode: playback.mode, t: playback.t, playing: playback.playing, speed: playback.speed,
                    from: playback.from, to: playback.to, replay: playback.replay}),
  shown: () => scene && {t: scene.state.t, version: scene.state.density_version,
                          robots: scene.state.robots, timeline: scene.timeline,
                          density: scene.state.density.map((c) => ({name: c.name, mean_now: c.mean_now}))},
};

// ---- colours ------------------------------------------------------------------------------------
const STOPS = [[0, [13, 8, 35]], [0.25, [59, 15, 112]], [0.5, [140, 41, 129]], [0.75, [222, 73, 104]],
               [0.9, [254, 159, 109]], [1, [252, 253, 191]]];          // magma-like
const LUT = Array.from({length: 256}, (_, i) => {
  const t = i / 255; let k = 0;
  while (k < STOPS.length - 2 && t > STOPS[k + 1][0]) k++;
  const [ta, ca] = STOPS[k], [tb, cb] = STOPS[k + 1], f = (t - ta) / (tb - ta);
  return ca.map((c, j) => Math.round(c + f * (cb[j] - c)));
});

function robotColour(i) { return `hsl(${(i * 47) % 360} 85% 62%)`; }

// ---- painting -----------------------------------------------------------------------------------
function line(points, close = false) {
  ctx.beginPath();
  points.forEach(([x, y], k) => { const [u, v] = view.px(x, y); k ? ctx.lineTo(u, v) : ctx.moveTo(u, v); });
  if (close) ctx.closePath();
}

function arrow(x, y, dx, dy, colour, width = 2.5, dashed = false) {
  const [u, v] = view.px(x, y), [u2, v2] = view.px(x + dx, y + dy);
  const a = Math.atan2(v2 - v, u2 - u), len = Math.hypot(u2 - u, v2 - v);
  if (len < 2) return;
  ctx.save(); ctx.strokeStyle = ctx.fillStyle = colour; ctx.lineWidth = width;
  if (dashed) ctx.setLineDash([6, 4]);
  ctx.beginPath(); ctx.moveTo(u, v); ctx.lineTo(u2, v2); ctx.stroke(); ctx.setLineDash([]);
  const hl = Math.min(10, len * 0.4);
  ctx.beginPath(); ctx.moveTo(u2, v2);
  ctx.lineTo(u2 - hl * Math.cos(a - 0.45), v2 - hl * Math.sin(a - 0.45));
  ctx.lineTo(u2 - hl * Math.cos(a + 0.45), v2 - hl * Math.sin(a + 0.45));
  ctx.closePath(); ctx.fill(); ctx.restore();
}

function paintHeat(heat) {
  if (!heat) return;
  heatCanvas.width = heat.cols; heatCanvas.height = heat.rows;
  const hc = heatCanvas.getContext("2d"), img = hc.createImageData(heat.cols, heat.rows);
  heat.values.forEach((v, k) => { const c = LUT[v]; img.data.set([c[0], c[1], c[2], 255], 4 * k); });
  hc.putImageData(img, 0, 0);
  const [x0, x1, y0, y1] = scene.world.window;
  const [u0, v0] = view.px(x0, y1), [u1, v1] = view.px(x1, y0);
  ctx.imageSmoothingEnabled = true;
  ctx.drawImage(heatCanvas, u0, v0, u1 - u0, v1 - v0);
  ctx.strokeStyle = "rgba(255,255,255,0.45)"; ctx.lineWidth = 1;
  heat.contours.forEach((c) => { line(c); ctx.stroke(); });
}

function paintTrails(trails) {
  for (const [id, pts] of Object.entries(trails)) {
    if (pts.length < 2) continue;
    ctx.strokeStyle = robotColour(+id); ctx.globalAlpha = 0.55; ctx.lineWidth = 1.6;
    line(pts); ctx.stroke(); ctx.globalAlpha = 1;
  }
}

function paintRobots(robots, special = {}) {
  ctx.font = "11px system-ui, sans-serif"; ctx.textAlign = "center"; ctx.textBaseline = "middle";
  for (const r of robots) {
    const [u, v] = view.px(r.x, r.y), big = special[r.id];
    ctx.beginPath(); ctx.arc(u, v, big ? 10 : 8, 0, 2 * Math.PI);
    ctx.fillStyle = big || robotColour(r.id); ctx.fill();
    ctx.lineWidth = 1.5; ctx.strokeStyle = "#0b0e12"; ctx.stroke();
    if (r.theta !== undefined) {
      ctx.beginPath(); ctx.moveTo(u, v); ctx.lineTo(u + 8 * Math.cos(r.theta), v - 8 * Math.sin(r.theta));
      ctx.strokeStyle = "#0b0e12"; ctx.stroke();
    }
    ctx.fillStyle = "#0b0e12"; ctx.fillText(String(r.id), u, v + 0.5);
  }
}

function paintComponents(comps) {
  ctx.font = "12px system-ui, sans-serif"; ctx.textAlign = "left"; ctx.textBaseline = "bottom";
  for (const c of comps) {
    let [x, y] = c.mean_now;
    if (drag && drag.name === c.name && drag.moved) [x, y] = [drag.x, drag.y];
    const [u, v] = view.px(x, y), r = Math.max(8, c.sigma_now * view.s);
    const sel = c.name === selected;
    ctx.setLineDash(sel ? [] : [5, 4]); ctx.lineWidth = sel ? 2.5 : 1.5;
    ctx.strokeStyle = sel ? "#ffffff" : "rgba(255,255,255,0.8)";
    ctx.beginPath(); ctx.arc(u, v, r, 0, 2 * Math.PI); ctx.stroke(); ctx.setLineDash([]);
    ctx.beginPath(); ctx.arc(u, v, 3, 0, 2 * Math.PI); ctx.fillStyle = "#fff"; ctx.fill();
    ctx.fillStyle = "rgba(255,255,255,0.95)"; ctx.shadowColor = "#000"; ctx.shadowBlur = 4;
    const by = c.by ? ` · ${who(c.by)}` : "";
    ctx.fillText(`${c.name} ×${(+c.weight_now).toPrecision(3)}${by}`, u + 6, v - 4); ctx.shadowBlur = 0;
  }
}

function paintCoverage(cov) {
  paintHeat(cov.heat);
  ctx.strokeStyle = "rgba(76,195,255,0.9)"; ctx.lineWidth = 1.4;
  cov.cells.forEach((c) => { line(c, true); ctx.stroke(); });
  ctx.strokeStyle = "#5fd38d"; ctx.lineWidth = 2;
  cov.centroids.forEach(([x, y]) => {
    const [u, v] = view.px(x, y);
    ctx.beginPath(); ctx.moveTo(u - 4, v - 4); ctx.lineTo(u + 4, v + 4); ctx.moveTo(u + 4, v - 4); ctx.lineTo(u - 4, v + 4);
    ctx.stroke();
  });
}

function paintLeader(sc) {
  const L = sc.leader, robots = sc.state.robots, byId = Object.fromEntries(robots.map((r) => [r.id, r]));
  ctx.strokeStyle = "rgba(255,255,255,0.7)"; ctx.lineWidth = 2;
  for (const [a, b] of L.edges) {
    if (byId[a] && byId[b]) { line([[byId[a].x, byId[a].y], [byId[b].x, byId[b].y]]); ctx.stroke(); }
  }
  L.marks.forEach(([x, y], k) => {
    const [u, v] = view.px(x, y);
    ctx.strokeStyle = "#ffb547"; ctx.lineWidth = 2; ctx.beginPath(); ctx.arc(u, v, 12, 0, 2 * Math.PI); ctx.stroke();
    ctx.fillStyle = "#ffb547"; ctx.font = "bold 12px system-ui"; ctx.fillText(String.fromCharCode(65 + k), u + 14, v - 10);
  });
  const lead = byId[L.ids[0]], h = L.haptic;
  if (lead && h) {
    const span = (sc.world.window[1] - sc.world.window[0]) * 0.25;
    arrow(lead.x, lead.y, h.force[0] / L.limit_m * span, h.force[1] / L.limit_m * span, "#ff6b6b", 3);
    arrow(lead.x, lead.y, h.best[0] * span * 0.8, h.best[1] * span * 0.8, "#5fd38d", 2, true);
  }
}

function paintPursuit(p, robots, trails) {
  const [x0, x1, y0, y1] = scene.world.window;
  ctx.fillStyle = "#121a22"; const [u0, v0] = view.px(x0, y1), [u1, v1] = view.px(x1, y0);
  ctx.fillRect(u0, v0, u1 - u0, v1 - v0);
  ctx.save(); ctx.beginPath(); ctx.rect(u0, v0, u1 - u0, v1 - v0); ctx.clip();   // cells reach past the window
  const span = (x1 - x0) * 0.06;
  p.wind.forEach(([x, y, wx, wy]) => arrow(x, y, wx * span * 2, wy * span * 2, "rgba(160,180,200,0.5)", 1.5));
  ctx.strokeStyle = "rgba(76,195,255,0.85)"; ctx.lineWidth = 1.4;
  p.zvd.forEach((c) => { line(c, true); ctx.stroke(); });
  paintTrails(trails);
  ctx.restore();
  if (p.target_trail.length > 1) { ctx.strokeStyle = "#5fd38d"; ctx.lineWidth = 2; line(p.target_trail); ctx.stroke(); }
  if (p.target) {
    const [u, v] = view.px(p.target.x, p.target.y);
    ctx.fillStyle = p.target.captured ? "#ffffff" : "#5fd38d";
    ctx.beginPath(); ctx.moveTo(u, v - 10); ctx.lineTo(u + 9, v + 7); ctx.lineTo(u - 9, v + 7); ctx.closePath(); ctx.fill();
  }
  const special = Object.fromEntries(p.active.map((i) => [i, "#ff4d4d"]));
  paintRobots(robots, special);
}

function paint() {
  if (!scene) return;
  view = fit(scene.world);
  ctx.setTransform(view.dpr, 0, 0, view.dpr, 0, 0);
  ctx.clearRect(0, 0, view.w, view.h);
  ctx.fillStyle = "#0b0e12"; ctx.fillRect(0, 0, view.w, view.h);
  if (scene.coverage) {
    paintCoverage(scene.coverage);
    paintTrails(scene.trails);
    paintRobots(scene.state.robots);
    paintComponents(scene.state.density);
  } else if (scene.leader) {
    paintTrails(scene.trails);
    paintLeader(scene);
    paintRobots(scene.state.robots, Object.fromEntries(scene.leader.ids.map((i) => [i, "#ffffff"])));
  } else if (scene.pursuit) {
    paintPursuit(scene.pursuit, scene.state.robots, scene.trails);
  }
  ctx.strokeStyle = "rgba(255,255,255,0.35)"; ctx.lineWidth = 1;
  line(scene.world.domain, true); ctx.stroke();
}

function paintChart(history, colour = "#4cc3ff", second = null) {
  const dpr = window.devicePixelRatio || 1, w = chart.clientWidth, h = 120;
  chart.width = w * dpr; chart.height = h * dpr; cctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  cctx.clearRect(0, 0, w, h);
  if (!history || history.length < 2) return;
  const t0 = history[0][0], t1 = history[history.length - 1][0];
  const emax = Math.max(...history.flatMap((p) => [p[1] || 0, second ? p[2] || 0 : 0])) * 1.1 || 1;
  cctx.strokeStyle = "#263040"; cctx.lineWidth = 1; cctx.fillStyle = "#8896a8"; cctx.font = "10px system-ui";
  for (let k = 0; k <= 2; k++) {
    const y = 8 + (h - 24) * k / 2; cctx.beginPath(); cctx.moveTo(34, y); cctx.lineTo(w, y); cctx.stroke();
    cctx.fillText((emax * (1 - k / 2)).toFixed(2), 2, y + 3);
  }
  cctx.fillText(`t ${t0.toFixed(0)}–${t1.toFixed(0)} s`, w - 70, h - 3);
  const series = (col, c) => {
    cctx.strokeStyle = c; cctx.lineWidth = 1.8; cctx.beginPath();
    let pen = false;
    history.forEach((p) => {
      if (p[col] === null) { pen = false; return; }
      const x = 34 + (w - 36) * (p[0] - t0) / Math.max(t1 - t0, 1e-9), y = 8 + (h - 24) * (1 - p[col] / emax);
      pen ? cctx.lineTo(x, y) : cctx.moveTo(x, y); pen = true;
    });
    cctx.stroke();
  };
  series(1, colour);
  if (second) series(2, second);
}

const LEGENDS = {
  coverage: [["conic-gradient(#f66, #fd4, #6f6, #4cf, #a6f, #f66)", "robots (id), trails"],
             ["line:rgba(76,195,255,0.9)", "Voronoi cells"], ["#5fd38d", "centroids"],
             ["line:#ffffff", "density components (ring: σ)"], ["linear-gradient(90deg, #3b0f70, #de4968, #fcfdbf)", "log density"]],
  leader_follower: [["#ffffff", "leader"], ["conic-gradient(#f66, #fd4, #6f6, #4cf, #a6f, #f66)", "followers, trails"],
                    ["line:#ff6b6b", "force (opposes the push)"], ["line:#5fd38d", "best push direction"], ["#ffb547", "marks"]],
  pursuit: [["#ff4d4d", "active pursuer"], ["conic-gradient(#f66, #fd4, #6f6, #4cf, #a6f, #f66)", "pursuers, trails"],
            ["#5fd38d", "target"], ["line:rgba(76,195,255,0.9)", "ZVD cells"], ["line:rgba(160,180,200,0.8)", "wind"]],
};

function legend(kind) {
  $("legend").innerHTML = (LEGENDS[kind] || []).map(([c, t]) => c.startsWith("line:")
    ? `<span><i class="line" style="background:${c.slice(5)}"></i>${t}</span>`
    : `<span><i style="background:${c}"></i>${t}</span>`).join("");
}

// ---- panels -------------------------------------------------------------------------------------
let lastKind = null;
function update(sc) {
  scene = sc;
  const st = sc.state;
  st.kind = st.kind.replace("-", "_");        // /api/state says leader-follower; the page's names say leader_follower
  if (st.kind !== lastKind) {
    lastKind = st.kind; legend(st.kind);
    $("kind").textContent = st.kind.replace("_", "-");
    $("leader-card").classList.toggle("hidden", st.kind !== "leader_follower");
    $("pursuit-card").classList.toggle("hidden", st.kind !== "pursuit");
    $("error-card").classList.toggle("hidden", st.kind === "pursuit");
    $("density-card").classList.toggle("hidden", st.kind !== "coverage");
    $("hint").classList.toggle("hidden", st.kind !== "coverage");
    $("charttitle").textContent = st.kind === "leader_follower" ? "Team response" : "Centroid error";
  }
  $("swarm").textContent = sc.world.swarm;
  $("simt").textContent = st.t === null ? "-" : `${st.t.toFixed(2)} s`;
  $("alive").textContent = Object.entries(st.alive).map(([k, n]) => `${n} ${k}${n > 1 ? "s" : ""}`).join(", ") || "-";
  $("dver").textContent = `v${st.density_version}` + (st.density_latest_version > st.density_version
    ? ` (v${st.density_latest_version} from ${st.density_latest_from_t.toFixed(2)} s)` : "");
  editLog(sc.edits || [], sc.world.author);
  const sel = st.density.find((c) => c.name === selected);
  $("selected").classList.toggle("none", !sel);
  $("selname").textContent = sel ? sel.name : "no component selected";
  $("selinfo").textContent = sel ? `weight ${(+sel.weight_now).toPrecision(3)}, σ ${sel.sigma_now.toFixed(3)} m` : "";
  if (sc.coverage) {
    const e = sc.coverage.centroid_error;
    $("errnow").textContent = e === null ? "" : `${e.toFixed(4)} m`;
    paintChart(sc.coverage.history);
  }
  if (sc.leader) {
    updateLeader(sc);
    $("errnow").innerHTML = '<span style="color:#5fd38d">M\u0303/N<sub>f</sub></span> <span style="color:#ff6b6b">force</span>';
    const nf = sc.leader.followers;
    paintChart(sc.leader.history.map(([t, m, f]) => [t, m === null ? null : m / nf, f]), "#5fd38d", "#ff6b6b");
  }
  if (sc.pursuit) {
    const p = sc.pursuit;
    $("chase").textContent = p.chase_time === null ? "not started" : `${p.chase_time.toFixed(2)} s`;
    $("active").textContent = p.active.length ? p.active.join(", ") : "none";
    $("capture").textContent = !p.capture ? "-" : p.capture.after_s === null ? `by ${p.capture.pursuer}`
      : `by ${p.capture.pursuer} after ${p.capture.after_s.toFixed(2)} s`;
    const w = p.wind[Math.floor(p.wind.length / 2)];
    $("windnow").textContent = w ? `(${w[2].toFixed(2)}, ${w[3].toFixed(2)}) m/s` : "-";
  }
  paint();
}

function updateLeader(sc) {
  const L = sc.leader, h = L.haptic;
  const m = h && h.moving ? h.m_tilde : null;
  $("mbar").style.width = m === null ? "0" : `${100 * Math.min(1, m / L.followers)}%`;
  $("mval").textContent = m === null ? "-" : `${m.toFixed(2)}/${L.followers}`;
  const f = h ? Math.hypot(...h.force) / L.limit_m : 0;
  $("fbar").style.width = `${100 * Math.min(1, f)}%`;
  $("fval").textContent = h ? f.toFixed(2) : "-";
  $("devstate").textContent = L.driven_here ? "driven here" : L.devices.length ? "another device drives" : "idle";
  rumble(f);
}

// who made an edit: "operator:ann@tablet" -> "ann@tablet (operator)"
function who(author) {
  const k = author.indexOf(":");
  return k < 0 ? author : `${author.slice(k + 1)} (${author.slice(0, k)})`;
}

let logShown = "";
function editLog(edits, me) {      // every console's edits, as the density holder numbered them
  $("whoami").textContent = me ? `you: ${who(me)}` : "";
  const key = JSON.stringify(edits) + me;
  if (key === logShown) return;
  logShown = key;
  $("log").replaceChildren(...edits.map((e) => {
    const li = document.createElement("li");
    li.className = !e.author || !me ? "" : e.author === me ? "mine" : "other";   // a replay has no "me"
    li.innerHTML = '<span class="what"></span> <span class="who"></span><br>';
    li.querySelector(".what").textContent = `v${e.version} ${e.op} ${e.name}`.trim();
    li.querySelector(".who").textContent = e.author ? who(e.author) : "(no author)";
    li.append(`in force from t = ${e.t.toFixed(2)} s`);
    return li;
  }));
}

// ---- looking back and replay: the timeline ------------------------------------------------------
const fmt = (t) => `${t.toFixed(1)} s`;

function showTimeline() {
  const p = playback, scrub = $("scrub");
  scrub.min = p.from; scrub.max = p.to;
  if (document.activeElement !== scrub || p.mode === "live") scrub.value = p.mode === "live" ? p.to : p.t;
  $("play").innerHTML = p.mode === "past" && p.playing ? "&#9208;" : "&#9654;";
  $("play").setAttribute("aria-pressed", String(p.mode === "past" && p.playing));
  $("golive").classList.toggle("on", p.mode === "live");
  $("golive").disabled = p.replay;
  $("scrubt").textContent = p.mode === "live" ? `live · ${fmt(p.to - p.from)} kept`
    : `${fmt(p.at ?? p.t)} of ${fmt(p.to)}` + (p.replay ? "" : ` (${fmt(p.to - (p.at ?? p.t))} back)`);
  $("mode").classList.toggle("hidden", p.mode === "live");
  $("mode").className = p.mode === "live" ? "tag hidden" : "tag past";
  $("mode").textContent = p.replay ? "replay" : "looking back";
  if (scene && scene.coverage) {
    $("hint").textContent = p.mode === "live"
      ? "click or tap: add a Gaussian · drag a ring: move it · click a ring: select · drag or two fingers: pan · wheel or pinch: zoom"
      : p.replay ? "a recorded run: play, pause, speed and scrub below · pinch or wheel: zoom"
      : "looking back: edits are off until you return to live";
  }
}

function onLive(sc) {               // a scene from the stream
  const tl = sc.timeline || {from: 0, to: sc.state.t || 0, replay: false};
  playback.from = tl.from; playback.to = tl.to;
  if (tl.replay && !playback.replay) {       // a replay opens at its start, playing
    playback.replay = true; playback.mode = "past"; playback.t = tl.from; playback.playing = true;
    $("link").textContent = "open";
  }
  if (playback.mode === "live") update(sc);
  else if (!scene) update(sc);
  showTimeline();
}

async function fetchPast(t) {       // one request at a time; the newest wish wins
  playback.wanted = t;
  if (playback.fetching) return;
  playback.fetching = true;
  try {
    while (playback.wanted !== null) {
      const want = playback.wanted; playback.wanted = null;
      const r = await fetch(`/api/scene?t=${want}`, {headers: {"X-Zenswarm-Token": token}});
      if (!r.ok) break;
      const sc = await r.json();
      if (playback.mode === "past") { playback.at = sc.state.t; update(sc); showTimeline(); }
    }
  } finally { playback.fetching = false; }
}

function lookBack(t, playing = false) {
  playback.mode = "past"; playback.t = Math.min(Math.max(t, playback.from), playback.to);
  playback.playing = playing; playback.lastTick = performance.now();
  drag = null;
  fetchPast(playback.t); showTimeline();
}

function goLive() {
  if (playback.replay) return;
  playback.mode = "live"; playback.playing = false; playback.at = null;
  showTimeline();
}

$("scrub").addEventListener("input", () => lookBack(+$("scrub").value, false));
$("play").addEventListener("click", () => {
  if (playback.mode === "live") return lookBack(playback.to, false);       // pause the live view
  if (!playback.playing && playback.t >= playback.to && playback.replay) playback.t = playback.from;  // again
  lookBack(playback.t, !playback.playing);
});
$("speed").addEventListener("change", () => { playback.speed = +$("speed").value; });
$("golive").addEventListener("click", goLive);
$("fitview").addEventListener("click", () => { zoom = {k: 1, tx: 0, ty: 0}; paint(); });

setInterval(() => {                 // the playhead: sim time advances at speed x wall time
  const p = playback, now = performance.now();
  if (p.mode !== "past" || !p.playing) { p.lastTick = now; return; }
  p.t += p.speed * (now - (p.lastTick ?? now)) / 1000; p.lastTick = now;
  if (p.t >= p.to) {
    if (!p.replay) return goLive();          // caught up with the live run
    p.t = p.to; p.playing = false;
  }
  fetchPast(p.t); showTimeline();
}, 200);

// ---- map interaction ----------------------------------------------------------------------------
function hit(u, v) {
  if (!scene) return null;
  let best = null, bestd = 16;
  for (const c of scene.state.density) {
    const [cu, cv] = view.px(...c.mean_now), d = Math.hypot(cu - u, cv - v);
    if (d < bestd) { best = c; bestd = d; }
  }
  return best;
}

function freshName() {
  const names = new Set((scene ? scene.state.density : []).map((c) => c.name));
  let k = 1; while (names.has(`op${k}`)) k++;
  return `op${k}`;
}

const round3 = (v) => Math.round(v * 1000) / 1000;

const editable = () => view && scene && scene.coverage && playback.mode === "live";

function twoFingers() {             // centre and spread of the two touches
  const [[ax, ay], [bx, by]] = [...pointers.values()], r = map.getBoundingClientRect();
  return {c: [(ax + bx) / 2 - r.left, (ay + by) / 2 - r.top], d: Math.max(Math.hypot(bx - ax, by - ay), 1)};
}

function zoomAbout([u, v], k) {     // zoom to k keeping the point under (u, v) in place
  const bu = (u - zoom.tx) / zoom.k, bv = (v - zoom.ty) / zoom.k;
  k = Math.min(Math.max(k, 0.5), 40);
  zoom = {k, tx: u - bu * k, ty: v - bv * k};
}

map.addEventListener("pointerdown", (ev) => {
  if (!view || !scene) return;
  map.setPointerCapture(ev.pointerId);
  pointers.set(ev.pointerId, [ev.clientX, ev.clientY]);
  if (pointers.size === 2) {        // a second finger: pinch and pan, no edit
    drag = null;
    const {c, d} = twoFingers();
    gesture = {b: [(c[0] - zoom.tx) / zoom.k, (c[1] - zoom.ty) / zoom.k], d0: d, k0: zoom.k};
    return;
  }
  if (pointers.size > 2) return;
  const r = map.getBoundingClientRect(), c = editable() ? hit(ev.clientX - r.left, ev.clientY - r.top) : null;
  const [x, y] = eventWorld(ev);
  drag = {name: c ? c.name : null, x, y, moved: false, u: ev.clientX, v: ev.clientY, tx: zoom.tx, ty: zoom.ty};
  if (c) { selected = c.name; $("selweight").value = (+c.weight_now).toPrecision(3); }
});

map.addEventListener("pointermove", (ev) => {
  if (!pointers.has(ev.pointerId)) return;
  pointers.set(ev.pointerId, [ev.clientX, ev.clientY]);
  if (gesture && pointers.size === 2) {
    const {c, d} = twoFingers(), k = Math.min(Math.max(gesture.k0 * d / gesture.d0, 0.5), 40);
    zoom = {k, tx: c[0] - gesture.b[0] * k, ty: c[1] - gesture.b[1] * k};
    return paint();
  }
  if (!drag) return;
  drag.moved = drag.moved || Math.hypot(ev.clientX - drag.u, ev.clientY - drag.v) > 6;
  if (drag.name) [drag.x, drag.y] = eventWorld(ev);
  else if (drag.moved) zoom = {...zoom, tx: drag.tx + ev.clientX - drag.u, ty: drag.ty + ev.clientY - drag.v};  // pan
  paint();
});

function pointerEnd(ev, cancelled) {
  if (!pointers.delete(ev.pointerId)) return;
  if (gesture) {                    // the gesture ends when its last finger lifts
    if (!pointers.size) gesture = null;
    return;
  }
  if (!drag) return;
  const d = drag; drag = null;
  if (cancelled || !editable()) return paint();
  const [x, y] = eventWorld(ev), mean = [round3(x), round3(y)];
  if (d.name && d.moved) densityEdit({op: "move", name: d.name, mean});
  else if (!d.name && !d.moved) {   // a click or a tap on the map: a new Gaussian there
    const name = freshName();
    densityEdit({op: "add", name, mean, sigma: +$("sigma").value, weight: +$("weight").value}).then((r) => {
      if (r.accepted) { selected = name; $("selweight").value = $("weight").value; }
    });
  }
  paint();
}
map.addEventListener("pointerup", (ev) => pointerEnd(ev, false));
map.addEventListener("pointercancel", (ev) => pointerEnd(ev, true));
map.addEventListener("wheel", (ev) => {
  if (!view) return;
  ev.preventDefault();
  const r = map.getBoundingClientRect();
  zoomAbout([ev.clientX - r.left, ev.clientY - r.top], zoom.k * Math.exp(-ev.deltaY * 0.0015));
  paint();
}, {passive: false});

$("reweight").addEventListener("click", () => {
  if (selected) densityEdit({op: "weight", name: selected, weight: +$("selweight").value});
});
function removeSelected() {
  if (!selected) return;
  const name = selected;
  densityEdit({op: "remove", name}).then((r) => { if (r.accepted && selected === name) selected = null; });
}
$("delete").addEventListener("click", removeSelected);
map.addEventListener("keydown", (ev) => { if (ev.key === "Delete" || ev.key === "Backspace") removeSelected(); });
window.addEventListener("resize", paint);

// ---- the leader: on-screen stick, keyboard, gamepad ----------------------------------------------
const input = {stick: [0, 0], keys: [0, 0], pad: [0, 0], pointer: false};
const held = new Set();
const KEYS = {ArrowUp: [0, 1], w: [0, 1], ArrowDown: [0, -1], s: [0, -1], ArrowLeft: [-1, 0], a: [-1, 0],
              ArrowRight: [1, 0], d: [1, 0]};

function keyVector() {
  let x = 0, y = 0;
  for (const k of held) { x += KEYS[k][0]; y += KEYS[k][1]; }
  const n = Math.hypot(x, y);
  return n ? [0.8 * x / n, 0.8 * y / n] : [0, 0];
}
window.addEventListener("keydown", (ev) => {
  if (!scene || !scene.leader || ev.target.tagName === "INPUT") return;
  const k = ev.key.length === 1 ? ev.key.toLowerCase() : ev.key;
  if (KEYS[k]) { held.add(k); input.keys = keyVector(); ev.preventDefault(); }
});
window.addEventListener("keyup", (ev) => {
  const k = ev.key.length === 1 ? ev.key.toLowerCase() : ev.key;
  if (held.delete(k)) input.keys = keyVector();
});

function stickFrom(ev) {
  const r = stick.getBoundingClientRect(), R = r.width / 2 - 14;
  let x = (ev.clientX - r.left - r.width / 2) / R, y = -(ev.clientY - r.top - r.height / 2) / R;
  const n = Math.hypot(x, y); if (n > 1) { x /= n; y /= n; }
  input.stick = [x, y];
}
stick.addEventListener("pointerdown", (ev) => { stick.setPointerCapture(ev.pointerId); input.pointer = true; stickFrom(ev); });
stick.addEventListener("pointermove", (ev) => { if (input.pointer) stickFrom(ev); });
stick.addEventListener("pointerup", () => { input.pointer = false; input.stick = [0, 0]; });

function gamepad() {
  const pads = navigator.getGamepads ? [...navigator.getGamepads()].filter(Boolean) : [];
  if (!pads.length) { input.pad = [0, 0]; $("padstate").textContent = "no gamepad (press a button to connect one)"; return null; }
  const gp = pads[0], dz = (v) => (Math.abs(v) < 0.1 ? 0 : v);
  input.pad = [dz(gp.axes[0] || 0), -dz(gp.axes[1] || 0)];
  $("padstate").textContent = `gamepad: ${gp.id.slice(0, 40)}${gp.vibrationActuator ? " (rumble)" : ""}`;
  return gp;
}

let lastRumble = 0;
function rumble(force) {
  const gp = gamepad(), now = performance.now();
  if (!gp || !gp.vibrationActuator || now - lastRumble < 100) return;
  lastRumble = now;
  const m = Math.min(1, Math.max(0, force));
  gp.vibrationActuator.playEffect("dual-rumble", {duration: 120, strongMagnitude: m, weakMagnitude: m}).catch(() => {});
}

function currentStick() {
  for (const v of [input.stick, input.pad, input.keys]) if (v[0] || v[1]) return v;
  return [0, 0];
}

function paintStick(v) {
  const w = stick.width, R = w / 2 - 14;
  sctx.clearRect(0, 0, w, w);
  sctx.strokeStyle = "#263040"; sctx.beginPath(); sctx.arc(w / 2, w / 2, R, 0, 2 * Math.PI); sctx.stroke();
  sctx.beginPath(); sctx.moveTo(w / 2 - R, w / 2); sctx.lineTo(w / 2 + R, w / 2);
  sctx.moveTo(w / 2, w / 2 - R); sctx.lineTo(w / 2, w / 2 + R); sctx.stroke();
  const h = scene && scene.leader && scene.leader.haptic;
  if (h) {   // the best push direction on the stick
    sctx.strokeStyle = "#5fd38d"; sctx.setLineDash([4, 3]); sctx.beginPath(); sctx.moveTo(w / 2, w / 2);
    sctx.lineTo(w / 2 + R * h.best[0], w / 2 - R * h.best[1]); sctx.stroke(); sctx.setLineDash([]);
  }
  sctx.fillStyle = "#4cc3ff"; sctx.beginPath(); sctx.arc(w / 2 + R * v[0], w / 2 - R * v[1], 12, 0, 2 * Math.PI); sctx.fill();
}

function paintStickDot(v) {
  if (!v[0] && !v[1]) return;
  const w = stick.width, R = w / 2 - 14;
  sctx.strokeStyle = "#4cc3ff"; sctx.lineWidth = 2;
  sctx.beginPath(); sctx.arc(w / 2 + R * v[0], w / 2 - R * v[1], 10, 0, 2 * Math.PI); sctx.stroke();
}

let sentZero = true, leaderError = null;
setInterval(async () => {
  if (!scene || !scene.leader) return;
  gamepad();
  const v = currentStick();
  paintStick(v);
  if (!v[0] && !v[1] && scene.leader.driven_here) paintStickDot(scene.leader.stick);  // another tab or script
  const zero = !v[0] && !v[1];
  if (zero && sentZero) return;
  sentZero = zero;
  const r = await fetch("/api/leader", {method: "POST", headers: {"Content-Type": "application/json", "X-Zenswarm-Token": token},
                                        body: JSON.stringify({x: v[0], y: v[1]})});
  if (!r.ok) {
    const msg = (await r.json().catch(() => ({}))).error || `HTTP ${r.status}`;
    if (msg !== leaderError) { leaderError = msg; $("devstate").textContent = "refused"; logEdit({op: "drive", name: "leader"}, {accepted: false, reason: msg}); }
  }
}, 50);

// ---- the live stream ----------------------------------------------------------------------------
async function connect() {
  const probe = await fetch("/api/state", {headers: {"X-Zenswarm-Token": token}}).catch(() => null);
  if (probe && probe.status === 401) {     // an EventSource cannot tell a refusal from a lost link
    $("link").textContent = "wrong or missing token: open the URL the console printed";
    return;
  }
  const es = new EventSource(`/api/events?token=${encodeURIComponent(token)}`);
  es.onopen = () => { $("link").textContent = playback.replay ? "open" : "live"; $("link").className = "link on"; };
  es.onmessage = (ev) => onLive(JSON.parse(ev.data));
  es.onerror = () => { $("link").textContent = "reconnecting"; $("link").className = "link off"; };
}
connect();
