// GUARD's station page: the farm on a Leaflet map in the farm's local
// metres (no tiles: nothing is fetched from outside the station), the
// drones, deer tracks and detections live over a WebSocket, the timeline,
// alerts, the camera's latest frame with its boxes, the report, and
// operator commands sent with the token. The page decides nothing: it
// shows what the station publishes and forwards what the operator asks.
"use strict";

const $ = (id) => document.getElementById(id);
// What a test (or a curious operator) can read of the page's state.
const seen = { states: 0, events: 0, detections: 0, confirmed: 0, drones: {}, lastCommand: null, frames: 0, image: false };
window.guardStation = seen;

const map = L.map("map", { crs: L.CRS.Simple, minZoom: -4, maxZoom: 4, zoomSnap: 0.25, attributionControl: false });
const ll = (p) => [p[1], p[0]]; // local [east, north] metres -> Leaflet [lat, lng]
const layers = {
  farm: L.layerGroup().addTo(map),
  tours: L.layerGroup().addTo(map),
  deer: L.layerGroup().addTo(map),
  tracks: L.layerGroup().addTo(map),
  drones: L.layerGroup().addTo(map),
};
const trails = {};
const droneMarkers = {};
let setup = null;
let lastFrame = null;

function drawSetup(s) {
  setup = s;
  $("source").textContent = s.source === "twin" ? "twin (simulated)" : "live flight";
  layers.farm.clearLayers();
  layers.tours.clearLayers();
  const m = s.map || {};
  if (m.boundary && m.boundary.length) {
    const rings = [m.boundary.map(ll)].concat((m.holes || []).map((h) => h.map(ll)));
    const b = L.polygon(rings, { color: "#7fbf7f", weight: 2, fillColor: "#2f5a36", fillOpacity: 0.35 }).addTo(layers.farm);
    map.fitBounds(b.getBounds(), { padding: [20, 20] });
  }
  for (const o of m.obstacles || []) {
    L.polygon(o.outline.map(ll), { color: "#a0785a", weight: 1, fillOpacity: 0.6 })
      .bindTooltip(`${o.kind}, ${o.height_m} m`).addTo(layers.farm);
  }
  for (const z of m.no_fly || []) {
    L.polygon(z.map(ll), { color: "#e0533a", weight: 1, dashArray: "4 3", fillOpacity: 0.2 }).bindTooltip("no-fly zone").addTo(layers.farm);
  }
  for (const z of m.non_observable || []) {
    L.polygon(z.map(ll), { color: "#888", weight: 1, fillOpacity: 0.15 }).bindTooltip("not observed").addTo(layers.farm);
  }
  for (const st of m.stations || []) {
    L.circleMarker(ll(st.at), { radius: 7, color: "#f0d040", weight: 2, fillOpacity: 0.8 }).bindTooltip(`dock ${st.id}`).addTo(layers.farm);
  }
  (m.tours || []).forEach((t, k) => {
    if (t.length) L.polyline(t.map(ll), { color: k ? "#5aa0e0" : "#60c0f0", weight: 1, opacity: 0.6 }).addTo(layers.tours);
  });
  const sel = $("drone");
  sel.innerHTML = "";
  for (let d = 1; d <= s.drones; d++) sel.add(new Option(`drone ${d}`, String(d)));
}

const fmtTime = (us) => new Date(us / 1000).toISOString().slice(11, 19) + "Z";

function drawState(msg) {
  const st = msg.state;
  seen.states++;
  seen.lastState = st;
  seen.lagMs = Date.now() - msg.sent_ms;
  $("clock").textContent = fmtTime(st.time);
  if (st.window) $("window").textContent = `patrol ${fmtTime(st.window[0])} – ${fmtTime(st.window[1])}`;
  layers.deer.clearLayers();
  for (const p of st.deer_truth || []) {
    L.circleMarker(ll(p), { radius: 3, color: "#d08040", weight: 1, fillOpacity: 0.9, className: "deer" }).addTo(layers.deer);
  }
  layers.tracks.clearLayers();
  const cards = [];
  st.drones.forEach((d) => {
    const m = d.mission;
    const id = m.drone;
    const pos = d.position_m;
    seen.drones[id] = { position_m: pos, status: m.status, paused: m.paused, stopped: m.stopped, returning: m.returning };
    if (!droneMarkers[id]) {
      droneMarkers[id] = L.circleMarker(ll(pos), { radius: 8, color: "#fff", weight: 2, fillColor: "#f08a24", fillOpacity: 1, className: `drone drone-${id}` })
        .bindTooltip(`drone ${id}`, { permanent: true, direction: "right", className: "drone-label" }).addTo(layers.drones);
      trails[id] = L.polyline([], { color: "#f08a24", weight: 2, opacity: 0.7 }).addTo(layers.drones);
    }
    droneMarkers[id].setLatLng(ll(pos));
    droneMarkers[id].setStyle({ fillColor: d.deterrent ? "#ff3030" : "#f08a24" });
    const tr = trails[id];
    tr.addLatLng(ll(pos));
    const pts = tr.getLatLngs();
    if (pts.length > 600) tr.setLatLngs(pts.slice(-600));
    for (const t of m.tracks) {
      L.circleMarker(ll(t.position_m), { radius: t.confirmed ? 7 : 5, color: t.confirmed ? "#ff4040" : "#ffd040", weight: 2, fill: false, className: "track" })
        .bindTooltip(`track ${t.id} (${(t.confidence * 100).toFixed(0)} %)${t.confirmed ? ", confirmed" : ""}`).addTo(layers.tracks);
    }
    const soc = Math.round(m.soc * 100);
    const what = m.returning ? `returning (${m.returning})` : m.deterring != null ? `deterring track ${m.deterring}` : m.status;
    cards.push(`<div class="drone" id="drone-card-${id}"><span class="name">Drone ${id}</span>
      <span class="muted">doing</span><span class="status">${what}${m.paused ? ", paused" : ""}${m.stopped ? ", stopped by operator" : ""}</span>
      <span class="muted">battery</span><span>${soc} %<div class="bar ${soc < 30 ? "low" : ""}"><div data-soc="${soc}"></div></div></span>
      <span class="muted">dock</span><span>${d.charging ? "charging" : m.charger.replace(/_/g, " ")}</span>
      <span class="muted">laps</span><span>${m.laps}</span>
      <span class="muted">links</span><span>${m.link_up ? "flight controller up" : "<b>flight controller lost</b>"}, GPS ${m.gps_ok ? "ok" : "<b>degraded</b>"}, detector ${m.detector_ok ? "ok" : "<b>silent</b>"}</span></div>`);
    if (d.last_frame && (!lastFrame || d.last_frame.taken_at !== lastFrame.taken_at)) {
      lastFrame = d.last_frame;
      seen.detections += d.last_frame.detections.length;
      drawFrame(d.last_frame, id);
    }
  });
  $("drones").innerHTML = "<h2>Drones</h2>" + cards.join("");
  // Widths through the CSSOM: the station's CSP allows no inline style.
  for (const bar of document.querySelectorAll("#drones [data-soc]")) bar.style.width = `${bar.dataset.soc}%`;
}

// Recent frames with boxes, by the time they were taken, so a rendered
// image (drawn at most once a second) gets the boxes of its own moment.
const boxesAt = new Map();

function cameraSize() {
  const c = setup && setup.map && setup.map.camera;
  return c ? [c.width_px, c.height_px] : [640, 480];
}

function drawBoxes(g, f, sx, sy) {
  g.lineWidth = 3;
  g.font = "16px sans-serif";
  for (const d of f.detections) {
    const [x0, y0, x1, y1] = d.bbox_px;
    g.strokeStyle = "#ff4040";
    g.strokeRect(x0 * sx, y0 * sy, (x1 - x0) * sx, (y1 - y0) * sy);
    g.fillStyle = "#ff4040";
    g.fillText(`deer ${(d.confidence * 100).toFixed(0)} %`, x0 * sx, Math.max(16, y0 * sy - 4));
  }
}

// Boxes alone, until an image of that moment arrives.
function drawFrame(f, drone) {
  boxesAt.set(f.taken_at, f);
  if (boxesAt.size > 60) boxesAt.delete(boxesAt.keys().next().value);
  const c = $("frame");
  const [w, h] = cameraSize();
  c.height = Math.round(c.width * h / w);
  const g = c.getContext("2d");
  if (!seen.image) {
    g.fillStyle = "#0a0f0d";
    g.fillRect(0, 0, c.width, c.height);
    drawBoxes(g, f, c.width / w, c.height / h);
  }
  $("frame-info").textContent = `drone ${drone}, ${fmtTime(f.taken_at)}: ${f.detections.length} detection(s)`;
}

// A rendered or captured image, with the boxes of its moment when known.
function drawImage(msg) {
  const img = new Image();
  img.onload = () => {
    const c = $("frame");
    const [w, h] = cameraSize();
    c.height = Math.round(c.width * h / w);
    const g = c.getContext("2d");
    g.drawImage(img, 0, 0, c.width, c.height);
    const f = msg.meta && boxesAt.get(msg.meta.taken_at);
    if (f) drawBoxes(g, f, c.width / w, c.height / h);
    seen.image = true;
    seen.frames++;
    if (msg.meta) $("frame-info").textContent = `drone ${msg.meta.drone}, ${fmtTime(msg.meta.taken_at)}: ${f ? f.detections.length : 0} detection(s)`;
  };
  img.src = `/api/frame?n=${msg.n}`;
}

const ALERTS = {
  fault: (l) => `${l.fault.replace(/_/g, " ")}: ${l.detail}`,
  landed_away: (l) => `landed away from the pad, ${l.distance_m.toFixed(1)} m off`,
  docking_abandoned: () => "docking abandoned: look at the contacts",
  landing_diverted: () => "precision landing failed: landed beside the dock",
  violation: (l) => `safety rule broken: ${l.kind} (${l.detail})`,
  takeover: (l) => `the flight controller took the vehicle (${l.cause})`,
};

function addAlert(text) {
  const ul = $("alerts");
  const none = ul.querySelector(".none");
  if (none) none.remove();
  const li = document.createElement("li");
  li.textContent = text;
  ul.prepend(li);
  while (ul.children.length > 30) ul.lastChild.remove();
}

function describe(l) {
  const k = l.event || l.world;
  const rest = Object.entries(l).filter(([key]) => !["t_us", "drone", "event", "world"].includes(key))
    .map(([key, v]) => `${key} ${typeof v === "number" ? +v.toFixed(2) : JSON.stringify(v)}`).join(", ");
  return `${k}${rest ? ": " + rest : ""}`;
}

function addLine(kind, l) {
  const li = document.createElement("li");
  if (kind === "command") {
    li.className = "command";
    li.textContent = `(wall ${new Date(l.wall_ms).toISOString().slice(11, 19)}Z) command ${JSON.stringify(l.command)} from ${l.from}: ${l.outcome}`;
  } else {
    seen.events++;
    const k = l.event || l.world;
    if (k === "deer_confirmed") seen.confirmed++;
    if (k === "weather" || k === "no_go" && /^weather/.test(l.reason || "")) addAlert(`weather no-go: ${l.reason}`);
    if (ALERTS[k]) { li.className = "fault"; addAlert(`${fmtTime(l.t_us)} drone ${l.drone}: ${ALERTS[k](l)}`); }
    li.textContent = `${fmtTime(l.t_us)} ${l.drone ? "drone " + l.drone + " " : ""}${describe(l)}`;
    li.dataset.kind = k;
  }
  const ol = $("timeline");
  ol.prepend(li);
  while (ol.children.length > 400) ol.lastChild.remove();
}

function drawReport(r) {
  $("report").hidden = false;
  const rows = Object.entries(r.summary).map(([k, v]) => `<tr><td class="muted">${k.replace(/_/g, " ")}</td><td>${typeof v === "number" ? +v.toFixed(3) : v}</td></tr>`);
  $("report-table").innerHTML = rows.join("");
  $("report-plots").innerHTML = r.files.map((f) => `<img alt="${f}" src="/api/report/${encodeURIComponent(f)}">`).join("");
}

function connect() {
  const ws = new WebSocket(`${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/api/live`);
  ws.onopen = () => { $("conn").textContent = "live"; $("conn").className = "pill ok"; };
  ws.onclose = () => { $("conn").textContent = "reconnecting"; $("conn").className = "pill bad"; setTimeout(connect, 1000); };
  ws.onmessage = (e) => {
    const msg = JSON.parse(e.data);
    if (msg.type === "setup") drawSetup(msg);
    else if (msg.type === "state") drawState(msg);
    else if (msg.type === "event" || msg.type === "command") addLine(msg.type, msg.line);
    else if (msg.type === "report") drawReport(msg);
    else if (msg.type === "frame") drawImage(msg);
  };
}

function nonce() {
  if (window.crypto && crypto.randomUUID) return crypto.randomUUID();
  return `${Date.now()}-${Math.random().toString(36).slice(2)}`;
}

async function send(request) {
  const token = $("token").value.trim();
  sessionStorage.setItem("guard-token", token);
  const body = { drone: Number($("drone").value || 1), request, nonce: nonce() };
  const r = await fetch("/api/command", {
    method: "POST",
    headers: { "Content-Type": "application/json", ...(token ? { Authorization: `Bearer ${token}` } : {}) },
    body: JSON.stringify(body),
  });
  const answer = await r.json().catch(() => ({}));
  seen.lastCommand = { request, status: r.status, answer };
  $("cmd-result").textContent = r.ok ? `${request.replace(/_/g, " ")}: accepted (#${answer.accepted})` : `${request.replace(/_/g, " ")}: refused (${r.status}): ${answer.error || ""}`;
}

for (const b of document.querySelectorAll("button[data-request]")) b.addEventListener("click", () => send(b.dataset.request));
$("token").value = sessionStorage.getItem("guard-token") || "";
connect();
