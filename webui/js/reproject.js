// Latency hidden by reprojection: while the user drags, the last frame received is redrawn for
// the camera the page has now, at display rate, until the server's frame for that camera comes.
//
// The server sends, with each interactive frame of a stream opened with ?depth=1, the frame's
// depth (a 16-bit code every `stride` pixels, zlib) and the camera it was drawn with (view and
// projection; docs/api.md "depth block", server/stream/frames.py). Here the depth samples become
// a grid mesh in world space, textured with the frame; each display frame draws it with the
// page's present camera (WebGL2). Where the old frame saw nothing (a disocclusion, or the
// background), a full-screen layer underneath shows the old frame's background on a plane at the
// orbit target's depth, filled behind the surfaces it hid (push-pull): the background fills the hole.
// Triangles that span a depth jump (a silhouette over what lies behind it) are dropped, so a
// wheel arch never stretches into a curtain.

/** Depth block magic "CCD1" and the server's background code (server/stream/frames.py). */
const DEPTH_MAGIC = [0x43, 0x43, 0x44, 0x31];
export const DEPTH_BACKGROUND = 65535;
const DEPTH_ZLIB = 1;
export const FLAG_DEPTH = 2;
/** A grid triangle whose depths differ by more than this share of the nearest is a silhouette
 *  over a farther surface, not a surface: dropped, the background shows there. Measured on the
 *  front 3/4 view, 6 deg of lag (python -m server bench page --reproject): mean ΔE00 7.86 at 0.02
 *  (holes all over curved panels at stride 4), 5.04 at 0.05, 4.89 at 0.1, 4.74 at 0.25 and at 1.0;
 *  0.25 keeps the wheel arches' stretch short where a larger lag would draw a curtain. */
export const DEPTH_JUMP = 0.25;

/**
 * The depth block that follows a frame's JPEG.
 *
 * @param {ArrayBuffer} buf  the frame message
 * @param {number} at  byte offset of the block (header_bytes + jpeg_bytes)
 * @returns {object} stride, width, height, frameWidth, frameHeight, zMin, zMax,
 *   view and projection (Float32Array(16), column-major), data (the compressed codes)
 */
export function parseDepth(buf, at) {
  const dv = new DataView(buf, at);
  const u8 = new Uint8Array(buf, at);
  if (dv.byteLength < 156 || !DEPTH_MAGIC.every((b, i) => u8[i] === b)) throw new Error('depth block: bad magic');
  const head = dv.getUint16(4, true);
  if (dv.getUint8(6) !== DEPTH_ZLIB) throw new Error(`depth block: encoding ${dv.getUint8(6)}`);
  const f32 = (o) => dv.getFloat32(o, true);
  const view = new Float32Array(16), projection = new Float32Array(16);
  for (let i = 0; i < 16; i++) { view[i] = f32(24 + 4 * i); projection[i] = f32(88 + 4 * i); }
  const dataBytes = dv.getUint32(152, true);
  if (head + dataBytes > dv.byteLength) throw new Error('depth block: truncated');
  return {
    stride: dv.getUint8(7), width: dv.getUint16(8, true), height: dv.getUint16(10, true),
    frameWidth: dv.getUint16(12, true), frameHeight: dv.getUint16(14, true), zMin: f32(16), zMax: f32(20),
    view, projection, data: u8.subarray(head, head + dataBytes),
  };
}

/** Inflate the block's codes: Uint16Array(width * height), top row first. */
export async function inflateDepth(block) {
  const stream = new Blob([block.data]).stream().pipeThrough(new DecompressionStream('deflate'));
  const raw = await new Response(stream).arrayBuffer();
  if (raw.byteLength !== 2 * block.width * block.height) throw new Error('depth block: wrong size');
  // little-endian on the wire; every browser's typed arrays are little-endian in practice
  return new Uint16Array(raw);
}

// --- camera matrices, column-major, the server's conventions (server/plan/camera.py) ----------

const rad = (d) => (d * Math.PI) / 180;

/** World -> eye of a SceneState camera (look_at: +Y up, +Z up when looking straight down). */
export function viewMatrix(camera) {
  const az = rad(camera.azimuth_deg), el = rad(camera.elevation_deg);
  const t = camera.target_m;
  const dir = [Math.cos(el) * Math.sin(az), Math.sin(el), Math.cos(el) * Math.cos(az)];
  const eye = t.map((v, i) => v + camera.distance_m * dir[i]);
  const f = dir.map((v) => -v);
  let up = Math.abs(f[1]) < 0.999 ? [0, 1, 0] : [0, 0, 1];
  const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
  let s = cross(f, up);
  const n = Math.hypot(...s);
  s = s.map((v) => v / n);
  up = cross(s, f);
  const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  // rows side, up, -forward; column-major storage
  return new Float32Array([
    s[0], up[0], -f[0], 0, s[1], up[1], -f[1], 0, s[2], up[2], -f[2], 0,
    -dot(s, eye), -dot(up, eye), dot(f, eye), 1,
  ]);
}

/** Inverse of a rigid column-major view matrix. */
export function invertRigid(m) {
  const r = [m[0], m[4], m[8], m[1], m[5], m[9], m[2], m[6], m[10]];  // R^T, column-major
  const t = [m[12], m[13], m[14]];
  return new Float32Array([
    r[0], r[1], r[2], 0, r[3], r[4], r[5], 0, r[6], r[7], r[8], 0,
    -(r[0] * t[0] + r[3] * t[1] + r[6] * t[2]), -(r[1] * t[0] + r[4] * t[1] + r[7] * t[2]),
    -(r[2] * t[0] + r[5] * t[1] + r[8] * t[2]), 1,
  ]);
}

/** Largest element difference of two matrices. */
export function matrixDistance(a, b) {
  let d = 0;
  for (let i = 0; i < 16; i++) d = Math.max(d, Math.abs(a[i] - b[i]));
  return d;
}

/**
 * The depth samples as a world-space grid mesh: positions (x, y, z), texture coordinates, and the
 * triangles that are surfaces (all three samples drawn, no depth jump).
 */
export function buildMesh(block, codes) {
  const { width: w, height: h, stride, frameWidth: fw, frameHeight: fh, zMin, zMax, view, projection: p } = block;
  const inv = invertRigid(view);
  const n = w * h;
  const pos = new Float32Array(3 * n), uv = new Float32Array(2 * n), z = new Float32Array(n);
  const scale = (zMax - zMin) / (DEPTH_BACKGROUND - 1);
  const off = Math.floor(stride / 2) + 0.5;
  for (let i = 0; i < h; i++) {
    for (let j = 0; j < w; j++) {
      const k = i * w + j;
      const px = j * stride + off, py = i * stride + off;
      uv[2 * k] = px / fw; uv[2 * k + 1] = py / fh;
      const code = codes[k];
      if (code === DEPTH_BACKGROUND) { z[k] = Infinity; continue; }
      const d = zMin + code * scale;
      z[k] = d;
      const nx = (2 * px) / fw - 1, ny = 1 - (2 * py) / fh;
      // eye space: x_ndc = (P00 x + P02 z_e) / -z_e, y_ndc = P11 y / -z_e, z_e = -d
      const ex = ((nx + p[8]) * d) / p[0], ey = (ny * d) / p[5], ez = -d;
      pos[3 * k] = inv[0] * ex + inv[4] * ey + inv[8] * ez + inv[12];
      pos[3 * k + 1] = inv[1] * ex + inv[5] * ey + inv[9] * ez + inv[13];
      pos[3 * k + 2] = inv[2] * ex + inv[6] * ey + inv[10] * ez + inv[14];
    }
  }
  const index = new Uint32Array(6 * (w - 1) * (h - 1));
  let m = 0;
  const tri = (a, b, c) => {
    const za = z[a], zb = z[b], zc = z[c];
    if (!Number.isFinite(za) || !Number.isFinite(zb) || !Number.isFinite(zc)) return;
    const lo = Math.min(za, zb, zc), hi = Math.max(za, zb, zc);
    if (hi - lo > DEPTH_JUMP * lo) return;
    index[m++] = a; index[m++] = b; index[m++] = c;
  };
  for (let i = 0; i + 1 < h; i++) {
    for (let j = 0; j + 1 < w; j++) {
      const k = i * w + j;
      tri(k, k + w, k + 1);
      tri(k + 1, k + w, k + w + 1);
    }
  }
  return { pos, uv, index: index.subarray(0, m) };
}

/**
 * The background behind the frame's surfaces, at the depth samples' resolution: the frame's
 * colour where a sample saw nothing (the backdrop, the floor), elsewhere filled from around
 * (push-pull: averages of the known samples over ever coarser 2x2 blocks, Gortler et al. 1996,
 * "The Lumigraph"). Alpha 255 where the sample itself was background. A disocclusion (what the
 * old frame's car hid) shows this, never a stretched copy of the car.
 *
 * @param {Uint8ClampedArray} rgba  the frame scaled to width x height, RGBA
 * @param {Uint16Array} codes  the depth codes
 */
export function backgroundFill(rgba, codes, width, height) {
  let w = width, h = height;
  let level = new Float32Array(4 * w * h);  // premultiplied colour, weight
  for (let k = 0; k < w * h; k++) {
    if (codes[k] !== DEPTH_BACKGROUND) continue;
    level.set([rgba[4 * k], rgba[4 * k + 1], rgba[4 * k + 2], 1], 4 * k);
  }
  const levels = [[level, w, h]];
  while (w > 1 || h > 1) {  // pull: coarser levels average the known samples
    const cw = Math.ceil(w / 2), ch = Math.ceil(h / 2);
    const coarse = new Float32Array(4 * cw * ch);
    for (let i = 0; i < h; i++) for (let j = 0; j < w; j++) {
      const a = 4 * (i * w + j), b = 4 * ((i >> 1) * cw + (j >> 1));
      for (let c = 0; c < 4; c++) coarse[b + c] += level[a + c];
    }
    level = coarse; w = cw; h = ch;
    levels.push([level, w, h]);
  }
  for (let l = levels.length - 2; l >= 0; l--) {  // push: an unknown sample takes its parent's mean
    const [fine, fw, fh] = levels[l];
    const [coarse, cw] = levels[l + 1];
    for (let i = 0; i < fh; i++) for (let j = 0; j < fw; j++) {
      const a = 4 * (i * fw + j);
      if (fine[a + 3] >= 1) continue;
      const b = 4 * ((i >> 1) * cw + (j >> 1));
      const wt = coarse[b + 3];
      if (wt > 0) for (let c = 0; c < 4; c++) fine[a + c] = coarse[b + c] / wt;
    }
  }
  const fine = levels[0][0];
  const out = new Uint8Array(4 * width * height);
  for (let k = 0; k < width * height; k++) {
    const wt = fine[4 * k + 3] || 1;
    out[4 * k] = fine[4 * k] / wt; out[4 * k + 1] = fine[4 * k + 1] / wt; out[4 * k + 2] = fine[4 * k + 2] / wt;
    out[4 * k + 3] = codes[k] === DEPTH_BACKGROUND ? 255 : 0;
  }
  return out;
}

const MESH_SHADER = {
  vertex: `#version 300 es
    uniform mat4 u_view_proj;
    in vec3 a_pos; in vec2 a_uv; out vec2 v_uv;
    void main() { v_uv = a_uv; gl_Position = u_view_proj * vec4(a_pos, 1.0); }`,
  fragment: `#version 300 es
    precision highp float;
    uniform sampler2D u_frame; in vec2 v_uv; out vec4 colour;
    void main() { colour = texture(u_frame, v_uv); }`,
};

// Where the old frame saw the background (the floor, the backdrop) there is no depth: it is put
// on a plane facing the old camera at the orbit target's depth (the floor around the car is that
// far; a pure rotation leaves it in place), and a pixel of the new view shows where its ray meets
// that plane in the old frame. Behind the plane (a ray that never meets it): the direction alone,
// as at infinity.
const SKY_SHADER = {
  vertex: `#version 300 es
    uniform mat4 u_to_old;    // new eye -> old eye
    uniform vec3 u_proj_now;  // P00, P11, P02 of the new view
    out vec3 v_dir;           // the pixel's ray in the old eye frame (linear over the screen)
    void main() {
      vec2 p = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));  // 3 vertices, no buffer
      vec2 ndc = p * 2.0 - 1.0;
      v_dir = (u_to_old * vec4((ndc.x + u_proj_now.z) / u_proj_now.x, ndc.y / u_proj_now.y, -1.0, 0.0)).xyz;
      gl_Position = vec4(ndc, 0.99999, 1.0);  // just inside the far plane: behind every surface
    }`,
  fragment: `#version 300 es
    precision highp float;
    uniform sampler2D u_frame; uniform sampler2D u_background;
    uniform mat4 u_old_proj;
    uniform vec3 u_origin;    // the new eye in the old eye frame
    uniform float u_plane_m;  // eye depth of the proxy plane in the old view
    in vec3 v_dir; out vec4 colour;
    void main() {
      float t = v_dir.z < -1e-6 ? (-u_plane_m - u_origin.z) / v_dir.z : -1.0;
      vec4 clip = t > 0.0 ? u_old_proj * vec4(u_origin + t * v_dir, 1.0) : u_old_proj * vec4(v_dir, 0.0);
      vec2 ndc = clip.w > 1e-6 ? clip.xy / clip.w : vec2(0.0);
      vec2 uv = clamp(vec2(0.5 + 0.5 * ndc.x, 0.5 - 0.5 * ndc.y), 0.0, 1.0);
      vec4 behind = texture(u_background, uv);  // alpha 1: the old frame saw the background here
      colour = behind.a > 0.999 ? texture(u_frame, uv) : vec4(behind.rgb, 1.0);
    }`,
};

function compile(gl, src) {
  const program = gl.createProgram();
  for (const [type, text] of [[gl.VERTEX_SHADER, src.vertex], [gl.FRAGMENT_SHADER, src.fragment]]) {
    const s = gl.createShader(type);
    gl.shaderSource(s, text);
    gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(`reproject.js shader: ${gl.getShaderInfoLog(s)}`);
    gl.attachShader(program, s);
  }
  gl.bindAttribLocation(program, 0, 'a_pos');
  gl.bindAttribLocation(program, 1, 'a_uv');
  gl.linkProgram(program);
  if (!gl.getProgramParameter(program, gl.LINK_STATUS)) throw new Error(`reproject.js link: ${gl.getProgramInfoLog(program)}`);
  return program;
}

function multiply(a, b) {  // column-major a * b
  const out = new Float32Array(16);
  for (let c = 0; c < 4; c++) for (let r = 0; r < 4; r++) {
    let s = 0;
    for (let k = 0; k < 4; k++) s += a[k * 4 + r] * b[c * 4 + k];
    out[c * 4 + r] = s;
  }
  return out;
}

/** The WebGL2 reprojection of one source frame onto a canvas of its own (over the 2D one). */
export class Reprojector {
  /** @param {HTMLCanvasElement} canvas  the overlay; null when WebGL2 is not available */
  static create(canvas) {
    const gl = canvas.getContext('webgl2', { alpha: false, antialias: false, depth: true, preserveDrawingBuffer: true });
    return gl ? new Reprojector(canvas, gl) : null;
  }

  constructor(canvas, gl) {
    this.canvas = canvas;
    this.gl = gl;
    this.mesh = compile(gl, MESH_SHADER);
    this.sky = compile(gl, SKY_SHADER);
    this.texture = gl.createTexture();
    this.background = gl.createTexture();
    this.scaler = new OffscreenCanvas(1, 1);
    this.vao = gl.createVertexArray();
    this.skyVao = gl.createVertexArray();
    this.buffers = [gl.createBuffer(), gl.createBuffer(), gl.createBuffer()];
    this.source = null;
  }

  /** Make `image` (an ImageBitmap or canvas of the frame) with its depth block and inflated
   *  codes the frame that later draws reproject; `planeM` the background's proxy depth (the
   *  orbit's distance to its target; default the middle of the frame's depth range). */
  setSource(image, block, codes, planeM = null) {
    const { gl } = this;
    const mesh = buildMesh(block, codes);
    gl.bindTexture(gl.TEXTURE_2D, this.texture);
    gl.pixelStorei(gl.UNPACK_FLIP_Y_WEBGL, false);
    gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA8, gl.RGBA, gl.UNSIGNED_BYTE, image);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.LINEAR);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.LINEAR);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_S, gl.CLAMP_TO_EDGE);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_T, gl.CLAMP_TO_EDGE);
    // the background, filled behind the surfaces, at the depth samples' resolution
    this.scaler.width = block.width;
    this.scaler.height = block.height;
    const c2d = this.scaler.getContext('2d', { willReadFrequently: true });
    c2d.drawImage(image, 0, 0, block.width, block.height);
    const small = c2d.getImageData(0, 0, block.width, block.height).data;
    gl.bindTexture(gl.TEXTURE_2D, this.background);
    gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA8, block.width, block.height, 0, gl.RGBA, gl.UNSIGNED_BYTE,
      backgroundFill(small, codes, block.width, block.height));
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.LINEAR);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.LINEAR);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_S, gl.CLAMP_TO_EDGE);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_T, gl.CLAMP_TO_EDGE);
    gl.bindVertexArray(this.vao);
    const [pos, uv, index] = this.buffers;
    gl.bindBuffer(gl.ARRAY_BUFFER, pos);
    gl.bufferData(gl.ARRAY_BUFFER, mesh.pos, gl.STATIC_DRAW);
    gl.enableVertexAttribArray(0);
    gl.vertexAttribPointer(0, 3, gl.FLOAT, false, 0, 0);
    gl.bindBuffer(gl.ARRAY_BUFFER, uv);
    gl.bufferData(gl.ARRAY_BUFFER, mesh.uv, gl.STATIC_DRAW);
    gl.enableVertexAttribArray(1);
    gl.vertexAttribPointer(1, 2, gl.FLOAT, false, 0, 0);
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, index);
    gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, mesh.index, gl.STATIC_DRAW);
    gl.bindVertexArray(null);
    this.source = {
      block, count: mesh.index.length, width: image.width, height: image.height,
      planeM: planeM ?? (block.zMax > 0 ? 0.5 * (block.zMin + block.zMax) : 5.0),
    };
  }

  /** Draw the source frame as seen with `view` (column-major world -> eye; the source's projection). */
  draw(view) {
    const { gl, source } = this;
    if (!source) return false;
    const { block } = source;
    if (this.canvas.width !== source.width || this.canvas.height !== source.height) {
      this.canvas.width = source.width;
      this.canvas.height = source.height;
    }
    const p = block.projection;
    gl.viewport(0, 0, this.canvas.width, this.canvas.height);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    gl.activeTexture(gl.TEXTURE0);
    gl.bindTexture(gl.TEXTURE_2D, this.texture);
    // the surfaces first, depth-tested against each other
    gl.enable(gl.DEPTH_TEST);
    gl.depthFunc(gl.LESS);
    gl.useProgram(this.mesh);
    gl.uniform1i(gl.getUniformLocation(this.mesh, 'u_frame'), 0);
    gl.uniformMatrix4fv(gl.getUniformLocation(this.mesh, 'u_view_proj'), false, multiply(p, view));
    gl.bindVertexArray(this.vao);
    gl.drawElements(gl.TRIANGLES, source.count, gl.UNSIGNED_INT, 0);
    gl.bindVertexArray(null);
    // then the background where no surface was drawn (its depth is the far plane: the depth
    // test skips the pixels the surfaces cover, half the frame's shading)
    gl.activeTexture(gl.TEXTURE1);
    gl.bindTexture(gl.TEXTURE_2D, this.background);
    gl.activeTexture(gl.TEXTURE0);
    gl.useProgram(this.sky);
    gl.uniform1i(gl.getUniformLocation(this.sky, 'u_frame'), 0);
    gl.uniform1i(gl.getUniformLocation(this.sky, 'u_background'), 1);
    const toOld = multiply(block.view, invertRigid(view));
    gl.uniformMatrix4fv(gl.getUniformLocation(this.sky, 'u_to_old'), false, toOld);
    gl.uniform3f(gl.getUniformLocation(this.sky, 'u_origin'), toOld[12], toOld[13], toOld[14]);
    gl.uniformMatrix4fv(gl.getUniformLocation(this.sky, 'u_old_proj'), false, p);
    gl.uniform3f(gl.getUniformLocation(this.sky, 'u_proj_now'), p[0], p[5], p[8]);
    gl.uniform1f(gl.getUniformLocation(this.sky, 'u_plane_m'), source.planeM);
    gl.bindVertexArray(this.skyVao);
    gl.drawArrays(gl.TRIANGLES, 0, 3);
    gl.bindVertexArray(null);
    return true;
  }
}

const SOFTWARE_GL = /swiftshader|llvmpipe|softpipe|lavapipe|software|basic render/i;
let softwareRenderer;

/** The WebGL renderer's name where this browser draws WebGL in software (SwiftShader, llvmpipe...),
 *  else null. There a redraw at display rate costs the page more than it hides: on the quiet 2-core
 *  machine headless Chromium on SwiftShader took 13-16 pointer events a second with reprojection on
 *  against 35-39 off, and received 13-16 frames a second against 17-22 (docs/page-speed.md sec. 9). */
export function softwareWebGL() {
  if (softwareRenderer !== undefined) return softwareRenderer;
  softwareRenderer = null;
  try {
    const gl = document.createElement('canvas').getContext('webgl2');
    if (gl) {
      const info = gl.getExtension('WEBGL_debug_renderer_info');
      const name = String(gl.getParameter(info ? info.UNMASKED_RENDERER_WEBGL : gl.RENDERER));
      if (SOFTWARE_GL.test(name)) softwareRenderer = name;
      gl.getExtension('WEBGL_lose_context')?.loseContext();
    }
  } catch { /* no WebGL: reprojection is unavailable anyway */ }
  return softwareRenderer;
}

/** Where reprojection is on: `?reproject=0|1` on the page's address, else the page's setting
 *  (localStorage 'clearcoat.reproject', the Hide lag button), else on unless the browser draws
 *  WebGL in software (:func:`softwareWebGL`). */
export function reprojectionWanted() {
  const q = new URLSearchParams(location.search).get('reproject');
  if (q === '0' || q === '1') return q === '1';
  try {
    const stored = localStorage.getItem('clearcoat.reproject');
    if (stored === '0' || stored === '1') return stored === '1';
  } catch { /* storage blocked: the default */ }
  return softwareWebGL() === null;
}

/** The state a frame shows, less what a reprojection redraws (the camera) or ignores. */
function sceneKey(json) {
  const { camera, interacting, ...rest } = JSON.parse(json);
  return JSON.stringify(rest);
}

/**
 * Input-to-photon latency: from an input event (its timeStamp) to the first drawn canvas that
 * shows the state version it made. `window.clearcoat.photons` (python -m server bench page).
 */
export class PhotonClock {
  constructor() { this.pending = new Map(); this.samples = []; }
  input(version, t) { if (!this.pending.has(version)) this.pending.set(version, t); }
  shown(version, t, how) {
    for (const [v, t0] of this.pending) {
      if (v > version) continue;
      this.samples.push({ ms: t - t0, how });
      this.pending.delete(v);
    }
    if (this.samples.length > 4096) this.samples.splice(0, this.samples.length - 4096);
  }
  reset() { this.pending.clear(); this.samples = []; }
}

/**
 * The page's side of reprojection: an overlay canvas over the frame canvas, the source frame,
 * and the display-rate loop that redraws it for the page's present camera while it differs from
 * the camera of the frame on screen.
 */
export class ReprojectionController {
  /**
   * @param {HTMLCanvasElement} frameCanvas  the 2D canvas the frames are drawn on (unchanged)
   * @param {import('./state.js').Store} store
   * @param {() => string} wireJson  the state as the stream sends it (StreamClient.wireState)
   */
  constructor(frameCanvas, store, wireJson, photons) {
    this.store = store;
    this.wireJson = wireJson;
    this.photons = photons;
    const overlay = document.createElement('canvas');
    overlay.id = 'reproject';
    overlay.setAttribute('aria-hidden', 'true');
    overlay.hidden = true;
    frameCanvas.after(overlay);
    this.overlay = overlay;
    this.gl = Reprojector.create(overlay);
    this.source = null;     // {camera, key}
    this.shownCamera = null;  // the camera of the frame on the 2D canvas
    this.draws = 0;
    this.loop = this.loop.bind(this);
    this.running = false;
    this.enabled = true;
    store.subscribe(() => this.wake());
  }

  get available() { return this.gl !== null; }

  /** A frame arrived (before it is drawn on the 2D canvas): with depth it becomes the source. */
  frame(image, header, block, codes, sentJson) {
    this.shownCamera = sentJson ? JSON.parse(sentJson).camera : null;
    if (!this.gl) return;
    if (block && codes && sentJson && !header.pending) {
      const camera = JSON.parse(sentJson).camera;
      // the page's own view matrix of that camera must be the server's (else the server moved the
      // eye, as at the zoom stop: no reprojection from this frame)
      if (matrixDistance(viewMatrix(camera), block.view) < 1e-3) {
        this.gl.setSource(image, block, codes, camera.distance_m);
        this.source = { camera, key: sceneKey(sentJson) };
        return;
      }
      this.source = null;
    } else if (header.tier === 'interactive' && !header.pending) {
      this.source = null;  // an interactive frame without depth (a comparison layout): nothing to redraw
    }
    this.wake();
  }

  wake() {
    if (this.running || !this.gl || !this.enabled) return;
    this.running = true;
    requestAnimationFrame(this.loop);
  }

  loop() {
    const s = this.store.get();
    const json = this.wireJson();
    const camera = s.camera;
    const want = this.enabled && this.source && this.shownCamera && !sameView(camera, this.shownCamera)
      && this.source.key === sceneKey(json);
    if (want) {
      // a redraw only when the camera or the source changed (a pointer held still costs nothing)
      if (this.drawn?.source !== this.source || !sameView(this.drawn.camera, camera)) {
        this.gl.draw(viewMatrix(camera));
        this.drawn = { source: this.source, camera };
        this.draws += 1;
        document.body.dataset.reprojected = String(this.draws);
      }
      this.overlay.hidden = false;
      this.photons?.shown(this.store.version, performance.now(), 'reprojected');
    } else if (!this.overlay.hidden) {
      this.overlay.hidden = true;
    }
    // keep running while the user moves or the overlay shows; stop once the frame caught up
    if (want || s.interacting) requestAnimationFrame(this.loop);
    else this.running = false;
  }
}

function sameView(a, b) {
  return a.azimuth_deg === b.azimuth_deg && a.elevation_deg === b.elevation_deg && a.distance_m === b.distance_m
    && a.fov_deg === b.fov_deg && a.target_m.every((v, i) => v === b.target_m[i]);
}
