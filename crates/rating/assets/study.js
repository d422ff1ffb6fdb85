// The page of `meshgaze rating serve`: per trial the reference in the centre and two test maps
// left and right, one orbit camera per view kept equal whichever view is dragged, a bipolar
// slider from -1 (left much better) to +1 (right much better) starting at 0, and submit. The
// page knows only opaque tokens; which method is on which side stays on the server.
"use strict";

const $ = (id) => document.getElementById(id);
const canvas = $("canvas");
const renderer = new Renderer(canvas);
const state = { trial: null, views: [], shownAt: null, settings: null, pending: false };

// JSON from the API, or an Error carrying the server's message and status.
async function api(url, body) {
  const r = await fetch(url, body === undefined ? {} : {
    method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body),
  });
  const data = await r.json().catch(() => ({ error: `${r.status} ${r.statusText}` }));
  if (!r.ok) throw Object.assign(new Error(data.error || r.statusText), { status: r.status });
  return data;
}
const bytes = async (url) => {
  const r = await fetch(url);
  if (!r.ok) throw new Error(`${url}: ${r.status}`);
  return { buffer: await r.arrayBuffer(), domain: r.headers.get("x-meshgaze-domain") };
};

function showOnly(id) {
  for (const s of ["login", "trial", "done"]) $(s).hidden = s !== id;
}

function draw() {
  renderer.draw(state.views, state.settings);
  if (state.shownAt === null && state.views.length) state.shownAt = performance.now();
}
function requestDraw() {
  if (state.pending) return;
  state.pending = true;
  requestAnimationFrame(() => { state.pending = false; draw(); });
}

function layout() {
  canvas.width = Math.max(1, Math.round(canvas.clientWidth * (window.devicePixelRatio || 1)));
  canvas.height = Math.max(1, Math.round(canvas.clientHeight * (window.devicePixelRatio || 1)));
  state.views.forEach((v, i) => {
    const x0 = Math.round((i * canvas.width) / 3), x1 = Math.round(((i + 1) * canvas.width) / 3);
    v.rect = [x0, 0, x1 - x0, canvas.height];
  });
}

// Loads the next unanswered trial: one mesh, three maps (left, reference, right).
async function nextTrial() {
  const t = await api("/api/trial");
  $("progress").textContent = t.done ? `${t.rater}: all ${t.total} trials answered` : `${t.rater}: trial ${t.position} of ${t.total}`;
  if (t.done) { state.views = []; showOnly("done"); return; }
  showOnly("trial");
  const [info, pos, idx, ...maps] = await Promise.all([
    api(`/api/trials/${t.token}/info`),
    bytes(`/api/trials/${t.token}/positions`),
    bytes(`/api/trials/${t.token}/faces`),
    ...["left", "centre", "right"].map((side) => bytes(`/api/maps/${t.maps[side]}`)),
  ]);
  const mesh = { ...info, positions: new Float32Array(pos.buffer), indices: new Uint32Array(idx.buffer) };
  mesh.bounds = bounds(mesh.positions);
  renderer.upload(mesh);
  state.views = maps.map((m) => {
    const values = new Float32Array(m.buffer);
    return {
      mesh, rect: [0, 0, 1, 1],
      map: { values, max: finiteMax(values), domain: m.domain },
      camera: new OrbitCamera(mesh.bounds.center, mesh.bounds.radius, t.up),
    };
  });
  state.settings = { colormap: t.colormap, gamma: t.gamma, perFace: false, lit: true, normalize: true, texture: false, moving: false };
  state.trial = t;
  state.shownAt = null;
  $("slider").value = "0";
  $("submit").disabled = false;
  layout();
  draw();
}

// Every camera takes the state of view `i`'s.
function follow(i) {
  for (const v of state.views) if (v !== state.views[i]) v.camera.copyFrom(state.views[i].camera);
  requestDraw();
}

let drag = null;
canvas.addEventListener("contextmenu", (e) => e.preventDefault());
canvas.addEventListener("pointerdown", (e) => {
  const r = canvas.getBoundingClientRect();
  const i = Math.min(2, Math.floor(((e.clientX - r.left) / r.width) * 3));
  if (!state.views[i]) return;
  drag = { i, x: e.clientX, y: e.clientY, pan: e.button !== 0 || e.shiftKey };
  canvas.setPointerCapture(e.pointerId);
});
canvas.addEventListener("pointermove", (e) => {
  if (!drag) return;
  const cam = state.views[drag.i].camera, dx = e.clientX - drag.x, dy = e.clientY - drag.y;
  drag.x = e.clientX; drag.y = e.clientY;
  if (drag.pan) cam.pan(dx, dy, canvas.clientHeight); else cam.orbit(dx, dy);
  follow(drag.i);
});
canvas.addEventListener("pointerup", () => { drag = null; });
canvas.addEventListener("wheel", (e) => {
  const r = canvas.getBoundingClientRect(), i = Math.min(2, Math.floor(((e.clientX - r.left) / r.width) * 3));
  if (!state.views[i]) return;
  e.preventDefault();
  state.views[i].camera.zoom(Math.exp(e.deltaY * 0.001));
  follow(i);
}, { passive: false });
window.addEventListener("resize", () => { layout(); requestDraw(); });

async function submit() {
  $("submit").disabled = true;
  try {
    await api("/api/answer", {
      token: state.trial.token,
      value: parseFloat($("slider").value),
      response_ms: Math.round(performance.now() - (state.shownAt ?? performance.now())),
    });
    $("message").textContent = "";
    await nextTrial();
  } catch (e) {
    $("message").textContent = e.message;
    $("submit").disabled = false;
  }
}
$("submit").addEventListener("click", () => { window.study.submitted = submit(); });

$("login-form").addEventListener("submit", (e) => {
  e.preventDefault();
  window.study.ready = (async () => {
    try {
      await api("/api/login", { rater: $("rater").value.trim() });
      $("message").textContent = "";
      await nextTrial();
    } catch (err) {
      $("message").textContent = err.message;
    }
  })();
});

async function main() {
  for (const [name, table] of Object.entries(await api("/api/colormaps"))) renderer.setColormap(name, table);
  try {
    await nextTrial();
  } catch (e) {
    if (e.status !== 401 && e.status !== 403) throw e;
    showOnly("login");
    if (e.status === 403) $("message").textContent = e.message;
  }
}

// What tests can reach: the cameras, pixels as drawn, and which trial (position) is shown.
window.study = {
  cameras: () => state.views.map((v) => v.camera.state()),
  // Puts every camera at `s` ({yaw, pitch, distance, target}: any of them) and redraws.
  setCamera(s) {
    for (const v of state.views) Object.assign(v.camera, s);
    draw();
  },
  pixel(x, y) {
    draw();
    return renderer.pixel(x, y);
  },
  position: () => (state.trial ? state.trial.position : null),
  draw,
  ready: main(),
  submitted: null,
};
