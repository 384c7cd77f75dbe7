// The embevo dashboard: one run (arena, charts, mating season, robot) or one sweep.
// Everything comes from this app's own /api; `window.embevo` holds the page's state so
// that what is on screen can be checked (the browser tests read it).
"use strict";

const SVG = "http://www.w3.org/2000/svg";
const COLOURS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b",
                 "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"];
const colour = (r) => COLOURS[r % COLOURS.length];
const state = { summary: null, replicate: 0, data: null, generation: 0, season: null,
                sample: 0, playing: false, charts: {}, socket: null, robot: 1 };
window.embevo = state;

const $ = (id) => document.getElementById(id);

function element(name, attributes = {}, parent = null) {
  const node = document.createElementNS(SVG, name);
  for (const [key, value] of Object.entries(attributes)) node.setAttribute(key, value);
  if (parent) parent.appendChild(node);
  return node;
}

async function api(path, tries = 3) {
  let response = await fetch(path);
  // a run that is closing holds its store for a moment: ask again before giving up
  for (let k = 1; k < tries && response.status === 503; k++) {
    await new Promise((resolve) => setTimeout(resolve, 250 * k));
    response = await fetch(path);
  }
  const body = await response.json();
  if (!response.ok) throw new Error(body.error || `${path}: ${response.status}`);
  return body;
}

function problem(message) {
  const box = $("problem");
  box.textContent = message;
  box.hidden = !message;
}

// ---------------------------------------------------------------- run: generations

async function loadGenerations() {
  const pages = [];
  let start = 0;
  for (;;) {
    const page = await api(`/api/generations?replicate=${state.replicate}&start=${start}`);
    pages.push(page);
    if (page.stop >= page.total || page.stop === start) break;
    start = page.stop;
  }
  state.data = pages.reduce(merge, null);
}

function merge(into, page) {
  if (into === null) return structuredClone(page);
  for (const key of ["generations", "average", "best", "distance_per_minute",
                     "collisions_per_minute", "coverage", "loop_share", "joint_coverage",
                     "navigates", "roles", "partners"]) {
    into[key] = into[key].concat(page[key]);
  }
  for (const key of ["fitness", "robot_coverage", "robot_loop_share"]) {
    into[key] = into[key].map((series, r) => series.concat(page[key][r]));
  }
  into.stop = page.stop;
  into.total = Math.max(into.total, page.total);
  return into;
}

function chartWidth(id) {
  return Math.max(360, $(id).clientWidth || 600);
}

function markGeneration(u) {
  const x = u.valToPos(state.generation + 1, "x", true);
  const ctx = u.ctx;
  ctx.save();
  ctx.strokeStyle = "#d62728";
  ctx.lineWidth = 1.5;
  ctx.beginPath();
  ctx.moveTo(x, u.bbox.top);
  ctx.lineTo(x, u.bbox.top + u.bbox.height);
  ctx.stroke();
  ctx.restore();
}

function clickToGeneration(u) {
  u.over.addEventListener("click", () => {
    const idx = u.cursor.idx;
    if (idx !== null && idx !== undefined) showGeneration(idx);
  });
}

function fitnessData() {
  const d = state.data;
  const x = d.generations.map((g) => g + 1);
  return [x, ...d.fitness, d.average, d.best];
}

function behaviourData() {
  const d = state.data;
  return [d.generations.map((g) => g + 1), d.distance_per_minute, d.collisions_per_minute];
}

const percent = (values) => values.map((v) => (v === null ? null : 100 * v));

const shownId = (r) => state.summary.shown_robots[r];

function observerData() {
  const d = state.data;
  return [d.generations.map((g) => g + 1), percent(d.coverage), percent(d.joint_coverage),
          percent(d.loop_share), d.navigates.map((v) => (v ? 100 : 0))];
}

function drawCharts() {
  const robots = state.summary.robots;
  const common = { width: chartWidth("fitness-chart"), height: 260,
                   hooks: { draw: [markGeneration], ready: [clickToGeneration] },
                   cursor: { drag: { x: false, y: false } } };
  const series = [{ label: "generation" }];
  for (let r = 0; r < robots; r++) {
    series.push({ label: `Robot${shownId(r)}`, stroke: colour(r), width: 1 });
  }
  series.push({ label: "PopAv", stroke: "#000", width: 2.5 });
  series.push({ label: "best", stroke: "#555", width: 1, dash: [6, 4] });
  $("fitness-chart").textContent = "";
  state.charts.fitness = new uPlot({ ...common, series,
    axes: [{ label: "generation" }, { label: "fitness" }], scales: { x: { time: false } } },
    fitnessData(), $("fitness-chart"));
  $("behaviour-chart").textContent = "";
  state.charts.behaviour = new uPlot({ ...common, height: 200,
    series: [{ label: "generation" },
             { label: "distance (m / min)", stroke: "#2ca02c", width: 1.5, scale: "m" },
             { label: "collisions / min", stroke: "#d62728", width: 1.5, scale: "c" }],
    axes: [{ label: "generation" }, { scale: "m", label: "m / min" },
           { scale: "c", side: 1, label: "collisions / min", grid: { show: false } }],
    scales: { x: { time: false } } }, behaviourData(), $("behaviour-chart"));
  $("observer-chart").textContent = "";
  state.charts.observer = new uPlot({ ...common, height: 200,
    series: [{ label: "generation" },
             { label: "coverage, median robot (%)", stroke: "#9467bd", width: 1.5 },
             { label: "joint coverage (%)", stroke: "#17becf", width: 1.5 },
             { label: "loop share, median robot (%)", stroke: "#ff7f0e", width: 1.5 },
             { label: "navigates", stroke: "#000", width: 1, fill: "#0001",
               paths: uPlot.paths.stepped({ align: 1 }) }],
    axes: [{ label: "generation" }, { label: "%" }],
    scales: { x: { time: false }, y: { range: [0, 100] } } }, observerData(), $("observer-chart"));
  const t = state.summary.navigation;
  $("verdict-rule").textContent = `navigates: joint coverage ≥ ${100 * t.joint_coverage} %, ` +
    `median coverage ≥ ${100 * t.coverage} %, median loop share ≤ ${100 * t.loop_share} %, ` +
    `median collisions ≤ ${t.collisions_per_minute} and metres ≥ ${t.metres_per_minute} a minute`;
}

function refreshCharts() {
  state.charts.fitness.setData(fitnessData());
  state.charts.behaviour.setData(behaviourData());
  state.charts.observer.setData(observerData());
}

// ---------------------------------------------------------------- run: the arena

function drawArena() {
  const { arena } = state.summary;
  const svg = $("arena");
  svg.textContent = "";
  const pad = 0.05;
  svg.setAttribute("viewBox", `${-pad} ${-pad} ${arena.width + 2 * pad} ${arena.height + 2 * pad}`);
  // y grows upwards in the arena: flip once, around its middle
  const world = element("g", { transform: `translate(0 ${arena.height}) scale(1 -1)` }, svg);
  element("rect", { class: "outer", x: 0, y: 0, width: arena.width, height: arena.height }, world);
  for (const [x1, y1, x2, y2] of arena.walls) {
    element("line", { class: "obstacle wall", x1, y1, x2, y2 }, world);
  }
  for (const corners of arena.boxes) {
    element("polygon", { class: "obstacle box", points: corners.map((c) => c.join(",")).join(" ") }, world);
  }
  for (const [cx, cy, r] of arena.cylinders) {
    element("circle", { class: "obstacle cylinder", cx, cy, r }, world);
  }
  state.cells = element("g", { class: "visited" }, world);
  state.trails = [];
  state.bodies = [];
  const radius = state.summary.body.radius;
  for (let r = 0; r < state.summary.arena_robots; r++) {
    state.trails.push(element("polyline", { class: "trail", stroke: colour(r), points: "" }, world));
  }
  for (let r = 0; r < state.summary.arena_robots; r++) {
    const g = element("g", { class: "robot", "data-robot": r + 1 }, world);
    const beams = state.summary.sensors.angles.map(() => element("line", { class: "beam" }, g));
    const body = element("circle", { class: "body", r: radius, stroke: colour(r), fill: colour(r) }, g);
    const heading = element("line", { class: "heading" }, g);
    g.addEventListener("click", () => { $("robot").value = r + 1; showRobot(); });
    state.bodies.push({ g, body, heading, beams });
  }
}

function drawVisited() {
  // the coverage cells each robot's centre entered in the season, in the robot's colour
  const layer = state.cells;
  layer.textContent = "";
  const visited = state.season && state.season.visited;
  const shown = visited && $("show-visited").checked;
  $("arena").dataset.visited = shown ? visited.robots.reduce((n, c) => n + c.length, 0) : 0;
  if (!shown) return;
  const side = visited.cell;
  visited.robots.forEach((cells, r) => {
    for (const c of cells) {
      const ix = Math.floor(c / visited.ny);
      const iy = c % visited.ny;
      element("rect", { class: "cell", x: ix * side, y: iy * side, width: side, height: side,
                        fill: colour(r), "data-robot": r + 1 }, layer);
    }
  });
}

function drawSample() {
  const season = state.season;
  $("arena").classList.toggle("unrecorded", !season);
  if (!season) return;
  const k = Math.min(state.sample, season.samples - 1);
  const radius = state.summary.body.radius;
  const reach = radius + state.summary.sensors.range;
  const rescue = state.summary.commands.length - 1;
  state.bodies.forEach((robot, r) => {
    const [x, y, theta] = season.pose[k][r];
    robot.g.setAttribute("transform", `translate(${x} ${y})`);
    robot.body.setAttribute("cx", 0);
    robot.body.setAttribute("cy", 0);
    robot.heading.setAttribute("x2", radius * Math.cos(theta));
    robot.heading.setAttribute("y2", radius * Math.sin(theta));
    robot.g.classList.toggle("touching", season.touching[k][r] === 1);
    robot.g.classList.toggle("rescue", season.command[k][r] === rescue);
    const code = season.code ? season.code[k][r] : null;
    state.summary.sensors.angles.forEach((angle, s) => {
      const beam = robot.beams[s];
      const a = theta + angle;
      beam.setAttribute("x1", radius * Math.cos(a));
      beam.setAttribute("y1", radius * Math.sin(a));
      beam.setAttribute("x2", reach * Math.cos(a));
      beam.setAttribute("y2", reach * Math.sin(a));
      const lines = code === null ? 0 : (code >> (2 * s)) & 3;
      beam.setAttribute("class", lines & 2 ? "beam near" : lines & 1 ? "beam far" : "beam");
    });
  });
  state.trails.forEach((trail, r) => {
    const points = [];
    for (let i = 0; i <= k; i++) points.push(`${season.pose[i][r][0]},${season.pose[i][r][1]}`);
    trail.setAttribute("points", points.join(" "));
  });
  $("time").value = k;
  $("clock").textContent = `t = ${(k * season.interval).toFixed(1)} s`;
  $("arena").dataset.sample = k;
}

let lastFrame = null;
function animate(now) {
  if (!state.playing || !state.season) { lastFrame = null; return; }
  if (lastFrame !== null) {
    const seconds = ((now - lastFrame) / 1000) * Number($("speed").value);
    state.progress = (state.progress || 0) + seconds / state.season.interval;
    const steps = Math.floor(state.progress);
    if (steps > 0) {
      state.progress -= steps;
      state.sample = Math.min(state.sample + steps, state.season.samples - 1);
      drawSample();
      if (state.sample >= state.season.samples - 1) setPlaying(false);
    }
  }
  lastFrame = now;
  requestAnimationFrame(animate);
}

function setPlaying(on) {
  state.playing = on && !!state.season;
  $("play").textContent = state.playing ? "Pause" : "Play";
  if (state.playing) {
    if (state.sample >= state.season.samples - 1) state.sample = 0;
    requestAnimationFrame(animate);
  }
}

// ---------------------------------------------------------------- run: one generation

async function showGeneration(g) {
  const last = state.data.generations.length - 1;
  if (last < 0) return;
  g = Math.max(0, Math.min(g, last));
  state.generation = g;
  $("generation").max = last;
  $("generation").value = g;
  $("generation-label").textContent = `${g + 1} of ${last + 1}`;
  $("arena").dataset.generation = g;
  state.charts.fitness.redraw(false, false);
  state.charts.behaviour.redraw(false, false);
  state.charts.observer.redraw(false, false);
  const asked = g;
  const replicate = state.replicate;
  const [season, mating] = await Promise.all([
    state.summary.recorded_replicates.includes(replicate)
      ? api(`/api/season?replicate=${replicate}&generation=${g}`).catch(() => null)
      : Promise.resolve(null),
    api(`/api/mating?replicate=${replicate}&generation=${g}`).catch(() => null)]);
  if (asked !== state.generation) return;
  state.season = season;
  state.sample = 0;
  state.progress = 0;
  $("season-title").textContent = `of generation ${g + 1}`;
  $("time").max = season ? season.samples - 1 : 0;
  $("season-note").textContent = season ? "" :
    "This replicate's working seasons were not recorded (record.trajectory_replicates).";
  $("arena").dataset.shown = season ? `${replicate}:${g}` : "";
  drawVisited();
  drawSample();
  showMating(mating);
  await showRobot();
}

function showMating(m) {
  $("mating-generation").textContent = state.generation + 1;
  const svg = $("timeline");
  svg.textContent = "";
  const body = $("pairs").tBodies[0];
  body.textContent = "";
  if (!m) { $("mating-counts").textContent = "not recorded"; return; }
  $("mating-counts").textContent = `${m.seconds.toFixed(2)} s on air; ${m.sent} frames sent, ` +
    `${m.frames.length} heard by the monitor, ${m.collided} collided, ${m.lost} lost, ` +
    `${m.damaged} damaged`;
  const width = svg.clientWidth || 600;
  const robots = state.summary.robots;
  const rowHeight = 90 / (robots + 1);
  const end = Math.max(m.seconds, ...m.frames.map((f) => f.time + f.airtime), 0.001);
  const xOf = (t) => 40 + ((width - 50) * t) / end;
  for (let r = 0; r <= robots; r++) {
    const text = element("text", { x: 0, y: 12 + rowHeight * r }, svg);
    text.textContent = r === 0 ? "?" : `R${shownId(r - 1)}`;
  }
  const rowOf = new Map(state.summary.shown_robots.map((id, r) => [id, r + 1]));
  m.frames.forEach((f) => {
    const row = f.source < 0 ? 0 : rowOf.get(f.source);
    if (row === undefined) return;
    const rect = element("rect", { class: `frame ${f.kind}`, x: xOf(f.time), y: 4 + rowHeight * row,
      width: Math.max(1.5, xOf(f.time + f.airtime) - xOf(f.time)), height: Math.max(0.5, rowHeight - 2),
      fill: f.damaged ? "#d62728" : f.source > 0 ? colour(f.source - 1) : "#999" }, svg);
    const tip = element("title", {}, rect);
    tip.textContent = `${f.kind} from ${f.source > 0 ? `robot ${f.source}` : "?"} at ` +
      `${f.time.toFixed(3)} s, ${f.bytes} bytes, ${(f.airtime * 1000).toFixed(0)} ms` +
      (f.damaged ? ", damaged" : "");
  });
  const axis = element("text", { x: 40, y: 112 }, svg);
  axis.textContent = `0 s … ${end.toFixed(2)} s`;
  svg.dataset.frames = m.frames.length;
  for (const p of m.pairs) {
    const row = body.insertRow();
    for (const value of [p.robot, p.fitness, p.role, p.partner ?? ""]) {
      row.insertCell().textContent = value;
    }
  }
  drawLineage();
}

function drawLineage() {
  const svg = $("lineage");
  svg.textContent = "";
  const d = state.data;
  const robots = state.summary.robots;
  const width = svg.clientWidth || 600;
  const n = d.generations.length;
  const cell = Math.max(1, (width - 30) / Math.max(1, n));
  const height = 120 / robots;
  for (let r = 0; r < robots; r++) {
    const label = element("text", { x: 0, y: height * (r + 0.8) }, svg);
    label.textContent = `R${shownId(r)}`;
  }
  const slot = new Map(state.summary.shown_robots.map((id, r) => [id, r]));
  for (let i = 0; i < n; i++) {
    for (let r = 0; r < robots; r++) {
      const role = d.roles[i][r];
      const partner = d.partners[i][r];
      const donor = (role === "mate" || role === "copy") && partner ? (slot.get(partner) ?? partner - 1) : r;
      const attributes = { x: 30 + i * cell, y: r * height, width: cell, height: Math.max(0.5, height - 1),
                           fill: role === "dead" ? "#eee" : colour(donor) };
      if (role === "survive" && cell >= 3) Object.assign(attributes, { stroke: "#000", "stroke-width": 0.5 });
      element("rect", attributes, svg);
    }
  }
  element("rect", { x: 30 + state.generation * cell, y: 0, width: cell, height: 120,
                    fill: "none", stroke: "#d62728", "stroke-width": 1.5 }, svg);
}

async function showRobot() {
  state.robot = Number($("robot").value) || 1;
  const g = state.generation;
  $("robot-generation").textContent = g + 1;
  let info;
  try {
    info = await api(`/api/robot?replicate=${state.replicate}&generation=${g}&robot=${state.robot}`);
  } catch (error) {
    $("robot-facts").textContent = error.message;
    return;
  }
  if (g !== state.generation) return;
  const level = info.levels.map((l, i) => `${["Fast", "Medium", "Slow"][i]} ${l} (${info.velocities[i].toFixed(2)} m/s)`);
  // two significant digits below 0.1 %: a robot's coverage of a large arena is tiny
  const share = (v) => (v === null || v === undefined ? "–"
    : `${100 * v > 0 && 100 * v < 0.1 ? (100 * v).toPrecision(2) : (100 * v).toFixed(1)} %`);
  $("robot-facts").textContent = `fitness ${info.fitness ?? "–"}, ${info.distance === null ? "–" : info.distance.toFixed(2)} m, ` +
    `${info.collisions ?? "–"} collisions, coverage ${share(info.coverage)}, ` +
    `loop share ${share(info.loop_share)}; mating season: ${info.role}` +
    `${info.partner ? ` with robot ${info.partner}` : ""}; speed levels ${level.join(", ")}`;
  const sensors = $("sensors");
  sensors.textContent = "sensors: ";
  info.enabled.forEach((on, k) => {
    const span = document.createElement("span");
    span.className = on ? "on" : "off";
    span.textContent = `S${k + 1} ${on ? "on" : "off"}`;
    sensors.appendChild(span);
  });
  const bits = $("chromosome");
  bits.textContent = "";
  for (const [name, [start, stop]] of Object.entries(info.regions)) {
    const span = document.createElement("span");
    span.className = name;
    span.title = `${name}: bits ${start + 1}..${stop}`;
    span.textContent = info.chromosome.slice(start, stop);
    bits.appendChild(span);
  }
  bits.dataset.bits = info.chromosome.length;
  const body = $("table").tBodies[0];
  body.textContent = "";
  for (const name of state.summary.commands) {
    const row = body.insertRow();
    row.insertCell().textContent = name;
    const share = info.table[name];
    row.insertCell().textContent = share === undefined ? "" : `${(100 * share).toFixed(1)} %`;
    const bar = document.createElement("span");
    bar.className = "bar";
    bar.style.width = `${Math.round(120 * (share || 0))}px`;
    row.insertCell().appendChild(bar);
    row.insertCell().textContent = `${(100 * info.used[name]).toFixed(1)} %`;
  }
}

// ---------------------------------------------------------------- run: live

function listen() {
  if (state.socket) state.socket.close();
  const scheme = location.protocol === "https:" ? "wss" : "ws";
  const after = state.data.generations.length;
  const socket = new WebSocket(`${scheme}://${location.host}/api/live?replicate=${state.replicate}&after=${after}`);
  state.socket = socket;
  socket.onmessage = (event) => {
    const page = JSON.parse(event.data);
    if (page.replicate !== state.replicate || page.start !== state.data.generations.length) return;
    const following = state.data.generations.length === 0 ||
      state.generation === state.data.generations.length - 1;
    merge(state.data, page);
    refreshCharts();
    liveState();
    const last = state.data.generations.length - 1;
    $("generation").max = last;
    $("generation-label").textContent = `${state.generation + 1} of ${last + 1}`;
    if (following && !state.playing) showGeneration(last);
  };
}

function liveState() {
  const done = state.data.generations.length;
  const planned = state.summary.generations_planned;
  const node = $("live-state");
  node.textContent = `${done} / ${planned} generations` + (done < planned ? " · live" : "");
  node.classList.toggle("live", done < planned);
}

// ---------------------------------------------------------------- sweep

function showSweep(summary) {
  $("sweep-view").hidden = false;
  const points = summary.points;
  const length = Math.max(0, ...points.map((p) => p.median.length));
  const x = Array.from({ length }, (_, i) => i + 1);
  const data = [x];
  const series = [{ label: "generation" }];
  const bands = [];
  points.forEach((p, i) => {
    const pad = (values) => x.map((_, k) => (k < values.length ? values[k] : null));
    data.push(pad(p.median), pad(p.low), pad(p.high));
    const c = colour(i);
    series.push({ label: p.label, stroke: c, width: 2 },
                { label: `${p.label} 25 %`, stroke: c, width: 0.5, alpha: 0.4, show: true },
                { label: `${p.label} 75 %`, stroke: c, width: 0.5, alpha: 0.4, show: true });
    const base = 1 + 3 * i;
    bands.push({ series: [base + 2, base + 1], fill: `${c}22` });
  });
  state.charts.sweep = new uPlot({ width: chartWidth("sweep-chart"), height: 420, series, bands,
    axes: [{ label: "generation" }, { label: "population average fitness" }],
    scales: { x: { time: false } }, legend: { show: points.length <= 8 } }, data, $("sweep-chart"));
  state.sweepLines = points.length;
  const body = $("points").tBodies[0];
  for (const p of points) {
    const row = body.insertRow();
    row.insertCell().textContent = p.label;
    row.insertCell().textContent = p.replicates;
    const final = p.median.length ? p.median[p.median.length - 1] : null;
    row.insertCell().textContent = final === null ? "–" : final.toFixed(1);
  }
}

// ---------------------------------------------------------------- start

async function showRun(summary) {
  $("run-view").hidden = false;
  const choice = $("replicate");
  for (const b of summary.replicates) {
    const option = document.createElement("option");
    option.value = b;
    option.textContent = b + (summary.recorded_replicates.includes(b) ? " (seasons recorded)" : "");
    choice.appendChild(option);
  }
  $("replicate-choice").hidden = summary.replicates.length < 2;
  for (const r of summary.shown_robots) {
    const option = document.createElement("option");
    option.value = r;
    option.textContent = r;
    $("robot").appendChild(option);
  }
  state.replicate = summary.replicates.length ? summary.replicates[0] : 0;
  drawArena();
  await openReplicate();
  choice.addEventListener("change", async () => {
    state.replicate = Number(choice.value);
    await openReplicate();
  });
  $("generation").addEventListener("input", (e) => showGeneration(Number(e.target.value)));
  $("time").addEventListener("input", (e) => { state.sample = Number(e.target.value); drawSample(); });
  $("play").addEventListener("click", () => setPlaying(!state.playing));
  $("robot").addEventListener("change", showRobot);
  $("show-visited").addEventListener("change", drawVisited);
}

async function openReplicate() {
  document.body.dataset.ready = "loading";
  setPlaying(false);
  await loadGenerations();
  if (state.charts.fitness) {
    for (const name of ["fitness", "behaviour", "observer"]) state.charts[name].destroy();
  }
  drawCharts();
  liveState();
  await showGeneration(state.data.generations.length - 1);
  listen();
  document.body.dataset.ready = "run";
}

async function start() {
  try {
    const summary = await api("/api/summary");
    state.summary = summary;
    $("title").textContent = `embevo · ${summary.name}`;
    if (summary.kind === "sweep") {
      showSweep(summary);
      document.body.dataset.ready = "sweep";
      return;
    }
    $("caption").textContent = summary.caption;
    await showRun(summary);
  } catch (error) {
    problem(`The dashboard could not read the records: ${error.message}`);
    document.body.dataset.ready = "problem";
  }
}

start();
