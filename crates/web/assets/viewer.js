// The page of `meshgaze view`: the runs found, the selected maps side by side, one camera per
// view (kept in step when "sync cameras" is on), colormap, gamma, per-face display, texture,
// colour bar and snapshot. Geometry and maps arrive as little-endian typed arrays.
"use strict";

const query = new URLSearchParams(location.search);
const canvas = document.getElementById("canvas");
const renderer = new Renderer(canvas);
const $ = (id) => document.getElementById(id);
const state = { catalog: null, tables: {}, meshes: {}, maps: {}, views: [], pending: false, moving: false };

function settings() {
  return {
    colormap: $("colormap").value,
    gamma: parseFloat($("gamma").value),
    perFace: $("per-face").checked,
    lit: $("lit").checked,
    normalize: $("normalize").checked,
    texture: $("texture").checked,
    moving: state.moving,
  };
}

async function fetchOk(url) {
  const r = await fetch(url);
  if (!r.ok) throw new Error(`${url}: ${r.status} ${(await r.text()).trim()}`);
  return r;
}
const floats = async (url) => new Float32Array(await (await fetchOk(url)).arrayBuffer());

// A mesh is fetched once and shared by every map on it.
function mesh(id) {
  if (!state.meshes[id]) {
    state.meshes[id] = (async () => {
      const info = await (await fetchOk(`/api/meshes/${id}`)).json();
      const [positions, indices, uvs] = await Promise.all([
        floats(`/api/meshes/${id}/positions`),
        fetchOk(`/api/meshes/${id}/faces`).then(async (r) => new Uint32Array(await r.arrayBuffer())),
        info.uvs ? floats(`/api/meshes/${id}/uvs`) : null,
      ]);
      const m = { id, ...info, positions, indices, uvs, up: state.catalog.meshes[id].up };
      m.bounds = bounds(positions);
      renderer.upload(m);
      if (info.texture) {
        const blob = await (await fetchOk(`/api/meshes/${id}/texture`)).blob();
        renderer.setPicture(m, await createImageBitmap(blob));
        $("texture").disabled = false;
      }
      return m;
    })();
  }
  return state.meshes[id];
}

async function fetchMap(id) {
  const r = await fetchOk(`/api/maps/${id}`);
  const values = new Float32Array(await r.arrayBuffer());
  return { id, values, max: finiteMax(values), domain: r.headers.get("x-meshgaze-domain") };
}

function map(id) {
  if (!state.maps[id]) state.maps[id] = fetchMap(id);
  return state.maps[id];
}

// Shows the ticked maps side by side; cameras carry over where views stay.
async function show(mapIds) {
  const t0 = performance.now();
  $("status").textContent = "loading...";
  try {
    const views = await Promise.all(mapIds.map(async (id, i) => {
      const entry = state.catalog.maps[id];
      const [m, values] = await Promise.all([mesh(state.catalog.runs[entry.run].mesh), map(id)]);
      const old = state.views[i];
      const camera = new OrbitCamera(m.bounds.center, m.bounds.radius, m.up);
      if (old && old.mesh === m) camera.copyFrom(old.camera);
      const run = state.catalog.runs[entry.run];
      return { mesh: m, map: values, camera, label: `${run.name} / ${entry.name}`, rect: [0, 0, 1, 1] };
    }));
    state.views = views;
    if ($("sync").checked) syncFrom(0);
    layout();
    draw();
    renderer.gl.finish();
    window.meshgaze.loadMs = performance.now() - t0;
    $("status").textContent = views.length
      ? `${views.map((v) => `${v.mesh.faces} faces`).join(", ")}; loaded in ${window.meshgaze.loadMs.toFixed(0)} ms`
      : "tick a map on the left";
  } catch (e) {
    $("status").textContent = String(e.message || e);
    throw e;
  }
}

function layout() {
  const dpr = window.devicePixelRatio || 1;
  canvas.width = Math.max(1, Math.round(canvas.clientWidth * dpr));
  canvas.height = Math.max(1, Math.round(canvas.clientHeight * dpr));
  const n = state.views.length, labels = $("labels");
  labels.textContent = "";
  state.views.forEach((v, i) => {
    const x0 = Math.round((i * canvas.width) / n), x1 = Math.round(((i + 1) * canvas.width) / n);
    v.rect = [x0, 0, x1 - x0, canvas.height];
    const l = document.createElement("div");
    l.className = "label";
    l.style.left = `${x0 / dpr + 4}px`;
    l.textContent = v.label;
    labels.appendChild(l);
  });
}

function draw() {
  renderer.draw(state.views, settings());
}

function requestDraw() {
  if (state.pending) return;
  state.pending = true;
  requestAnimationFrame(() => { state.pending = false; draw(); });
}

// While the camera moves, large meshes are drawn coarse; full detail 150 ms after it stops.
let settle = null;
function moved() {
  state.moving = true;
  clearTimeout(settle);
  settle = setTimeout(() => { state.moving = false; requestDraw(); }, 150);
  requestDraw();
}

function syncFrom(i) {
  const src = state.views[i];
  if (!src) return;
  for (const v of state.views) if (v !== src && v.mesh === src.mesh) v.camera.copyFrom(src.camera);
  // Views of other meshes follow the angles and the relative distance only.
  for (const v of state.views) {
    if (v.mesh === src.mesh) continue;
    v.camera.yaw = src.camera.yaw; v.camera.pitch = src.camera.pitch;
    v.camera.distance = (src.camera.distance / src.camera.radius) * v.camera.radius;
  }
}

function viewAt(clientX) {
  const r = canvas.getBoundingClientRect(), x = (clientX - r.left) * (canvas.width / r.width);
  return state.views.findIndex((v) => x >= v.rect[0] && x < v.rect[0] + v.rect[2]);
}

let drag = null;
canvas.addEventListener("contextmenu", (e) => e.preventDefault());
canvas.addEventListener("pointerdown", (e) => {
  const i = viewAt(e.clientX);
  if (i < 0) return;
  drag = { i, x: e.clientX, y: e.clientY, pan: e.button !== 0 || e.shiftKey };
  canvas.setPointerCapture(e.pointerId);
});
canvas.addEventListener("pointermove", (e) => {
  if (!drag) return;
  const v = state.views[drag.i], dx = e.clientX - drag.x, dy = e.clientY - drag.y;
  drag.x = e.clientX; drag.y = e.clientY;
  if (drag.pan) v.camera.pan(dx, dy, canvas.clientHeight);
  else v.camera.orbit(dx, dy);
  if ($("sync").checked) syncFrom(drag.i);
  moved();
});
canvas.addEventListener("pointerup", () => { drag = null; });
canvas.addEventListener("wheel", (e) => {
  const i = viewAt(e.clientX);
  if (i < 0) return;
  e.preventDefault();
  state.views[i].camera.zoom(Math.exp(e.deltaY * 0.001));
  if ($("sync").checked) syncFrom(i);
  moved();
}, { passive: false });
window.addEventListener("resize", () => { layout(); requestDraw(); });

function drawColorBar() {
  const c = $("colorbar"), ctx = c.getContext("2d"), s = settings(), t = state.tables[s.colormap];
  const n = t.length / 3;
  for (let x = 0; x < c.width; x++) {
    // The same lookup as the shader: gamma first, then linear between stops.
    const u = Math.pow(x / (c.width - 1), s.gamma) * (n - 1), i = Math.min(n - 2, Math.floor(u)), f = u - i;
    const rgb = [0, 1, 2].map((k) => Math.round(255 * (t[3 * i + k] * (1 - f) + t[3 * (i + 1) + k] * f)));
    ctx.fillStyle = `rgb(${rgb.join(",")})`;
    ctx.fillRect(x, 0, 1, c.height);
  }
  $("bar-max").textContent = s.normalize ? "max" : "1";
}

function snapshot() {
  draw();
  const a = document.createElement("a");
  a.href = canvas.toDataURL("image/png");
  a.download = "meshgaze-view.png";
  a.click();
}

function ticked() {
  return [...document.querySelectorAll("#runs input:checked")].map((b) => parseInt(b.dataset.map, 10));
}

function describe(params) {
  const out = [];
  const d = params.diffusion, m = params.map, s = params.sampling;
  if (s) out.push(`${s.strategy || ""} rays/sample ${s.rays_per_sample ?? "-"} cone ${s.view_cone_deg ?? "-"} deg`);
  if (d) out.push(`${d.method}${d.hcd_mode && d.method === "hcd" ? ` (${d.hcd_mode})` : ""} sigma ${d.sigma}`);
  if (m) out.push(`smoothing ${m.smoothing_lambda} x ${m.smoothing_iterations}, gamma ${m.gamma}`);
  if (params.truth) out.push(`truth ${params.truth}`);
  return out.join("\n");
}

function listRuns(selected) {
  const root = $("runs");
  for (const run of state.catalog.runs) {
    const div = document.createElement("div");
    div.className = "run";
    const name = document.createElement("div");
    name.className = "run-name";
    name.textContent = run.name;
    name.title = JSON.stringify(run.params, null, 1);
    const params = document.createElement("div");
    params.className = "params";
    params.textContent = describe(run.params);
    div.append(name, params);
    for (const id of run.maps) {
      const label = document.createElement("label");
      label.className = "map";
      const box = document.createElement("input");
      box.type = "checkbox";
      box.dataset.map = id;
      box.checked = selected.includes(id);
      box.addEventListener("change", () => show(ticked()));
      label.append(box, ` ${state.catalog.maps[id].name}`);
      div.appendChild(label);
    }
    root.appendChild(div);
  }
  $("warnings").textContent = state.catalog.warnings.join("\n");
}

async function main() {
  const [catalog, tables] = await Promise.all([
    fetchOk("/api/catalog").then((r) => r.json()),
    fetchOk("/api/colormaps").then((r) => r.json()),
  ]);
  state.catalog = catalog;
  state.tables = tables;
  for (const [name, t] of Object.entries(tables)) {
    renderer.setColormap(name, t);
    $("colormap").add(new Option(name, name));
  }
  // Settings may come in the address: ?maps=0,2&colormap=turbo&gamma=0.5&face=1&lit=0&sync=0
  $("colormap").value = query.get("colormap") || "jet";
  if (query.get("gamma")) $("gamma").value = query.get("gamma");
  $("per-face").checked = query.get("face") === "1";
  $("lit").checked = query.get("lit") !== "0";
  $("sync").checked = query.get("sync") !== "0";
  $("texture").disabled = true;
  const first = catalog.runs.length ? catalog.runs[0].maps.slice(0, 1) : [];
  const selected = query.get("maps") ? query.get("maps").split(",").map(Number) : first;
  listRuns(selected);
  for (const id of ["colormap", "gamma", "per-face", "lit", "normalize", "texture"]) {
    $(id).addEventListener("input", () => {
      $("gamma-value").textContent = parseFloat($("gamma").value).toFixed(2);
      drawColorBar();
      requestDraw();
    });
  }
  $("gamma-value").textContent = parseFloat($("gamma").value).toFixed(2);
  $("reset").addEventListener("click", () => {
    for (const v of state.views) v.camera = new OrbitCamera(v.mesh.bounds.center, v.mesh.bounds.radius, v.mesh.up);
    requestDraw();
  });
  $("snapshot").addEventListener("click", snapshot);
  drawColorBar();
  await show(selected);
  const live = await fetch("/api/live");
  if (live.ok) followLive(await live.json());
}

// A live session (`meshgaze live`): the shown maps are fetched again at most LIVE_HZ times a
// second and recoloured, divided by their max, with each stimulus's coverage and warnings.
const LIVE_HZ = 4;
function followLive(first) {
  $("normalize").checked = true;
  drawColorBar();
  let busy = false;
  const tick = async (status) => {
    const parts = status.parts || [];
    $("status").textContent = parts.length
      ? parts.map((p) => `${p.stimulus || "live"}: ${p.samples} samples, coverage ${(100 * p.coverage).toFixed(2)}%, misses ${(100 * p.miss_rate_window).toFixed(0)}% (last 5 s)`).join("; ")
      : "live: waiting for samples";
    $("warnings").textContent = parts.flatMap((p) => p.warnings).join("\n");
    if (busy) return;
    busy = true;
    try {
      for (const v of state.views) {
        const fresh = await fetchMap(v.map.id);
        renderer.release(v.map);
        v.map = fresh;
        state.maps[fresh.id] = Promise.resolve(fresh);
      }
      window.meshgaze.liveUpdates++;
      requestDraw();
    } finally {
      busy = false;
    }
  };
  tick(first);
  setInterval(async () => {
    const r = await fetch("/api/live");
    if (r.ok) tick(await r.json());
  }, 1000 / LIVE_HZ);
}

// What tests and scripts can reach: the cameras, pixels as drawn, and a frame-time benchmark.
window.meshgaze = {
  loadMs: null,
  liveUpdates: 0,
  cameras: () => state.views.map((v) => v.camera.state()),
  // Puts view `i`'s camera at `s` ({yaw, pitch, distance, target}: any of them) and redraws.
  setCamera(i, s) {
    Object.assign(state.views[i].camera, s);
    if ($("sync").checked) syncFrom(i);
    draw();
  },
  // RGBA at CSS pixel (x, y) from the canvas's top left, redrawn first.
  pixel(x, y) {
    draw();
    return renderer.pixel(x, y);
  },
  // How many pixels of the canvas, redrawn once, are none of the RGB `colours`.
  countOther(colours) {
    draw();
    const gl = renderer.gl, w = canvas.width, h = canvas.height, px = new Uint8Array(w * h * 4);
    gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, px);
    let n = 0;
    for (let i = 0; i < px.length; i += 4) {
      if (!colours.some((c) => c[0] === px[i] && c[1] === px[i + 1] && c[2] === px[i + 2])) n++;
    }
    return n;
  },
  // Mean milliseconds per frame over `n` frames of a full orbit, each finished on the GPU;
  // `moving`: as drawn while the camera moves.
  benchOrbit(n, moving) {
    state.moving = !!moving;
    const gl = renderer.gl, px = new Uint8Array(4), t0 = performance.now();
    for (let k = 0; k < n; k++) {
      for (const v of state.views) v.camera.orbit((2 * Math.PI * 100) / n, 0);
      draw();
      gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, px);
    }
    state.moving = false;
    return (performance.now() - t0) / n;
  },
  show,
};
window.meshgaze.ready = main();
