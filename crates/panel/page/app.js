// Tessera control panel: edits the running job's transfer function and camera over a
// WebSocket, shows its status each frame. Plain JavaScript, no build step.
"use strict";

const TOKEN = new URLSearchParams(location.search).get("token") || "";
const $ = (id) => document.getElementById(id);

// What the page knows; `window.tessera` exposes it to the end-to-end test.
const S = {
  hello: null,
  tf: null,
  status: null,
  applied: {},   // message id -> first frame that shows it
  errors: [],    // [{id, message}]
  nextId: 1,
  drag: null,    // what the pointer is dragging on the opacity canvas
  cdrag: null,   // ... on the colour bar
  selected: -1,  // selected colour point
  open: false,
};

// ---- ParaView's piecewise segment shape (DESIGN.md: midpoint m, sharpness σ) ----
function shape(t, m, sharp, y1, y2) {
  let s = t < m ? (m > 0 ? t / (2 * m) : 0.5) : (m < 1 ? 0.5 + (0.5 * (t - m)) / (1 - m) : 0.5);
  if (sharp < 0.01) return y1 + (y2 - y1) * s;
  if (sharp > 0.99) return s < 0.5 ? y1 : y2;
  const p = 1 + 10 * sharp;
  s = s < 0.5 ? 0.5 * Math.pow(2 * s, p) : 1 - 0.5 * Math.pow(2 - 2 * s, p);
  const ss = s * s, sss = ss * s;
  const h1 = 2 * sss - 3 * ss + 1, h2 = -2 * sss + 3 * ss, h3 = sss - 2 * ss + s, h4 = sss - ss;
  const slope = (1 - sharp) * (y2 - y1);
  const v = h1 * y1 + h2 * y2 + h3 * slope + h4 * slope;
  return Math.min(Math.max(v, Math.min(y1, y2)), Math.max(y1, y2));
}

function evalNodes(nodes, x, val) {
  if (!nodes.length) return 0;
  if (x <= nodes[0].x) return val(nodes[0]);
  const last = nodes[nodes.length - 1];
  if (x >= last.x) return val(last);
  let i = 1;
  while (nodes[i].x <= x) i++;
  const a = nodes[i - 1], b = nodes[i];
  if (b.x <= a.x) return val(b);
  return shape((x - a.x) / (b.x - a.x), a.midpoint, a.sharpness, val(a), val(b));
}

// ---- colour interpolation for the colour bar (RGB, HSV; Lab also stands in for Diverging) ----
function rgb2hsv([r, g, b]) {
  const mx = Math.max(r, g, b), mn = Math.min(r, g, b), d = mx - mn;
  let h = 0;
  if (d > 0) {
    if (mx === r) h = ((g - b) / d + 6) % 6;
    else if (mx === g) h = (b - r) / d + 2;
    else h = (r - g) / d + 4;
  }
  return [h / 6, mx > 0 ? d / mx : 0, mx];
}
function hsv2rgb([h, s, v]) {
  const h6 = ((h % 1) + 1) % 1 * 6, i = Math.floor(h6), f = h6 - i;
  const p = v * (1 - s), q = v * (1 - s * f), t = v * (1 - s * (1 - f));
  return [[v, t, p], [q, v, p], [p, v, t], [p, q, v], [t, p, v], [v, p, q]][i % 6];
}
const lin = (c) => (c <= 0.04045 ? c / 12.92 : Math.pow((c + 0.055) / 1.055, 2.4));
const gam = (c) => (c <= 0.0031308 ? 12.92 * c : 1.055 * Math.pow(c, 1 / 2.4) - 0.055);
function rgb2lab(c) {
  const [r, g, b] = c.map(lin);
  const x = (r * 0.4124 + g * 0.3576 + b * 0.1805) / 0.9505;
  const y = r * 0.2126 + g * 0.7152 + b * 0.0722;
  const z = (r * 0.0193 + g * 0.1192 + b * 0.9505) / 1.089;
  const f = (t) => (t > 0.008856 ? Math.cbrt(t) : 7.787 * t + 16 / 116);
  return [116 * f(y) - 16, 500 * (f(x) - f(y)), 200 * (f(y) - f(z))];
}
function lab2rgb([l, a, bb]) {
  const fy = (l + 16) / 116, fx = a / 500 + fy, fz = fy - bb / 200;
  const g = (t) => (t * t * t > 0.008856 ? t * t * t : (t - 16 / 116) / 7.787);
  const x = g(fx) * 0.9505, y = g(fy), z = g(fz) * 1.089;
  const r = 3.2406 * x - 1.5372 * y - 0.4986 * z;
  const gg = -0.9689 * x + 1.8758 * y + 0.0415 * z;
  const b = 0.0557 * x - 0.204 * y + 1.057 * z;
  return [r, gg, b].map((c) => Math.min(Math.max(gam(c), 0), 1));
}
function mix(space, c1, c2, s) {
  const m = (a, b) => a.map((v, i) => v + (b[i] - v) * s);
  if (space === "RGB") return m(c1, c2);
  if (space === "HSV") {
    const a = rgb2hsv(c1), b = rgb2hsv(c2);
    if (Math.abs(a[0] - b[0]) > 0.5) { if (a[0] < b[0]) a[0] += 1; else b[0] += 1; }
    return hsv2rgb(m(a, b));
  }
  return lab2rgb(m(rgb2lab(c1), rgb2lab(c2)));
}
function colorAt(tf, x) {
  const c = tf.colors;
  if (!c.length) return [0, 0, 0];
  const rgb = (p) => [p.r, p.g, p.b];
  if (x <= c[0].x) return rgb(c[0]);
  if (x >= c[c.length - 1].x) return rgb(c[c.length - 1]);
  let i = 1;
  while (c[i].x <= x) i++;
  const a = c[i - 1], b = c[i];
  if (b.x <= a.x) return rgb(b);
  const s = shape((x - a.x) / (b.x - a.x), a.midpoint, a.sharpness, 0, 1);
  return mix(tf.color_space, rgb(a), rgb(b), s);
}
const hex = (c) => "#" + c.map((v) => Math.round(Math.min(Math.max(v, 0), 1) * 255).toString(16).padStart(2, "0")).join("");
const unhex = (h) => [1, 3, 5].map((i) => parseInt(h.slice(i, i + 2), 16) / 255);

// ---- geometry of the opacity canvas ----
const cv = $("opacity"), cx = cv.getContext("2d");
const PAD = 10;
const W = () => cv.width - 2 * PAD, H = () => cv.height - 2 * PAD;
const lo = () => S.tf.range[0], hi = () => S.tf.range[1];
const toPx = (x) => PAD + ((x - lo()) / (hi() - lo())) * W();
const toPy = (y) => PAD + (1 - y) * H();
const fromPx = (px) => lo() + ((px - PAD) / W()) * (hi() - lo());
const fromPy = (py) => 1 - (py - PAD) / H();
const clamp = (v, a, b) => Math.min(Math.max(v, a), b);

function handlePos(i) {
  const a = S.tf.opacity[i], b = S.tf.opacity[i + 1];
  const x = a.x + a.midpoint * (b.x - a.x);
  return [toPx(x), toPy(evalNodes(S.tf.opacity, x, (n) => n.opacity))];
}

function drawOpacity() {
  cx.clearRect(0, 0, cv.width, cv.height);
  if (!S.tf) return;
  const hist = S.hello ? S.hello.histogram : [];
  if (hist.length && S.hello) {
    const [dlo, dhi] = S.hello.data_range;
    const top = Math.log1p(Math.max(...hist));
    cx.fillStyle = "#3a4048";
    hist.forEach((n, i) => {
      const x0 = toPx(dlo + ((dhi - dlo) * i) / hist.length);
      const x1 = toPx(dlo + ((dhi - dlo) * (i + 1)) / hist.length);
      const h = top > 0 ? (Math.log1p(n) / top) * H() : 0;
      cx.fillRect(x0, PAD + H() - h, Math.max(1, x1 - x0 - 1), h);
    });
  }
  cx.strokeStyle = "#eee";
  cx.lineWidth = 2;
  cx.beginPath();
  for (let px = PAD; px <= PAD + W(); px++) {
    const y = evalNodes(S.tf.opacity, fromPx(px), (n) => n.opacity);
    if (px === PAD) cx.moveTo(px, toPy(y)); else cx.lineTo(px, toPy(y));
  }
  cx.stroke();
  const nodes = S.tf.opacity;
  for (let i = 0; i + 1 < nodes.length; i++) {
    const [hx, hy] = handlePos(i);
    cx.fillStyle = "#fc6";
    cx.beginPath();
    cx.moveTo(hx, hy - 5); cx.lineTo(hx + 5, hy); cx.lineTo(hx, hy + 5); cx.lineTo(hx - 5, hy);
    cx.fill();
  }
  nodes.forEach((n) => {
    cx.fillStyle = hex(colorAt(S.tf, n.x));
    cx.strokeStyle = "#fff";
    cx.lineWidth = 1.5;
    cx.beginPath();
    cx.arc(toPx(n.x), toPy(n.opacity), 6, 0, 2 * Math.PI);
    cx.fill();
    cx.stroke();
  });
}

const bar = $("colorbar"), bx = bar.getContext("2d");
function drawBar() {
  bx.clearRect(0, 0, bar.width, bar.height);
  if (!S.tf) return;
  for (let px = PAD; px < PAD + W(); px++) {
    bx.fillStyle = hex(colorAt(S.tf, fromPx(px + 0.5)));
    bx.fillRect(px, 0, 1, 20);
  }
  S.tf.colors.forEach((c, i) => {
    const x = toPx(c.x);
    bx.fillStyle = hex([c.r, c.g, c.b]);
    bx.strokeStyle = i === S.selected ? "#fc6" : "#fff";
    bx.lineWidth = i === S.selected ? 2.5 : 1;
    bx.beginPath();
    bx.moveTo(x, 20); bx.lineTo(x + 6, 33); bx.lineTo(x - 6, 33); bx.closePath();
    bx.fill(); bx.stroke();
  });
}

function redraw() {
  drawOpacity();
  drawBar();
  if (S.tf) {
    $("tf-name").textContent = S.tf.name ? `(${S.tf.name})` : "";
    $("space").value = S.tf.color_space;
    const c = S.tf.colors[S.selected];
    $("point-color").disabled = !c;
    if (c) $("point-color").value = hex([c.r, c.g, c.b]);
  }
}

// ---- messages ----
let ws = null;
function send(msg) {
  const id = S.nextId++;
  if (ws && ws.readyState === WebSocket.OPEN) ws.send(JSON.stringify({ ...msg, id }));
  else showError(id, "not connected");
  return id;
}
let tfQueued = false;
function sendTf() {
  // At most one transfer function per animation frame while dragging.
  if (tfQueued) return;
  tfQueued = true;
  requestAnimationFrame(() => {
    tfQueued = false;
    S.lastTfId = send({ type: "set_tf", tf: S.tf });
  });
}
function showError(id, message) {
  S.errors.push({ id, message });
  const li = document.createElement("li");
  li.textContent = (id != null ? `#${id}: ` : "") + message;
  $("errors").prepend(li);
}

function onMessage(ev) {
  let m;
  try { m = JSON.parse(ev.data); } catch (e) { return showError(null, "bad message from the job"); }
  switch (m.type) {
    case "hello": {
      S.hello = m;
      const sel = $("preset");
      sel.innerHTML = "";
      m.presets.forEach((p) => { const o = document.createElement("option"); o.textContent = p; sel.append(o); });
      $("data-range").textContent = `data: ${m.data_range[0].toPrecision(6)} to ${m.data_range[1].toPrecision(6)}`;
      $("s-ranks").textContent = m.ranks;
      $("s-tiles").textContent = m.tiles;
      redraw();
      break;
    }
    case "state":
      if (!S.drag && !S.cdrag) {
        S.tf = m.tf;
        if (S.selected >= S.tf.colors.length) S.selected = -1;
        $("range-min").value = S.tf.range[0];
        $("range-max").value = S.tf.range[1];
        redraw();
      }
      break;
    case "status": {
      S.status = m;
      $("status").textContent = `frame ${m.frame} · ${m.lod} · ${m.frame_ms.toFixed(1)} ms · ${m.fps.toFixed(1)} fps`;
      $("s-frame").textContent = m.frame;
      $("s-lod").textContent = m.lod + (m.lod_enabled ? "" : " (LOD off)");
      $("s-ms").textContent = m.frame_ms.toFixed(2) + " ms";
      $("s-fps").textContent = m.fps.toFixed(1);
      $("s-tets").textContent = m.tets_per_s.toExponential(3);
      $("s-ranks").textContent = m.ranks;
      $("s-tiles").textContent = m.tiles;
      $("lod").checked = m.lod_enabled;
      break;
    }
    case "applied":
      if (m.id != null) S.applied[m.id] = m.frame;
      break;
    case "error":
      showError(m.id, m.message);
      break;
  }
}

function connect() {
  ws = new WebSocket(`ws://${location.hostname}:${window.TESSERA_WS_PORT}/?token=${encodeURIComponent(TOKEN)}`);
  ws.onopen = () => { S.open = true; $("conn").textContent = "connected"; $("conn").className = "ok"; };
  ws.onclose = () => {
    S.open = false;
    $("conn").textContent = "disconnected (the job ended?)";
    $("conn").className = "bad";
  };
  ws.onmessage = onMessage;
}

// ---- opacity editing ----
function pos(ev, el) {
  const r = el.getBoundingClientRect();
  return [ev.clientX - r.left, ev.clientY - r.top];
}
function hitNode(px, py) {
  return S.tf.opacity.findIndex((n) => Math.hypot(toPx(n.x) - px, toPy(n.opacity) - py) <= 7);
}
function hitHandle(px, py) {
  for (let i = 0; i + 1 < S.tf.opacity.length; i++) {
    const [hx, hy] = handlePos(i);
    if (Math.abs(hx - px) + Math.abs(hy - py) <= 7) return i;
  }
  return -1;
}
cv.addEventListener("mousedown", (ev) => {
  if (!S.tf) return;
  const [px, py] = pos(ev, cv);
  let i = hitNode(px, py);
  if (i >= 0) { S.drag = { kind: "node", i }; return; }
  i = hitHandle(px, py);
  if (i >= 0) {
    S.drag = { kind: "handle", i, y0: py, sharp0: S.tf.opacity[i].sharpness };
    return;
  }
  const x = clamp(fromPx(px), lo(), hi()), y = clamp(fromPy(py), 0, 1);
  const nodes = S.tf.opacity;
  let at = nodes.findIndex((n) => n.x > x);
  if (at <= 0) return; // outside the end nodes
  nodes.splice(at, 0, { x, opacity: y, midpoint: 0.5, sharpness: 0 });
  S.drag = { kind: "node", i: at };
  redraw();
  sendTf();
});
window.addEventListener("mousemove", (ev) => {
  if (S.drag) {
    const [px, py] = pos(ev, cv);
    const nodes = S.tf.opacity, d = S.drag;
    if (d.kind === "node") {
      const n = nodes[d.i];
      n.opacity = clamp(fromPy(py), 0, 1);
      if (d.i > 0 && d.i < nodes.length - 1) n.x = clamp(fromPx(px), nodes[d.i - 1].x, nodes[d.i + 1].x);
    } else {
      const a = nodes[d.i], b = nodes[d.i + 1];
      if (b.x > a.x) a.midpoint = clamp((fromPx(px) - a.x) / (b.x - a.x), 0.01, 0.99);
      a.sharpness = clamp(d.sharp0 + (d.y0 - py) / 100, 0, 1);
    }
    redraw();
    sendTf();
  } else if (S.cdrag) {
    const [px] = pos(ev, bar);
    const c = S.tf.colors, i = S.cdrag.i;
    if (i > 0 && i < c.length - 1) {
      c[i].x = clamp(fromPx(px), c[i - 1].x, c[i + 1].x);
      redraw();
      sendTf();
    }
  }
});
window.addEventListener("mouseup", () => {
  if (S.drag || S.cdrag) {
    S.drag = null;
    S.cdrag = null;
    sendTf();
  }
});
cv.addEventListener("dblclick", (ev) => {
  if (!S.tf) return;
  const [px, py] = pos(ev, cv);
  const i = hitNode(px, py);
  if (i > 0 && i < S.tf.opacity.length - 1) {
    S.tf.opacity.splice(i, 1);
    redraw();
    sendTf();
  }
});

// ---- colour editing ----
function hitColor(px) {
  return S.tf.colors.findIndex((c) => Math.abs(toPx(c.x) - px) <= 6);
}
bar.addEventListener("mousedown", (ev) => {
  if (!S.tf) return;
  const [px] = pos(ev, bar);
  let i = hitColor(px);
  if (i < 0) {
    const x = clamp(fromPx(px), lo(), hi());
    i = S.tf.colors.findIndex((c) => c.x > x);
    if (i <= 0) return;
    const [r, g, b] = colorAt(S.tf, x);
    S.tf.colors.splice(i, 0, { x, r, g, b, midpoint: 0.5, sharpness: 0 });
    sendTf();
  }
  S.selected = i;
  S.cdrag = { i };
  redraw();
});
bar.addEventListener("dblclick", (ev) => {
  if (!S.tf) return;
  const i = hitColor(pos(ev, bar)[0]);
  if (i > 0 && i < S.tf.colors.length - 1) {
    S.tf.colors.splice(i, 1);
    S.selected = -1;
    redraw();
    sendTf();
  }
});
$("point-color").addEventListener("input", (ev) => {
  const c = S.tf && S.tf.colors[S.selected];
  if (!c) return;
  [c.r, c.g, c.b] = unhex(ev.target.value);
  redraw();
  sendTf();
});
$("space").addEventListener("change", (ev) => {
  if (!S.tf) return;
  S.tf.color_space = ev.target.value;
  redraw();
  sendTf();
});

// ---- buttons ----
$("load-preset").addEventListener("click", () => { S.lastPresetId = send({ type: "preset", name: $("preset").value }); });
$("apply-range").addEventListener("click", () => {
  send({ type: "range", min: parseFloat($("range-min").value), max: parseFloat($("range-max").value) });
});
$("rescale").addEventListener("click", () => send({ type: "rescale" }));
$("lod").addEventListener("change", (ev) => send({ type: "lod", on: ev.target.checked }));
const camera = (op) => { S.lastCameraId = send({ type: "camera", op }); };
document.querySelectorAll("[data-cam]").forEach((b) => b.addEventListener("click", () => camera("reset")));
document.querySelectorAll("[data-view]").forEach((b) =>
  b.addEventListener("click", () => camera({ view: { axis: b.dataset.view } })));
document.querySelectorAll("[data-move]").forEach((b) =>
  b.addEventListener("click", () => {
    const k = b.dataset.move, v = parseFloat($(k).value);
    camera(k === "dolly" ? { dolly: { factor: v } } : { [k]: { deg: v } });
  }));
$("load-tf").addEventListener("change", async (ev) => {
  const f = ev.target.files[0];
  if (!f) return;
  const text = await f.text();
  const format = /\.json$/i.test(f.name) ? "paraview" : "toml";
  S.lastLoadId = send({ type: "load_tf", format, text });
  ev.target.value = "";
});
$("load-camera").addEventListener("change", async (ev) => {
  const f = ev.target.files[0];
  if (!f) return;
  S.lastCameraId = send({ type: "load_camera", text: await f.text() });
  ev.target.value = "";
});
const q = `?token=${encodeURIComponent(TOKEN)}`;
$("save-toml").href = "/tf.toml" + q;
$("save-json").href = "/tf.json" + q;
$("screenshot").href = "/screenshot.png" + q;
$("save-camera-toml").href = "/camera.toml" + q;
$("save-camera-pvcc").href = "/camera.pvcc" + q;

// For tests and scripts: read-only views of the state and the canvas positions of nodes.
window.tessera = {
  get status() { return S.status; },
  get tf() { return S.tf; },
  get hello() { return S.hello; },
  get errors() { return S.errors; },
  get open() { return S.open; },
  get lastTfId() { return S.lastTfId; },
  get lastPresetId() { return S.lastPresetId; },
  get lastLoadId() { return S.lastLoadId; },
  get lastCameraId() { return S.lastCameraId; },
  appliedFrame(id) { return S.applied[id]; },
  send,
  nodeOnPage(i) {
    const r = cv.getBoundingClientRect(), n = S.tf.opacity[i];
    return { x: r.left + toPx(n.x), y: r.top + toPy(n.opacity) };
  },
  pointOnPage(x, y) {
    const r = cv.getBoundingClientRect();
    return { x: r.left + toPx(x), y: r.top + toPy(y) };
  },
};

connect();
