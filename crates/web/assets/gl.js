// Faces drawn while the camera moves: above this, every k-th face only (full detail at rest).
const MOVING_FACES = 250000;

// A small WebGL2 renderer for saliency maps on triangle meshes: one shader, per-vertex or
// per-face values looked up in a colormap texture, a head light, an orbit camera.
"use strict";

const VERTEX_SHADER = `#version 300 es
in vec3 position;
in vec3 normal;
in float value;
in vec2 uv;
uniform mat4 viewProjection;
out vec3 vNormal;
out vec3 vWorld;
out float vValue;
out vec2 vUv;
void main() {
  vNormal = normal;
  vWorld = position;
  vValue = value;
  vUv = uv;
  gl_Position = viewProjection * vec4(position, 1.0);
}`;

const FRAGMENT_SHADER = `#version 300 es
precision highp float;
in vec3 vNormal;
in vec3 vWorld;
in float vValue;
in vec2 vUv;
uniform sampler2D colormap;
uniform sampler2D picture;
uniform float gamma;
uniform float scale;
uniform float stops;
uniform bool lit;
uniform bool textured;
uniform vec3 eye;
out vec4 colour;
void main() {
  vec3 base;
  if (textured) {
    base = texture(picture, vUv).rgb;
  } else {
    float v = pow(clamp(vValue * scale, 0.0, 1.0), gamma);
    // Exact at the stops, linear between them, as meshgaze-map interpolates.
    base = texture(colormap, vec2((v * (stops - 1.0) + 0.5) / stops, 0.5)).rgb;
  }
  float shade = 1.0;
  if (lit) {
    vec3 n = normalize(vNormal);
    vec3 l = normalize(eye - vWorld);
    shade = 0.3 + 0.7 * abs(dot(n, l));
  }
  colour = vec4(base * shade, 1.0);
}`;

// Column-major 4x4 matrices, as WebGL takes them.
const Mat4 = {
  perspective(fovy, aspect, near, far) {
    const f = 1 / Math.tan(fovy / 2), d = near - far;
    return [f / aspect, 0, 0, 0, 0, f, 0, 0, 0, 0, (far + near) / d, -1, 0, 0, (2 * far * near) / d, 0];
  },
  lookAt(eye, target, up) {
    const z = normalize(sub(eye, target)), x = normalize(cross(up, z)), y = cross(z, x);
    return [x[0], y[0], z[0], 0, x[1], y[1], z[1], 0, x[2], y[2], z[2], 0,
      -dot(x, eye), -dot(y, eye), -dot(z, eye), 1];
  },
  multiply(a, b) {
    const o = new Array(16).fill(0);
    for (let c = 0; c < 4; c++) for (let r = 0; r < 4; r++) for (let k = 0; k < 4; k++) o[c * 4 + r] += a[k * 4 + r] * b[c * 4 + k];
    return o;
  },
};
function sub(a, b) { return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]; }
function add(a, b) { return [a[0] + b[0], a[1] + b[1], a[2] + b[2]]; }
function scaled(a, s) { return [a[0] * s, a[1] * s, a[2] * s]; }
function dot(a, b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
function cross(a, b) { return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]; }
function normalize(a) { const l = Math.hypot(a[0], a[1], a[2]) || 1; return [a[0] / l, a[1] / l, a[2] / l]; }

// An orbit camera around `target`: yaw about the up axis, pitch above the horizon, distance.
class OrbitCamera {
  constructor(center, radius, up) {
    this.up = up === "z" ? [0, 0, 1] : [0, 1, 0];
    this.target = center.slice();
    this.radius = radius;
    this.distance = 2.6 * radius;
    this.yaw = 0.6;
    this.pitch = 0.35;
  }
  copyFrom(o) {
    this.target = o.target.slice();
    this.distance = o.distance; this.yaw = o.yaw; this.pitch = o.pitch;
  }
  state() { return { target: this.target.slice(), distance: this.distance, yaw: this.yaw, pitch: this.pitch }; }
  // The unit vectors of the horizontal plane and the up axis, in world coordinates.
  frame() {
    return this.up[2] === 1 ? [[1, 0, 0], [0, 1, 0], [0, 0, 1]] : [[0, 0, 1], [1, 0, 0], [0, 1, 0]];
  }
  eye() {
    const [a, b, u] = this.frame(), cp = Math.cos(this.pitch);
    const dir = add(add(scaled(a, cp * Math.cos(this.yaw)), scaled(b, cp * Math.sin(this.yaw))), scaled(u, Math.sin(this.pitch)));
    return add(this.target, scaled(dir, this.distance));
  }
  orbit(dx, dy) {
    this.yaw -= dx * 0.01;
    this.pitch = Math.max(-1.55, Math.min(1.55, this.pitch + dy * 0.01));
  }
  zoom(factor) { this.distance = Math.max(this.radius * 0.05, Math.min(this.radius * 50, this.distance * factor)); }
  pan(dx, dy, heightPx) {
    const eye = this.eye(), z = normalize(sub(eye, this.target));
    const x = normalize(cross(this.up, z)), y = cross(z, x);
    const perPx = (2 * this.distance * Math.tan(Math.PI / 8)) / heightPx;
    this.target = add(this.target, add(scaled(x, -dx * perPx), scaled(y, dy * perPx)));
  }
  viewProjection(aspect) {
    const near = this.distance * 0.01, far = this.distance + 4 * this.radius;
    return Mat4.multiply(Mat4.perspective(Math.PI / 4, aspect, near, far), Mat4.lookAt(this.eye(), this.target, this.up));
  }
}

// Centre and radius of the bounding box of packed xyz positions.
function bounds(p) {
  const lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
  for (let i = 0; i < p.length; i += 3) {
    for (let k = 0; k < 3; k++) { lo[k] = Math.min(lo[k], p[i + k]); hi[k] = Math.max(hi[k], p[i + k]); }
  }
  const center = [0, 1, 2].map((k) => (lo[k] + hi[k]) / 2);
  return { center, radius: Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]) / 2 || 1 };
}

// The largest finite value of a map; values that are not finite become 0 in place.
function finiteMax(values) {
  let max = 0;
  for (let i = 0; i < values.length; i++) {
    if (!Number.isFinite(values[i])) values[i] = 0;
    else if (values[i] > max) max = values[i];
  }
  return max;
}

// Area-weighted vertex normals (the cross products are twice the face areas).
function vertexNormals(pos, idx) {
  const n = new Float32Array(pos.length);
  for (let f = 0; f < idx.length; f += 3) {
    const a = idx[f] * 3, b = idx[f + 1] * 3, c = idx[f + 2] * 3;
    const ux = pos[b] - pos[a], uy = pos[b + 1] - pos[a + 1], uz = pos[b + 2] - pos[a + 2];
    const vx = pos[c] - pos[a], vy = pos[c + 1] - pos[a + 1], vz = pos[c + 2] - pos[a + 2];
    const nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
    for (const v of [a, b, c]) { n[v] += nx; n[v + 1] += ny; n[v + 2] += nz; }
  }
  return n;
}

// The mesh as unshared triangles, so each face carries its own normal and value.
function flatGeometry(pos, idx, uv) {
  const F = idx.length / 3, p = new Float32Array(F * 9), n = new Float32Array(F * 9);
  const t = uv ? new Float32Array(F * 6) : null;
  for (let f = 0; f < F; f++) {
    const a = idx[3 * f] * 3, b = idx[3 * f + 1] * 3, c = idx[3 * f + 2] * 3;
    const ux = pos[b] - pos[a], uy = pos[b + 1] - pos[a + 1], uz = pos[b + 2] - pos[a + 2];
    const vx = pos[c] - pos[a], vy = pos[c + 1] - pos[a + 1], vz = pos[c + 2] - pos[a + 2];
    const nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
    [a, b, c].forEach((v, k) => {
      const o = f * 9 + k * 3;
      p[o] = pos[v]; p[o + 1] = pos[v + 1]; p[o + 2] = pos[v + 2];
      n[o] = nx; n[o + 1] = ny; n[o + 2] = nz;
      if (t) { t[f * 6 + k * 2] = uv[(v / 3) * 2]; t[f * 6 + k * 2 + 1] = uv[(v / 3) * 2 + 1]; }
    });
  }
  return { p, n, t };
}

// Per-vertex values from a map on either domain (a face map: the mean of its faces).
function valuesPerVertex(map, mesh) {
  if (map.domain === "vertex") return map.values;
  const sum = new Float32Array(mesh.vertices), count = new Uint32Array(mesh.vertices);
  for (let f = 0; f < mesh.faces; f++) {
    for (let k = 0; k < 3; k++) { const v = mesh.indices[3 * f + k]; sum[v] += map.values[f]; count[v]++; }
  }
  for (let v = 0; v < sum.length; v++) if (count[v]) sum[v] /= count[v];
  return sum;
}

// Per-corner values of the flat geometry (a vertex map: the mean of the face's corners).
function valuesPerCorner(map, mesh) {
  const out = new Float32Array(mesh.faces * 3);
  for (let f = 0; f < mesh.faces; f++) {
    let v = map.values[f];
    if (map.domain === "vertex") {
      const i = mesh.indices;
      v = (map.values[i[3 * f]] + map.values[i[3 * f + 1]] + map.values[i[3 * f + 2]]) / 3;
    }
    out[3 * f] = out[3 * f + 1] = out[3 * f + 2] = v;
  }
  return out;
}

class Renderer {
  constructor(canvas) {
    const gl = canvas.getContext("webgl2", { antialias: true, preserveDrawingBuffer: false });
    if (!gl) throw new Error("this browser has no WebGL2");
    this.gl = gl;
    this.program = link(gl, VERTEX_SHADER, FRAGMENT_SHADER);
    this.loc = {};
    for (const a of ["position", "normal", "value", "uv"]) this.loc[a] = gl.getAttribLocation(this.program, a);
    for (const u of ["viewProjection", "colormap", "picture", "gamma", "scale", "stops", "lit", "textured", "eye"]) {
      this.loc[u] = gl.getUniformLocation(this.program, u);
    }
    this.colormaps = {};
    gl.enable(gl.DEPTH_TEST);
  }
  buffer(data, target) {
    const gl = this.gl, b = gl.createBuffer();
    gl.bindBuffer(target || gl.ARRAY_BUFFER, b);
    gl.bufferData(target || gl.ARRAY_BUFFER, data, gl.STATIC_DRAW);
    return b;
  }
  // GPU buffers of a mesh, shared by all its maps; the flat copy is built on first use.
  upload(mesh) {
    const gl = this.gl;
    mesh.gpu = {
      position: this.buffer(mesh.positions),
      normal: this.buffer(vertexNormals(mesh.positions, mesh.indices)),
      uv: mesh.uvs ? this.buffer(mesh.uvs) : null,
      index: this.buffer(mesh.indices, gl.ELEMENT_ARRAY_BUFFER),
      coarse: null,
    };
    if (mesh.faces > MOVING_FACES) {
      const k = Math.ceil(mesh.faces / MOVING_FACES), n = Math.floor(mesh.faces / k);
      const sub = new Uint32Array(n * 3);
      for (let f = 0; f < n; f++) sub.set(mesh.indices.subarray(3 * f * k, 3 * f * k + 3), 3 * f);
      mesh.gpu.coarse = { index: this.buffer(sub, gl.ELEMENT_ARRAY_BUFFER), count: n * 3 };
    }
  }
  flat(mesh) {
    if (!mesh.gpuFlat) {
      const f = flatGeometry(mesh.positions, mesh.indices, mesh.uvs);
      mesh.gpuFlat = { position: this.buffer(f.p), normal: this.buffer(f.n), uv: f.t ? this.buffer(f.t) : null };
    }
    return mesh.gpuFlat;
  }
  // Frees the GPU buffers of a map that was replaced (a live map's previous values).
  release(map) {
    for (const key of ["gpu", "gpuFlat"]) if (map[key]) { this.gl.deleteBuffer(map[key]); map[key] = null; }
  }
  mapBuffer(map, mesh, perFace) {
    const key = perFace ? "gpuFlat" : "gpu";
    if (!map[key]) map[key] = this.buffer(perFace ? valuesPerCorner(map, mesh) : valuesPerVertex(map, mesh));
    return map[key];
  }
  setColormap(name, table) {
    const gl = this.gl, n = table.length / 3, px = new Uint8Array(n * 4);
    for (let i = 0; i < n; i++) {
      for (let c = 0; c < 3; c++) px[4 * i + c] = Math.round(table[3 * i + c] * 255);
      px[4 * i + 3] = 255;
    }
    this.colormaps[name] = { texture: texture2d(gl, n, 1, px, gl.LINEAR), stops: n };
  }
  setPicture(mesh, image) {
    const gl = this.gl;
    // OBJ texture coordinates start at the bottom of the image.
    gl.pixelStorei(gl.UNPACK_FLIP_Y_WEBGL, true);
    mesh.picture = texture2d(gl, 0, 0, image, gl.LINEAR);
    gl.pixelStorei(gl.UNPACK_FLIP_Y_WEBGL, false);
  }
  attribute(name, buffer, size) {
    const gl = this.gl, loc = this.loc[name];
    if (loc < 0) return;
    if (!buffer) { gl.disableVertexAttribArray(loc); gl.vertexAttrib4f(loc, 0, 0, 0, 0); return; }
    gl.bindBuffer(gl.ARRAY_BUFFER, buffer);
    gl.enableVertexAttribArray(loc);
    gl.vertexAttribPointer(loc, size, gl.FLOAT, false, 0, 0);
  }
  // RGBA of the drawing buffer at CSS pixel (x, y) from the canvas's top left.
  pixel(x, y) {
    const gl = this.gl, c = gl.canvas, dpr = c.width / c.clientWidth, px = new Uint8Array(4);
    gl.readPixels(Math.round(x * dpr), c.height - 1 - Math.round(y * dpr), 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, px);
    return [...px];
  }
  // Draws every view into its rectangle of the canvas (device pixels, origin bottom left).
  draw(views, settings) {
    const gl = this.gl, cm = this.colormaps[settings.colormap];
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    gl.disable(gl.SCISSOR_TEST);
    gl.viewport(0, 0, gl.drawingBufferWidth, gl.drawingBufferHeight);
    gl.clearColor(1, 1, 1, 1);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    gl.useProgram(this.program);
    gl.enable(gl.SCISSOR_TEST);
    for (const v of views) {
      const [x, y, w, h] = v.rect;
      gl.viewport(x, y, w, h);
      gl.scissor(x, y, w, h);
      const mesh = v.mesh, coarse = settings.moving ? mesh.gpu.coarse : null;
      const perFace = settings.perFace && !coarse;
      const geo = perFace ? this.flat(mesh) : mesh.gpu;
      const textured = settings.texture && !!mesh.picture && !!geo.uv;
      this.attribute("position", geo.position, 3);
      this.attribute("normal", geo.normal, 3);
      this.attribute("uv", geo.uv, 2);
      this.attribute("value", this.mapBuffer(v.map, mesh, perFace), 1);
      gl.uniformMatrix4fv(this.loc.viewProjection, false, v.camera.viewProjection(w / h));
      gl.uniform3fv(this.loc.eye, v.camera.eye());
      gl.uniform1f(this.loc.gamma, settings.gamma);
      gl.uniform1f(this.loc.scale, settings.normalize && v.map.max > 0 ? 1 / v.map.max : 1);
      gl.uniform1f(this.loc.stops, cm.stops);
      gl.uniform1i(this.loc.lit, settings.lit ? 1 : 0);
      gl.uniform1i(this.loc.textured, textured ? 1 : 0);
      gl.activeTexture(gl.TEXTURE0);
      gl.bindTexture(gl.TEXTURE_2D, cm.texture);
      gl.uniform1i(this.loc.colormap, 0);
      gl.activeTexture(gl.TEXTURE1);
      gl.bindTexture(gl.TEXTURE_2D, textured ? mesh.picture : cm.texture);
      gl.uniform1i(this.loc.picture, 1);
      if (perFace) {
        gl.drawArrays(gl.TRIANGLES, 0, mesh.faces * 3);
      } else {
        gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, coarse ? coarse.index : geo.index);
        gl.drawElements(gl.TRIANGLES, coarse ? coarse.count : mesh.faces * 3, gl.UNSIGNED_INT, 0);
      }
    }
    gl.disable(gl.SCISSOR_TEST);
  }
}

function texture2d(gl, w, h, pixels, filter) {
  const t = gl.createTexture();
  gl.bindTexture(gl.TEXTURE_2D, t);
  if (w) gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA8, w, h, 0, gl.RGBA, gl.UNSIGNED_BYTE, pixels);
  else gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA8, gl.RGBA, gl.UNSIGNED_BYTE, pixels);
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, filter);
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, filter);
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_S, gl.CLAMP_TO_EDGE);
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_T, gl.CLAMP_TO_EDGE);
  return t;
}

function link(gl, vs, fs) {
  const p = gl.createProgram();
  for (const [type, src] of [[gl.VERTEX_SHADER, vs], [gl.FRAGMENT_SHADER, fs]]) {
    const s = gl.createShader(type);
    gl.shaderSource(s, src);
    gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
    gl.attachShader(p, s);
  }
  gl.linkProgram(p);
  if (!gl.getProgramParameter(p, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(p));
  return p;
}
