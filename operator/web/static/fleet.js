// The fleet's health and one robot's own figures (operator/health.py computes the rows). This file
// only adds its two cards to the page and reads the API: GET /api/state four times a second (a
// stalled or dead process is marked within a second) and GET /api/robot?id=I while a robot is chosen.

const token = new URLSearchParams(location.search).get("token") || "";
const get = (path) => fetch(path, {headers: {"X-Zenswarm-Token": token}}).then((r) => r.ok ? r.json() : null);
const el = (tag, cls, text) => { const e = document.createElement(tag); if (cls) e.className = cls; if (text !== undefined) e.textContent = text; return e; };
const fmt = (v, d, unit = "") => (v === null || v === undefined) ? "-" : `${(+v).toFixed(d)}${unit}`;
const POLL_MS = 250, ROBOT_MS = 1000, HIT_PX = 10;

function ids(list) {          // [0, 1, 2, 5] -> "0-2,5"
  const out = [];
  for (const i of list) {
    const last = out[out.length - 1];
    if (last && i === last[1] + 1) last[1] = i; else out.push([i, i]);
  }
  return out.map(([a, b]) => a === b ? `${a}` : `${a}-${b}`).join(",");
}

// ---- the cards ---------------------------------------------------------------------------------
const fleetCard = el("div", "card fleet-card"); fleetCard.id = "fleet-card";
fleetCard.innerHTML = '<h2>Fleet <span id="fleet-sum" class="num"></span></h2><div id="fleet" class="fleet"></div>';
const robotCard = el("div", "card robot-card hidden"); robotCard.id = "robot-card";
robotCard.innerHTML = '<h2><span id="robot-title">Robot</span> <button id="robot-close" type="button" ' +
  'aria-label="close">×</button></h2><dl id="robot" class="facts2"></dl>';
const aside = document.querySelector("aside");
aside.insertBefore(fleetCard, document.getElementById("legend"));
aside.insertBefore(robotCard, fleetCard);

function row(p) {
  const r = el("div", `proc ${p.state}`);
  Object.assign(r.dataset, {pid: p.pid, role: p.role, state: p.state, ids: ids(p.ids)});
  const head = el("div", "head");
  head.append(el("i", "dot"), el("b", "", `${p.role}${p.ids.length ? " " + ids(p.ids) : ""}`),
              el("span", "machine", p.machine || "?"), el("span", "state", p.state));
  const figs = el("div", "figs", `${fmt(p.rate_hz, 1, " Hz")} · p99 ${fmt(p.age_p99_ms, 1, " ms")} · ` +
                  `drops ${p.drops ?? "-"} · restarts ${p.restarts ?? "-"}`);
  const who = el("div", "who", `${p.identity} · pid ${p.pid} · link ${p.link} · clock ${fmt(p.clock_offset_ms, 1, " ms")}${p.clock_flagged ? " (flagged)" : ""}`);
  r.append(head, figs, who);
  return r;
}

function paintFleet(processes) {
  const box = document.getElementById("fleet");
  box.replaceChildren(...processes.map(row));
  const bad = processes.filter((p) => p.state !== "ok").length;
  const sum = document.getElementById("fleet-sum");
  sum.textContent = `${processes.length} processes` + (bad ? `, ${bad} not ok` : "");
  sum.classList.toggle("bad", bad > 0);
}

let robots = [];
async function poll() {
  const st = await get("/api/state").catch(() => null);
  fleetCard.classList.toggle("stale", st === null);        // no answer: the console itself is gone
  if (st === null) return;
  robots = st.robots;
  paintFleet(st.processes || []);
}
setInterval(poll, POLL_MS);
poll();

// ---- one robot's figures -----------------------------------------------------------------------
let chosen = null, robotTimer = null;
async function paintRobot() {
  if (chosen === null) return;
  const f = await get(`/api/robot?id=${chosen}`).catch(() => null);
  document.getElementById("robot-title").textContent = `Robot ${chosen}`;
  const facts = f === null ? [["figures", "no answer"]] : [
    ["position", `${fmt(f.x, 3)}, ${fmt(f.y, 3)} m`],
    ["control rate", fmt(f.rate_hz, 1, " Hz")],
    ["neighbours", f.neighbours ? (f.neighbours.join(", ") || "none") : "-"],
    ["cell mass", fmt(f.cell_mass, 4)],
    ["to centroid", fmt(f.distance_to_centroid_m, 4, " m")],
    ["last command", f.command_m_s ? `${fmt(f.command_m_s[0], 3)}, ${fmt(f.command_m_s[1], 3)} m/s` : "-"],
    ["stats age", fmt(f.stats_age_s, 1, " s")],
  ];
  const dl = document.getElementById("robot");
  dl.replaceChildren(...facts.flatMap(([k, v]) => { const dd = el("dd", "", v); dd.dataset.fact = k; return [el("dt", "", k), dd]; }));
}

function choose(id) {
  chosen = id;
  robotCard.classList.toggle("hidden", id === null);
  clearInterval(robotTimer);
  if (id !== null) { paintRobot(); robotTimer = setInterval(paintRobot, ROBOT_MS); }
}
document.getElementById("robot-close").addEventListener("click", () => choose(null));

// a press on a robot chooses it; anywhere else the map keeps its own meaning (add, drag, ...):
// caught on the way down (capture), before the map's own handlers
const map = document.getElementById("map");
map.parentElement.addEventListener("pointerdown", (ev) => {
  const page = window.zenswarmConsole;
  if (ev.target !== map || !page || !page.ready()) return;
  let best = null, bestD = HIT_PX;
  for (const r of robots) {
    const [u, v] = page.pagePoint(r.x, r.y), d = Math.hypot(u - ev.clientX, v - ev.clientY);
    if (d <= bestD) { best = r; bestD = d; }
  }
  if (best === null) return;
  ev.stopPropagation(); ev.preventDefault();
  choose(best.id);
}, true);

window.zenswarmFleet = {chosen: () => chosen, choose};
