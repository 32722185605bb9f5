// The review state the page holds and sends: a client copy of server/scene.py's SceneState.
//
// Units follow SceneState: angles in degrees, distances in metres, irradiance as E/E0,
// colour temperature in kelvin, exposure in EV. The page sends state, never mouse events
// (DESIGN.md section 6); every change bumps `version`, which the server echoes in the frame
// header so the page knows which state a frame shows.

/** Largest devicePixelRatio the page asks frames for: 2 keeps a 4K monitor's frame under
 *  4096 px per side (SceneState MAX_FRAME_SIDE_PX) and the JPEG small enough to stream. */
export const MAX_DPR = 2;
/** server/scene.py MAX_FRAME_SIDE_PX: the renderer refuses a side longer than this. */
export const MAX_FRAME_SIDE_PX = 4096;
/** The server's max_frame_pixels (docs/api.md): the largest streamed frame, width x height x
 *  devicePixelRatio^2; a bigger viewport is refused. */
export const MAX_FRAME_PIXELS = 2560 * 1600;
/** server/scene.py MAX_VIEWPORTS: at most four paints in one frame. */
export const MAX_PAINTS = 4;

export const DEFAULT_CAMERA = Object.freeze({
  azimuth_deg: 35, elevation_deg: 12, distance_m: 6.5, target_m: [0, 0.6, 0], fov_deg: 35,
});

/** server/scene.py default_lights(): the showroom's key, fill and rim. */
export const DEFAULT_LIGHTS = Object.freeze([
  { azimuth_deg: 40, elevation_deg: 55, irradiance: 1.0, cct_K: 5600 },
  { azimuth_deg: -60, elevation_deg: 30, irradiance: 0.45, cct_K: 6500 },
  { azimuth_deg: 180, elevation_deg: 20, irradiance: 0.6, cct_K: 7500 },
]);

/** Fields of SceneState that a share link carries (viewport and `interacting` are the
 *  viewer's own, not the review's). */
export const SHARED_KEYS = ['paints', 'mesh', 'environment', 'camera', 'lights', 'layout', 'exposure_ev'];

export function defaultState() {
  return {
    paints: ['silver-metallic'],
    mesh: 'car',
    environment: 'showroom',
    camera: structuredClone(DEFAULT_CAMERA),
    lights: structuredClone(DEFAULT_LIGHTS),
    layout: { kind: 'single', divider: 0.5 },
    viewport: { width_px: 1280, height_px: 720, device_pixel_ratio: 1 },
    exposure_ev: 0,
    interacting: false,
  };
}

const clamp = (x, lo, hi) => Math.min(hi, Math.max(lo, x));
const finite = (x, fallback) => (typeof x === 'number' && Number.isFinite(x) ? x : fallback);

/** Bring a state (from a link, or edited) inside SceneState's ranges, so the server never has
 *  to refuse what the page itself produced. Unknown fields are dropped. */
export function sanitize(s) {
  const d = defaultState();
  const out = { ...d };
  if (Array.isArray(s.paints) && s.paints.length >= 1) {
    out.paints = s.paints.filter((p) => typeof p === 'string' && p).slice(0, MAX_PAINTS);
    if (!out.paints.length) out.paints = d.paints;
  }
  if (typeof s.mesh === 'string' && s.mesh) out.mesh = s.mesh;
  if (typeof s.environment === 'string' && s.environment) out.environment = s.environment;
  const c = s.camera || {};
  out.camera = {
    azimuth_deg: finite(c.azimuth_deg, d.camera.azimuth_deg),
    elevation_deg: clamp(finite(c.elevation_deg, d.camera.elevation_deg), -89.9, 89.9),
    distance_m: clamp(finite(c.distance_m, d.camera.distance_m), 0.05, 1e6),
    target_m: Array.isArray(c.target_m) && c.target_m.length === 3 && c.target_m.every(Number.isFinite)
      ? c.target_m.slice() : d.camera.target_m.slice(),
    fov_deg: clamp(finite(c.fov_deg, d.camera.fov_deg), 1, 170),
  };
  if (Array.isArray(s.lights)) {
    out.lights = s.lights.slice(0, 64).map((l) => ({
      azimuth_deg: clamp(finite(l.azimuth_deg, 0), -360, 360),
      elevation_deg: clamp(finite(l.elevation_deg, 45), -90, 90),
      irradiance: clamp(finite(l.irradiance, 1), 0, 100),
      cct_K: clamp(finite(l.cct_K, 6500), 1667, 25000),
    }));
  }
  const lay = s.layout || {};
  out.layout = {
    kind: ['single', 'wipe', 'grid'].includes(lay.kind) ? lay.kind : 'single',
    divider: clamp(finite(lay.divider, 0.5), 0, 1),
  };
  out.paints = paintsForLayout(out.layout.kind, out.paints);
  if (out.paints.length === 1) out.layout.kind = 'single';
  out.exposure_ev = clamp(finite(s.exposure_ev, 0), -10, 10);
  if (s.viewport) out.viewport = { ...d.viewport, ...s.viewport };
  out.interacting = !!s.interacting;
  return out;
}

/** The paints a layout shows, as SceneState accepts them (scene.py `_paints_fit_layout`):
 *  single shows 1, wipe 2, grid 2 to 4 (three fill a 2x2 grid with one cell empty). */
export function paintsForLayout(kind, paints) {
  if (kind === 'single' || paints.length < 2) return paints.slice(0, 1);
  if (kind === 'wipe') return paints.slice(0, 2);
  return paints.slice(0, 4);
}

// --- share link: the whole review state in the URL hash ------------------------------------

function b64urlEncode(text) {
  const bytes = new TextEncoder().encode(text);
  let bin = '';
  for (const b of bytes) bin += String.fromCharCode(b);
  return btoa(bin).replace(/\+/g, '-').replace(/\//g, '_').replace(/=+$/, '');
}

function b64urlDecode(text) {
  const bin = atob(text.replace(/-/g, '+').replace(/_/g, '/'));
  return new TextDecoder().decode(Uint8Array.from(bin, (ch) => ch.charCodeAt(0)));
}

/** `#s=<base64url JSON>` of the shared fields. Numbers are rounded to what a reviewer can see
 *  (0.01 deg, 1 mm), which keeps links short and makes the reopened view the same frame. */
export function encodeHash(state) {
  const shared = {};
  for (const k of SHARED_KEYS) shared[k] = state[k];
  const json = JSON.stringify(shared, (k, v) => (typeof v === 'number' ? Math.round(v * 1000) / 1000 : v));
  return '#s=' + b64urlEncode(json);
}

/** Parse a hash made by encodeHash; null when there is none or it does not parse. */
export function decodeHash(hash) {
  const m = /^#?s=([A-Za-z0-9_-]+)$/.exec(hash || '');
  if (!m) return null;
  try {
    const obj = JSON.parse(b64urlDecode(m[1]));
    return obj && typeof obj === 'object' ? obj : null;
  } catch {
    return null;
  }
}

// --- the store ----------------------------------------------------------------------------

/** Holds the state; `update` merges a partial state, bumps the version and tells listeners
 *  which top-level keys changed. */
export class Store {
  constructor(initial) {
    this.state = sanitize(initial || {});
    this.version = 0;
    this.listeners = new Set();
  }

  get() { return this.state; }

  subscribe(fn) { this.listeners.add(fn); return () => this.listeners.delete(fn); }

  update(partial) {
    const changed = [];
    const next = { ...this.state };
    for (const [k, v] of Object.entries(partial)) {
      if (JSON.stringify(next[k]) !== JSON.stringify(v)) { next[k] = structuredClone(v); changed.push(k); }
    }
    if (!changed.length) return false;
    this.state = next;
    this.version += 1;
    document.body.dataset.stateVersion = String(this.version);
    for (const fn of this.listeners) fn(this.state, changed);
    return true;
  }
}
