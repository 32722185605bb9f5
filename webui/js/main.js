// The review page: wires the state, the stream, the view and the panels together.
//
// Readiness markers for tests and automation, on <body>:
//   data-frames         frames drawn so far
//   data-state-version  the page's state version (bumped on every change)
//   data-frame-seq      the `seq` of the state message the last drawn frame shows (server echo)
//   data-frame-current  'true' when the drawn frame shows the page's present state
//   data-quality        'interactive' | 'still': the tier of the last drawn frame
//   data-pending        'true' when that frame stands in (old paint) while the state's paint bakes
//   data-badge          the quality badge: 'still' (a still frame of the present state) | 'moving' |
//                       'loading' (pending) | 'updating' (the state changed, its frame not here yet)
//   data-server-ready   the server's warm-up is done (GET /healthz), polled until the first frame
//   data-connection     'connecting' | 'open' | 'closed'
//   data-session        the server session id
//   data-hash-current   'true' once the URL hash (the share link) holds the present shared state

import { api } from './api.js';
import { SignIn } from './auth.js';
import { cameraPresets } from './camera.js';
import { Catalog } from './catalog.js';
import { Compare } from './compare.js';
import { limits, loadConfig } from './config.js';
import { DetailPanel } from './detail.js';
import { el } from './dom.js';
import { EnvironmentUpload } from './environments.js';
import { Hud } from './hud.js';
import { LightsPanel } from './lights.js';
import { MeshPanel } from './meshes.js';
import { PhotonClock, ReprojectionController, reprojectionWanted, softwareWebGL } from './reproject.js';
import { decodeHash, defaultState, encodeHash, paintsForLayout, sanitize, SHARED_KEYS, Store } from './state.js';
import { StereoSettings } from './stereo.js';
import { StreamClient } from './stream.js';
import { Upload } from './upload.js';
import { FrameView } from './view.js';

/** The URL hash follows the state 300 ms after the last change (history entries are not
 *  spent on every drag step). */
const HASH_DEBOUNCE_MS = 300;

const $ = (id) => document.getElementById(id);

/** Resolves at the first frame drawn, or after 3 s if none came (the panels must not wait
 *  forever on a server that cannot render). */
function waitForFirstFrame() {
  return new Promise((resolve) => {
    if (Number(document.body.dataset.frames) > 0) { resolve(); return; }
    const obs = new MutationObserver(() => {
      if (Number(document.body.dataset.frames) > 0) { obs.disconnect(); resolve(); }
    });
    obs.observe(document.body, { attributes: true, attributeFilter: ['data-frames'] });
    setTimeout(() => { obs.disconnect(); resolve(); }, 3000);
  });
}

/** How often the page asks /healthz how far the server's warm-up is, until the first frame. */
const WARMUP_POLL_MS = 500;

/** Until the first frame is drawn, show what the server is preparing (its warm-up, from
 *  GET /healthz: server/render/warmup.py), so a cold start is never a silent black canvas. */
async function watchWarmUp(hud) {
  while (!(Number(document.body.dataset.frames) > 0)) {
    try {
      const r = await fetch('/healthz', { cache: 'no-store' });
      const health = r.ok ? await r.json() : null;
      document.body.dataset.serverReady = String(Boolean(health?.ready));
      hud.preparing(health && !health.ready ? health : null);
    } catch { /* the connection banner says it */ }
    await new Promise((resolve) => { setTimeout(resolve, WARMUP_POLL_MS); });
  }
  hud.preparing(null);
}

/** Until the client contract arrives, ask again this often (the server may be starting). */
const CONFIG_RETRY_MS = 2000;

async function boot() {
  const hud = new Hud({
    quality: $('quality'), stats: $('stats'), banner: $('conn-banner'), bannerText: $('conn-text'),
    retry: $('conn-retry'), toast: $('toast'), statsButton: $('toggle-stats'), prep: $('preparing'),
  });
  watchWarmUp(hud);
  // defaults, limits and presets come from the server before anything else starts
  for (;;) {
    try { await loadConfig(); break; } catch (err) {
      document.body.dataset.connection = 'closed';
      hud.status('closed', `Cannot reach the server (${err.message}); retrying.`);
      await new Promise((resolve) => { setTimeout(resolve, CONFIG_RETRY_MS); });
    }
  }
  const fromLink = decodeHash(location.hash);
  const store = new Store(fromLink ? { ...defaultState(), ...fromLink } : defaultState());
  const view = new FrameView($('frame'), store);
  let catalog;
  let compare;
  let stream;
  /** The page's session stops using an asset before it is deleted (DELETE refuses one an open
   *  session shows): the change goes to the store and, synchronously, to the server (PATCH). */
  const release = async (partial) => {
    store.update(partial);
    compare.adopt(store.get());
    // the stream's state message goes first (sent now, not at the next animation frame), so the
    // frame that answers it carries its seq and the page knows that frame shows this state
    stream.sendNow();
    if (stream.sessionId) await api.patchSession(stream.sessionId, partial);
  };
  const detail = new DetailPanel($('detail-body'), {
    onSaved: () => catalog.load(),
    onDelete: async (id) => {
      const s = store.get();
      const shown = s.paints.includes(id);
      if (shown) {
        let paints = s.paints.filter((p) => p !== id);
        if (!paints.length) paints = [(await catalog.all()).find((p) => p.id !== id)?.id].filter(Boolean);
        const kind = paints.length >= (limits().layouts[s.layout.kind]?.[0] ?? 1) ? s.layout.kind : 'single';
        await release({ paints: paintsForLayout(kind, paints), layout: { ...s.layout, kind } });
      }
      try { await api.deletePaint(id); } catch (err) {
        // refused (another session shows it): the view shows it again
        if (shown) await release({ paints: s.paints, layout: s.layout }).catch(() => {});
        throw err;
      }
      if (compare.has(id)) compare.toggle(id, false);
      await catalog.load();
      detail.show(store.get().paints[0]);
    },
  });
  catalog = new Catalog({
    list: $('catalog'), search: $('catalog-search'), kind: $('catalog-kind'), count: $('catalog-count'),
    current: () => store.get().paints[0],
    isCompared: (id) => compare.has(id),
    onPick: (paint) => {
      if (store.get().layout.kind === 'single') store.update({ paints: [paint.id] });
      detail.show(paint.id);
      catalog.render();
    },
    onToggleCompare: (paint, on) => compare.toggle(paint.id, on),
  });
  compare = new Compare({
    store, radios: document.querySelectorAll('input[name="layout"]'), list: $('compare-list'), hint: $('compare-hint'),
    table: $('compare-table'), divider: $('wipe-divider'), stage: $('stage'),
    name: (id) => catalog.name(id), onChange: () => catalog.render(),
  });
  new StereoSettings({
    store, box: $('stereo-settings'), separation: $('eye-separation'), convergence: $('convergence'), auto: $('convergence-auto'),
  });
  const lights = new LightsPanel({
    store, presets: $('light-presets'), editor: $('lights-editor'), add: $('light-add'),
    environment: $('environment'), exposure: $('exposure'), exposureOut: $('exposure-out'),
    stageKind: $('stage-kind'), roughness: $('floor-roughness'), roughnessOut: $('floor-roughness-out'),
  });
  new Upload({
    form: $('upload-form'), file: $('upload-file'), result: $('upload-result'),
    onAdded: async (paint) => {
      await catalog.load();
      if (paint.id && store.get().layout.kind === 'single') { store.update({ paints: [paint.id] }); detail.show(paint.id); catalog.render(); }
    },
  });
  const meshes = new MeshPanel({
    store, release, select: $('mesh'), remove: $('mesh-delete'), info: $('mesh-info'), form: $('mesh-form'),
    file: $('mesh-file'), progress: $('mesh-progress'), options: $('mesh-options'), id: $('mesh-id'),
    materials: $('mesh-materials'), materialsHint: $('mesh-materials-hint'), units: $('mesh-units'), up: $('mesh-up'),
    forward: $('mesh-forward'), submit: $('mesh-submit'), result: $('mesh-result'),
    errors: {
      mesh: $('mesh-error'), file: $('mesh-file-error'), id: $('mesh-id-error'), paint_materials: $('mesh-materials-error'),
      units: $('mesh-units-error'), up_axis: $('mesh-up-error'), forward_axis: $('mesh-forward-error'),
    },
  });
  const environments = new EnvironmentUpload({
    store, release, lights, form: $('env-form'), file: $('env-file'), progress: $('env-progress'), submit: $('env-submit'),
    remove: $('environment-delete'), result: $('env-result'), errors: { file: $('env-file-error'), environment: $('environment-error') },
  });
  // input-to-photon latency (python -m server bench page): pointer event to the first drawn canvas
  const photons = new PhotonClock();
  view.onInput = (t) => photons.input(store.version, t);
  let reproject = null;  // the ReprojectionController, made the first time the mode is on
  const page = new URLSearchParams(location.search);
  stream = new StreamClient(store, {
    onFrame: (bitmap, header, bytes, latency, current) => {
      view.draw(bitmap);
      photons.shown(header.client_seq, performance.now(), 'frame');
      hud.frame(header, bytes, latency, current);
    },
    onDepthFrame: (bitmap, header, block, codes, json) => reproject?.frame(bitmap, header, block, codes, json),
    onCurrent: (current) => hud.current(current),
    onStatus: (kind, text) => hud.status(kind, text),
    onServerState: (state) => {
      const next = sanitize({ ...store.get(), ...state, viewport: store.get().viewport });
      store.update(next);
      compare.adopt(next);
      catalog.render();
    },
    onFramed: (camera) => store.update({ camera, interacting: false }),
    // the server moved the camera out of the mesh (the zoom stops at the body): where the page's
    // view is still that one, it takes the stop's distance, so a wheel zoom-out moves at once
    onStopped: (camera) => {
      const c = store.get().camera;
      const same = c.azimuth_deg === camera.azimuth_deg && c.elevation_deg === camera.elevation_deg
        && c.target_m.every((t, i) => t === camera.target_m[i]);
      if (same && c.distance_m < camera.distance_m) store.update({ camera: { ...c, distance_m: camera.distance_m } });
    },
    onServerError: (msg) => hud.error(msg.field ? `${msg.field}: ${msg.reason}` : msg.reason ?? 'server error'),
  }, { linkDelayMs: Number(page.get('link_delay_ms')) || 0 });
  const reprojectButton = $('toggle-reproject');
  const setReprojection = (on) => {
    if (on && !reproject) reproject = new ReprojectionController($('frame'), store, () => JSON.stringify(stream.wireState()), photons);
    const active = on && reproject.available;
    if (reproject) reproject.enabled = active;
    reprojectButton.setAttribute('aria-pressed', String(active));
    document.body.dataset.reproject = String(active);
    stream.setDepth(active);
  };
  reprojectButton.addEventListener('click', () => {
    const on = reprojectButton.getAttribute('aria-pressed') !== 'true';
    try { localStorage.setItem('clearcoat.reproject', on ? '1' : '0'); } catch { /* storage blocked */ }
    setReprojection(on);
  });
  const software = softwareWebGL();
  if (software !== null) {  // off by default here (reproject.js softwareWebGL): say why on the button
    document.body.dataset.webglSoftware = 'true';
    reprojectButton.title += `. Off by default in this browser: it draws WebGL in software (${software}), where the redraws cost more than they hide`;
  }
  setReprojection(reprojectionWanted());
  $('conn-retry').addEventListener('click', () => stream.retryNow());
  view.onFrame = (preset) => stream.frame(preset);
  $('frame-button').addEventListener('click', () => { stream.frame(null); $('frame').focus(); });
  const whiteBalance = $('white-balance');
  whiteBalance.value = store.get().white_balance;
  whiteBalance.addEventListener('change', () => { store.update({ white_balance: whiteBalance.value }); compare.loadTable(); });
  store.subscribe((s, changed) => { if (changed.includes('white_balance')) whiteBalance.value = s.white_balance; });
  const signIn = new SignIn({
    button: $('signin'), form: $('signin-form'), input: $('signin-key'), result: $('signin-result'), who: $('who'),
    // a key lets this page create its session: start one if the last try was refused
    onChange: () => { if (!stream.sessionId) stream.retryNow(); detail.show(store.get().paints[0]); },
  });
  signIn.refresh();

  // camera presets
  for (const p of cameraPresets()) {
    $('camera-presets').append(el('button', {
      type: 'button', 'data-camera-preset': p.key,
      onclick: () => {
        store.update({ camera: structuredClone(p.camera), interacting: false });
        // the presets are framed on the built-in car; on another mesh the server frames them on it
        if (store.get().mesh !== 'car') stream.frame(p.key);
        $('frame').focus();
      },
    }, p.label));
  }

  // snapshot: the still frame at the view's full device-pixel size, as PNG
  $('snapshot').addEventListener('click', async () => {
    const [w, h] = view.framePixels();
    stream.sendNow();  // a change still waiting for the next animation frame goes first
    try {
      const blob = await api.snapshot(stream.sessionId, w, h);
      const a = el('a', { href: URL.createObjectURL(blob), download: `clearcoat-${store.get().paints.join('-')}-${w}x${h}.png` });
      document.body.append(a);
      a.click();
      a.remove();
      setTimeout(() => URL.revokeObjectURL(a.href), 10_000);
      document.body.dataset.snapshot = 'ok';
    } catch (err) {
      document.body.dataset.snapshot = 'error';
      hud.error(`Snapshot failed: ${err.message}`);
    }
  });

  // share link: the hash always holds the state; the button copies the whole URL
  let hashTimer = null;
  let writingHash = false;
  store.subscribe((s, changed) => {
    if (!changed.some((k) => SHARED_KEYS.includes(k))) return;  // the viewer's own fields are not in the link
    document.body.dataset.hashCurrent = 'false';
    clearTimeout(hashTimer);
    hashTimer = setTimeout(() => {
      writingHash = true;
      history.replaceState(null, '', encodeHash(store.get()));
      document.body.dataset.hashCurrent = 'true';
      writingHash = false;
    }, HASH_DEBOUNCE_MS);
  });
  $('share').addEventListener('click', async () => {
    history.replaceState(null, '', encodeHash(store.get()));
    document.body.dataset.hashCurrent = 'true';
    try { await navigator.clipboard.writeText(location.href); hud.note('Link copied: it reopens this view.'); }
    catch { window.prompt('Copy this link; it reopens this view:', location.href); }
  });
  window.addEventListener('hashchange', () => {
    if (writingHash) return;
    const s = decodeHash(location.hash);
    if (!s) return;
    const next = sanitize({ ...store.get(), ...s });
    store.update(next);
    compare.adopt(next);
    catalog.render();
  });

  (async () => {
    // The catalog's JSON decides the first paint; the stream starts before the list renders,
    // so the first frame is not queued behind the swatches the list asks the server to render.
    const all = await catalog.all().catch(() => []);
    const ids = new Set(all.map((p) => p.id));
    if (!fromLink && all.length && !ids.has(store.get().paints[0])) store.update({ paints: [all[0].id] });
    const missing = store.get().paints.filter((id) => all.length && !ids.has(id));
    if (missing.length) hud.error(`Not in the catalog: ${missing.join(', ')}`);
    compare.adopt(store.get());
    const started = stream.start();
    environments.load();
    meshes.load();
    await waitForFirstFrame();
    await catalog.load();
    detail.show(store.get().paints[0]);
    await started;
  })();

  window.clearcoat = {
    store, stream, view, catalog, compare, lights, detail, signIn, meshes, environments, photons,
    get reproject() { return reproject; },
  };
}

boot();
