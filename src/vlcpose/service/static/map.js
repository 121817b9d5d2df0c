// The live map of a vlcpose service: the site from above (GET /v1/site), each device's last pose
// with its 2-sigma ellipse, heading and trail (GET /v1/devices), kept live by the feed of new
// poses (GET /v1/feed, server-sent events read with fetch so that it carries the bearer token),
// and a photo dropped on the page located by POST /v1/locate. Plain JS, no build step.
"use strict";

const SVG = "http://www.w3.org/2000/svg";
const TRAIL = 50;            // positions drawn per device (the service keeps as many)
const MARGIN = 48;           // px around the room
const HEADING_PX = 28;       // length of the heading's tick
const FEED_RETRY_MS = 2000;  // wait before the feed is opened again

const state = {
  token: sessionStorage.getItem("vlcpose-token") || "",
  site: null,
  devices: new Map(),        // device (or "" for requests that named none) -> {last, trail: [[x, y, z]]}
  lastId: 0,
  view: null,                // world -> screen of the map: {scale, x0, y1, left, top}
  selected: null,            // the device of the close-up
};

const $ = (selector) => document.querySelector(selector);

function element(name, attributes = {}, parent = null) {
  const node = document.createElementNS(SVG, name);
  for (const [key, value] of Object.entries(attributes)) node.setAttribute(key, value);
  if (parent) parent.appendChild(node);
  return node;
}

class Unauthorised extends Error {}

async function api(path, options = {}) {
  const headers = Object.assign({}, options.headers || {});
  if (state.token) headers["Authorization"] = `Bearer ${state.token}`;
  const response = await fetch(path, Object.assign({}, options, {headers}));
  if (response.status === 401) {
    askForToken();
    throw new Unauthorised((await response.json()).detail);
  }
  return response;
}

function askForToken() {
  const form = $("#token-form");
  form.hidden = false;
  $("#feed-state").dataset.state = "down";
  $("#feed-state").textContent = "the service needs its token";
}

// ---- the map -------------------------------------------------------------------------------

function toScreen(x, y, view = state.view) {
  return [view.left + (x - view.x0) * view.scale, view.top + (view.y1 - y) * view.scale];
}

// The view that fits the world box [min, max] (x, y) into an SVG, centred.
function fitView(svg, min, max, margin) {
  const width = svg.clientWidth, height = svg.clientHeight;
  const scale = Math.min((width - 2 * margin) / (max[0] - min[0]), (height - 2 * margin) / (max[1] - min[1]));
  svg.setAttribute("viewBox", `0 0 ${width} ${height}`);
  return {scale, x0: min[0], y1: max[1], left: (width - scale * (max[0] - min[0])) / 2,
          top: (height - scale * (max[1] - min[1])) / 2};
}

// A round grid step (1, 2, 2.5 or 5 times a power of ten, m) that cuts `metres` in at most ten.
function niceStep(metres) {
  for (let power = -4; power <= 3; power++) {
    for (const mantissa of [1, 2, 2.5, 5]) {
      const step = mantissa * 10 ** power;
      if (metres / step <= 10) return step;
    }
  }
  return 1e4;
}

function drawSite() {
  const svg = $("#map");
  svg.replaceChildren();
  const {min, max, given} = state.site.bounds;
  state.view = fitView(svg, min, max, MARGIN);
  const [left, top] = toScreen(min[0], max[1]);
  const [right, bottom] = toScreen(max[0], min[1]);
  const base = element("g", {id: "site"}, svg);
  element("rect", {x: left, y: top, width: right - left, height: bottom - top,
                   class: given ? "room" : "room extent"}, base);
  const step = niceStep(Math.max(max[0] - min[0], max[1] - min[1]));
  for (let x = Math.ceil(min[0] / step) * step; x <= max[0] + 1e-9; x += step) {
    const [sx] = toScreen(x, 0);
    element("line", {x1: sx, y1: top, x2: sx, y2: bottom, class: "grid"}, base);
    element("text", {x: sx, y: bottom + 14, "text-anchor": "middle", class: "axis-label"}, base).textContent =
      `${+x.toFixed(2)}`;
  }
  for (let y = Math.ceil(min[1] / step) * step; y <= max[1] + 1e-9; y += step) {
    const [, sy] = toScreen(0, y);
    element("line", {x1: left, y1: sy, x2: right, y2: sy, class: "grid"}, base);
    element("text", {x: left - 6, y: sy + 4, "text-anchor": "end", class: "axis-label"}, base).textContent =
      `${+y.toFixed(2)}`;
  }
  element("text", {x: right, y: top - 8, "text-anchor": "end", class: "caption"}, base).textContent = given
    ? `room ${fmt(min, 2)} to ${fmt(max, 2)} m`
    : "no room given (--bounds): the site's extent and half a metre";
  const bar = element("g", {}, base);
  const [bx, by] = [left, top - 12];
  element("line", {x1: bx, y1: by, x2: bx + state.view.scale * step, y2: by, class: "scale-bar"}, bar);
  element("text", {x: bx + state.view.scale * step + 6, y: by + 4, class: "caption"}, bar).textContent =
    `${+step.toFixed(4)} m`;

  for (const luminaire of state.site.site.luminaires || []) {
    const corners = luminaire.vertices.map(([x, y]) => toScreen(x, y).join(",")).join(" ");
    const group = element("g", {class: "luminaire-group", "data-id": luminaire.id}, base);
    element("polygon", {points: corners, class: "luminaire"}, group);
    const cx = luminaire.vertices.reduce((s, v) => s + v[0], 0) / 4;
    const cy = luminaire.vertices.reduce((s, v) => s + v[1], 0) / 4;
    const [sx, sy] = toScreen(cx, cy);
    element("text", {x: sx, y: sy + 4, "text-anchor": "middle", class: "luminaire-label"}, group).textContent =
      `L${luminaire.id}${luminaire.kind === "leds" ? " (LEDs)" : ""}`;
  }
  (state.site.site.beacons || []).forEach((beacon, index) => {
    const [sx, sy] = toScreen(beacon.position[0], beacon.position[1]);
    const group = element("g", {class: "beacon-group", "data-index": index}, base);
    element("circle", {cx: sx, cy: sy, r: 6, class: "beacon", "data-x": beacon.position[0],
                       "data-y": beacon.position[1]}, group);
    element("text", {x: sx + 9, y: sy + 4, class: "beacon-label"}, group).textContent =
      `b${index} ${beacon.frequency} Hz`;
  });
  element("g", {id: "devices-layer"}, svg);
  drawDevices();
}

function colourOf(name) {
  let hash = 7;
  for (const c of name) hash = (hash * 31 + c.codePointAt(0)) >>> 0;
  return `hsl(${(hash * 137.5) % 360} 70% 42%)`;
}

// The 2-sigma ellipse of the position's (x, y) covariance: its semi-axes (m) and the major
// axis's angle from world X (rad).
function ellipseOf(covariance) {
  if (!covariance) return null;
  const a = covariance[3][3], b = covariance[3][4], c = covariance[4][4];
  if (![a, b, c].every(Number.isFinite)) return null;
  const mean = (a + c) / 2, spread = Math.sqrt(((a - c) / 2) ** 2 + b * b);
  return {major: 2 * Math.sqrt(Math.max(mean + spread, 0)), minor: 2 * Math.sqrt(Math.max(mean - spread, 0)),
          angle: 0.5 * Math.atan2(2 * b, a - c)};
}

// Where the top of the photo points, seen from above: the camera's -Y axis (pixel v decreasing)
// in the world's XY plane; none when that axis is near vertical.
function headingOf(rotation) {
  const hx = -rotation[0][1], hy = -rotation[1][1];
  const norm = Math.hypot(hx, hy);
  return norm < 0.1 ? null : [hx / norm, hy / norm];
}

// One device's trail, ellipse, heading, marker and label in `view`, into `parent`.
function drawDevice(parent, name, device, view, radius) {
  const last = device.last;
  const colour = colourOf(name || "(no device)");
  const group = element("g", {class: "device", "data-device": name}, parent);
  const points = device.trail.slice(-TRAIL).map(([x, y]) => toScreen(x, y, view));
  if (points.length > 1) {
    element("polyline", {points: points.map((p) => p.join(",")).join(" "), class: "trail", stroke: colour}, group);
  }
  for (const [sx, sy] of points.slice(0, -1)) {
    element("circle", {cx: sx, cy: sy, r: 2, class: "trail-point", fill: colour}, group);
  }
  const [x, y] = last.position;
  const [sx, sy] = toScreen(x, y, view);
  const ellipse = ellipseOf(last.covariance);
  if (ellipse) {
    const degrees = -ellipse.angle * 180 / Math.PI;  // the screen's y runs down
    element("ellipse", {cx: sx, cy: sy, rx: Math.max(ellipse.major * view.scale, 0.5),
                        ry: Math.max(ellipse.minor * view.scale, 0.5), class: "ellipse", fill: colour,
                        stroke: colour, transform: `rotate(${degrees} ${sx} ${sy})`,
                        "data-major-m": ellipse.major, "data-minor-m": ellipse.minor}, group);
  }
  const heading = headingOf(last.rotation);
  if (heading) {
    element("line", {x1: sx, y1: sy, x2: sx + HEADING_PX * heading[0], y2: sy - HEADING_PX * heading[1],
                     class: "heading", stroke: colour}, group);
  }
  element("circle", {cx: sx, cy: sy, r: radius, fill: colour,
                     class: last.status === "ok" ? "marker" : "marker doubtful",
                     "data-x": x, "data-y": y, "data-id": last.id, "data-status": last.status}, group);
  // Above and left of the marker: a beacon's label is right of the beacon, and a camera is often
  // right under one.
  element("text", {x: sx - radius - 2, y: sy - radius - 1, "text-anchor": "end", class: "device-label",
                   fill: colour}, group).textContent =
    `${name || "(no device)"}${last.status === "ok" ? "" : ` (${last.status})`}`;
  group.addEventListener("click", () => { state.selected = name; drawZoom(); });
  return group;
}

function drawDevices() {
  const layer = $("#devices-layer");
  if (!layer || !state.view) return;
  layer.replaceChildren();
  for (const [name, device] of [...state.devices.entries()].sort()) drawDevice(layer, name, device, state.view, 7);
  drawTable();
  drawZoom();
}

// The close-up: the followed device (the last clicked, else the last to report) at a scale that
// shows its ellipse, which on the room's map is often below a pixel.
function drawZoom() {
  const svg = $("#zoom");
  svg.replaceChildren();
  const entries = [...state.devices.entries()];
  if (!entries.length) return;
  const chosen = state.devices.has(state.selected) ? state.selected
    : entries.reduce((a, b) => (b[1].last.id > a[1].last.id ? b : a))[0];
  const device = state.devices.get(chosen);
  const [x, y] = device.last.position;
  const ellipse = ellipseOf(device.last.covariance);
  const half = Math.max(ellipse ? 2 * ellipse.major : 0, 0.005);
  const view = fitView(svg, [x - half, y - half], [x + half, y + half], 12);
  const step = niceStep(2 * half);
  for (let gx = Math.ceil((x - half) / step) * step; gx <= x + half; gx += step) {
    const [sx] = toScreen(gx, 0, view);
    element("line", {x1: sx, y1: 0, x2: sx, y2: svg.clientHeight, class: "grid"}, svg);
  }
  for (let gy = Math.ceil((y - half) / step) * step; gy <= y + half; gy += step) {
    const [, sy] = toScreen(0, gy, view);
    element("line", {x1: 0, y1: sy, x2: svg.clientWidth, y2: sy, class: "grid"}, svg);
  }
  drawDevice(svg, chosen, {last: device.last, trail: [device.last.position]}, view, 3);
  element("line", {x1: 12, y1: svg.clientHeight - 10, x2: 12 + step * view.scale, y2: svg.clientHeight - 10,
                   class: "scale-bar"}, svg);
  element("text", {x: 18 + step * view.scale, y: svg.clientHeight - 6, class: "caption"}, svg).textContent =
    `${+(100 * step).toFixed(2)} cm`;
  $("#close-up-device").textContent = chosen || "(no device)";
  $("#zoom-caption").textContent = ellipse
    ? `2σ ellipse ${(100 * ellipse.major).toFixed(2)} × ${(100 * ellipse.minor).toFixed(2)} cm;` +
      " click a device to follow it"
    : "no covariance; click a device to follow it";
}

function fmt(values, digits) {
  return `(${values.map((v) => (v === null ? "–" : v.toFixed(digits))).join(", ")})`;
}

function drawTable() {
  const body = $("#devices tbody");
  body.replaceChildren();
  const now = Date.now() / 1000;
  for (const [name, device] of [...state.devices.entries()].sort()) {
    const last = device.last;
    const row = document.createElement("tr");
    row.dataset.device = name;
    row.addEventListener("click", () => { state.selected = name; drawZoom(); });
    const ellipse = ellipseOf(last.covariance);
    const cells = [name || "(no device)", last.status, fmt(last.position, 3),
                   ellipse ? `${(100 * ellipse.major).toFixed(2)} × ${(100 * ellipse.minor).toFixed(2)}` : "–",
                   `${Math.max(0, Math.round(now - last.time))} s`];
    cells.forEach((text, k) => {
      const cell = document.createElement("td");
      cell.textContent = text;
      if (k === 0) {
        cell.className = "swatch";
        cell.style.setProperty("--colour", colourOf(name || "(no device)"));
      }
      row.appendChild(cell);
    });
    body.appendChild(row);
  }
}

// A record of the service (a feed event, a device entry or a located photo's answer).
function addRecord(record) {
  if (!record || !record.position || record.id === null || record.id === undefined) return;
  const name = record.device || "";
  const device = state.devices.get(name) || {last: null, trail: [], ids: new Set()};
  if (device.ids && device.ids.has(record.id)) return;
  if (!device.ids) device.ids = new Set();
  device.ids.add(record.id);
  if (!device.last || record.id > device.last.id) {
    device.last = record;
    device.trail.push(record.position);
    device.trail = device.trail.slice(-TRAIL);
  }
  state.devices.set(name, device);
  state.lastId = Math.max(state.lastId, record.id);
}

// ---- the feed ------------------------------------------------------------------------------

async function follow() {
  const status = $("#feed-state");
  try {
    const response = await api(`/v1/feed?after=${state.lastId}`, {headers: {Accept: "text/event-stream"}});
    if (!response.ok) throw new Error(`feed: HTTP ${response.status}`);
    status.dataset.state = "live";
    status.textContent = "live";
    const reader = response.body.getReader();
    const decoder = new TextDecoder();
    let buffer = "";
    for (;;) {
      const {value, done} = await reader.read();
      if (done) break;
      buffer += decoder.decode(value, {stream: true});
      let end;
      while ((end = buffer.indexOf("\n\n")) >= 0) {
        const block = buffer.slice(0, end);
        buffer = buffer.slice(end + 2);
        const data = block.split("\n").filter((l) => l.startsWith("data:")).map((l) => l.slice(5).trim()).join("\n");
        if (data) {
          addRecord(JSON.parse(data));
          drawDevices();
        }
      }
    }
    throw new Error("feed closed");
  } catch (error) {
    if (error instanceof Unauthorised) return;
    status.dataset.state = "down";
    status.textContent = `reconnecting (${error.message})`;
    setTimeout(follow, FEED_RETRY_MS);
  }
}

// ---- photos --------------------------------------------------------------------------------

async function locate(file) {
  const result = $("#result");
  result.dataset.status = "";
  result.textContent = `locating ${file.name}…`;
  const form = new FormData();
  form.append("photo", file, file.name);
  const device = $("#device").value.trim();
  if (device) form.append("device", device);
  try {
    const response = await api("/v1/locate", {method: "POST", body: form});
    const answer = await response.json();
    if (!response.ok) {
      result.dataset.status = "error";
      result.textContent = `${file.name}: HTTP ${response.status}: ${answer.detail}`;
      return;
    }
    result.dataset.status = answer.status === "ok" ? "ok" : "";
    const where = answer.position ? `at ${fmt(answer.position, 3)} m` : "no pose";
    result.textContent = `${file.name}: ${answer.status} ${where}\n${answer.reason}\n` +
      `${answer.beacons.length} beacons, ${(1000 * answer.timings.total_s).toFixed(0)} ms`;
    addRecord(Object.assign({time: Date.now() / 1000}, answer));
    drawDevices();
  } catch (error) {
    result.dataset.status = "error";
    result.textContent = `${file.name}: ${error.message}`;
  }
}

function acceptDrops() {
  let depth = 0;
  document.addEventListener("dragenter", (event) => {
    event.preventDefault();
    depth++;
    document.body.classList.add("dragging");
  });
  document.addEventListener("dragleave", () => { if (--depth <= 0) document.body.classList.remove("dragging"); });
  document.addEventListener("dragover", (event) => event.preventDefault());
  document.addEventListener("drop", (event) => {
    event.preventDefault();
    depth = 0;
    document.body.classList.remove("dragging");
    for (const file of event.dataTransfer.files) locate(file);
  });
  $("#photo").addEventListener("change", (event) => {
    for (const file of event.target.files) locate(file);
    event.target.value = "";
  });
}

// ---- start ---------------------------------------------------------------------------------

async function start() {
  try {
    const site = await (await api("/v1/site")).json();
    state.site = site;
    const beacons = (site.site.beacons || []).length, luminaires = (site.site.luminaires || []).length;
    $("#site-summary").textContent = `${beacons} beacons, ${luminaires} luminaires; camera ` +
      `${site.camera.width} × ${site.camera.height} px`;
    const known = await (await api("/v1/devices")).json();
    for (const device of known.devices) {
      const trail = device.trail;
      state.devices.set(device.device, {last: device, trail: trail.slice(), ids: new Set([device.id])});
    }
    state.lastId = Math.max(state.lastId, known.last_id);
    drawSite();
    follow();
  } catch (error) {
    if (!(error instanceof Unauthorised)) $("#site-summary").textContent = `cannot load the site: ${error.message}`;
  }
}

function init() {
  const match = location.hash.match(/token=([^&]+)/);
  if (match) {
    state.token = decodeURIComponent(match[1]);
    sessionStorage.setItem("vlcpose-token", state.token);
    history.replaceState(null, "", location.pathname);
  }
  $("#token-form").addEventListener("submit", (event) => {
    event.preventDefault();
    state.token = $("#token").value.trim();
    sessionStorage.setItem("vlcpose-token", state.token);
    $("#token-form").hidden = true;
    start();
  });
  window.addEventListener("resize", () => { if (state.site) drawSite(); });
  setInterval(drawTable, 5000);
  acceptDrops();
  start();
}

init();
