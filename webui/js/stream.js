// The review session and its frame websocket: create the session, send state (latest wins,
// at most one message per animation frame), show frames, acknowledge each one, and reconnect
// with backoff when the connection drops, re-creating the session if the server forgot it.

import { api, ApiError, credentials } from './api.js';
import { parseFrame } from './frame.js';
import { inflateDepth, parseDepth } from './reproject.js';

/** Reconnect delays: 0.5 s doubling to 8 s; 8 s keeps a restarting server from being hammered
 *  while still reconnecting within a few seconds of it coming back. */
const BACKOFF_FIRST_MS = 500;
const BACKOFF_MAX_MS = 8000;

function wsUrl(streamUrl, sessionId, depth) {
  let path = streamUrl || `/api/sessions/${encodeURIComponent(sessionId)}/stream`;
  if (depth) path += `${path.includes('?') ? '&' : '?'}depth=1`;  // interactive frames carry their depth
  if (/^wss?:\/\//.test(path)) return path;
  const scheme = location.protocol === 'https:' ? 'wss:' : 'ws:';
  if (/^https?:\/\//.test(path)) return path.replace(/^http/, 'ws');
  return `${scheme}//${location.host}${path.startsWith('/') ? '' : '/'}${path}`;
}

export class StreamClient {
  /**
   * @param {import('./state.js').Store} store  the state to send
   * @param {object} hooks  onFrame(bitmap, header, bytes), onStatus(kind, text), onServerError(msg);
   *   onDepthFrame(bitmap, header, block, codes, sentJson) before onFrame when reprojecting
   * @param {object} options  depth: ask for depth blocks (webui/js/reproject.js); linkDelayMs: a
   *   simulated slow link, half of it on each way (python -m server bench page --link-delay-ms)
   */
  constructor(store, hooks, options = {}) {
    this.store = store;
    this.hooks = hooks;
    this.depth = Boolean(options.depth);
    this.linkDelayMs = options.linkDelayMs || 0;
    this.sessionId = null;
    this.streamUrl = null;
    this.ws = null;
    this.attempt = 0;
    this.retryTimer = null;
    this.sendPending = false;
    this.sentAt = new Map();      // seq (the store's version) -> performance.now() when sent
    this.sentJson = new Map();    // seq -> the state sent with it, as JSON (0: the session's creation)
    this.lastSentJson = null;     // what the server holds now, as far as this page knows
    this.shownJson = null;        // the state the frame on screen shows
    store.subscribe(() => this.markCurrent());
    this.lastShownId = -1;
    this.frameCounter = 0;
    this.stopped = false;
    store.subscribe((state, changed) => {
      // the end of an interaction (pointer up) goes out at once: the server starts the still on
      // it, and waiting for the next animation frame only delays that (issue 16, up->still)
      if (changed?.includes('interacting') && !state.interacting) this.sendNow();
      else this.scheduleSend();
    });
  }

  async start() {
    // Leaving the page ends the session, so its renderer resources are freed at once rather than
    // after the server's idle timeout (keepalive lets the request outlive the page).
    window.addEventListener('pagehide', () => this.end());
    window.addEventListener('pageshow', (e) => {
      // back from the back-forward cache: the session was ended on the way out, start anew
      if (e.persisted) { this.stopped = false; this.sessionId = null; this.connect(); }
    });
    await this.connect();
  }

  end() {
    this.stopped = true;
    clearTimeout(this.retryTimer);
    if (this.ws) this.ws.close(1000, 'page closed');
    if (this.sessionId) {
      fetch(`/api/sessions/${encodeURIComponent(this.sessionId)}`, {
        method: 'DELETE', keepalive: true, headers: credentials.headers(this.sessionId),
      }).catch(() => {});
    }
  }

  /** Make sure a session exists on the server, then open its stream. */
  async connect() {
    clearTimeout(this.retryTimer);
    this.hooks.onStatus('connecting', this.attempt ? 'Reconnecting to the render server…' : 'Connecting…');
    try {
      if (this.sessionId) {
        try {
          await api.getSession(this.sessionId);
          this.lastSentJson = null;  // the server may hold another state by now: resend on open
          this.sentJson.clear();
        } catch (err) {
          if (err instanceof ApiError && (err.status === 404 || err.status === 403)) this.sessionId = null;  // server forgot it
          else throw err;
        }
      }
      if (!this.sessionId) {
        let s;
        const json = JSON.stringify(this.wireState());
        this.sentJson.clear();
        try {
          s = await api.createSession(JSON.parse(json));
          this.sentJson.set(0, json);  // frames before any state message show this
          this.lastSentJson = json;
        } catch (err) {
          // The state was refused (a paint from a link that is gone, say): say why, start from the
          // server's default and let the stream report each refused field.
          if (!(err instanceof ApiError) || err.status < 400 || err.status >= 500) throw err;
          this.hooks.onServerError({ field: err.problems[0]?.field, reason: err.message });
          s = await api.createSession({});
          this.lastSentJson = null;
        }
        this.sessionId = s.id ?? s.session_id;
        this.streamUrl = s.stream_url ?? null;
        document.body.dataset.session = this.sessionId;
      }
      this.openSocket();
    } catch (err) {
      this.scheduleReconnect(err.message);
    }
  }

  openSocket() {
    // the session token travels as a subprotocol: a browser cannot set headers on a websocket
    const token = credentials.sessionToken(this.sessionId);
    const ws = new WebSocket(wsUrl(this.streamUrl, this.sessionId, this.depth), token ? ['clearcoat.v1', `clearcoat.token.${token}`] : []);
    ws.binaryType = 'arraybuffer';
    this.ws = ws;
    ws.onopen = () => {
      this.attempt = 0;
      document.body.dataset.connection = 'open';
      this.hooks.onStatus('open', '');
      this.sendNow();  // sends only what the server does not hold yet
    };
    ws.onmessage = (ev) => {
      const handle = () => { if (typeof ev.data === 'string') this.onText(ev.data); else this.onBinary(ev.data); };
      if (this.linkDelayMs > 0) setTimeout(handle, this.linkDelayMs / 2);
      else handle();
    };
    ws.onclose = (ev) => {
      if (this.ws !== ws) return;
      this.ws = null;
      if (this.stopped) return;
      if (this.takenOver) {
        // Another page took this session's stream: reconnecting would take it back and forth.
        this.takenOver = false;
        document.body.dataset.connection = 'closed';
        this.hooks.onStatus('closed', 'Another window took over this review session.');
        return;
      }
      // 4404 (or a policy close right away) is how a server says "no such session"; 4403 that
      // this page does not hold its token (a server restart forgot it): start a new one
      if (ev.code === 4404 || ev.code === 4403) this.sessionId = null;
      this.scheduleReconnect(ev.reason || `connection closed (code ${ev.code})`);
    };
  }

  /** Ask for depth blocks (reprojection on) or not: the socket reopens with or without ?depth=1. */
  setDepth(on) {
    if (this.depth === on) return;
    this.depth = on;
    const old = this.ws;
    if (!old || old.readyState > 1) return;
    this.ws = null;  // its close is not a lost connection
    old.close(1000, 'depth switched');
    this.openSocket();
  }

  scheduleReconnect(why) {
    if (this.stopped) return;
    document.body.dataset.connection = 'closed';
    const delay = Math.min(BACKOFF_MAX_MS, BACKOFF_FIRST_MS * 2 ** this.attempt) * (0.85 + 0.3 * Math.random());
    this.attempt += 1;
    this.hooks.onStatus('closed', `Connection to the render server lost (${why}). Reconnecting in ${(delay / 1000).toFixed(1)} s…`);
    clearTimeout(this.retryTimer);
    this.retryTimer = setTimeout(() => this.connect(), delay);
  }

  retryNow() {
    if (this.ws && this.ws.readyState <= 1) return;
    this.connect();
  }

  /** The state as sent: SceneState fields only. */
  wireState() {
    const s = this.store.get();
    return {
      paints: s.paints, mesh: s.mesh, environment: s.environment, camera: s.camera, lights: s.lights,
      layout: s.layout, viewport: s.viewport, exposure_ev: s.exposure_ev, interacting: s.interacting,
      white_balance: s.white_balance, stereo: s.stereo, stage: s.stage,
    };
  }

  scheduleSend() {
    if (this.sendPending) return;
    this.sendPending = true;
    requestAnimationFrame(() => { this.sendPending = false; this.sendNow(); });
  }

  sendNow() {
    if (!this.ws || this.ws.readyState !== WebSocket.OPEN) return;
    const json = JSON.stringify(this.wireState());
    if (json === this.lastSentJson) return;  // the server renders nothing for an unchanged state
    this.lastSentJson = json;
    this.sentVersion = this.store.version;
    this.sentJson.set(this.sentVersion, json);
    if (this.sentJson.size > 64) this.sentJson.delete([...this.sentJson.keys()].find((k) => k !== 0));
    this.sentAt.set(this.sentVersion, performance.now());
    this.wsSend(JSON.stringify({ type: 'state', seq: this.sentVersion, state: this.wireState() }));
  }

  /** Ask the server to frame the camera on the session's mesh (server/view/framing.py): from
   *  preset `preset` (a key of the camera presets) or the present view; the framed camera comes
   *  back in a 'framed' message (onFramed), which the page makes its state. */
  frame(preset = null) {
    if (!this.ws || this.ws.readyState !== WebSocket.OPEN) return false;
    this.sendNow();  // the server frames the state the page shows
    this.wsSend(JSON.stringify(preset ? { type: 'frame', preset } : { type: 'frame' }));
    return true;
  }

  onText(text) {
    let msg;
    try { msg = JSON.parse(text); } catch { return; }
    if (msg.type === 'error') {
      if (msg.field === 'session_id') {
        // the session is gone or taken: the connection banner says what happens next
        if (/took over/.test(msg.reason || '')) this.takenOver = true;
        return;
      }
      this.hooks.onServerError(msg);
    } else if (msg.type === 'framed' && msg.camera) {
      this.hooks.onFramed?.(msg.camera);  // the answer to frame(): the page makes it its state
    } else if (msg.type === 'stopped' && msg.camera) {
      this.hooks.onStopped?.(msg.camera);  // the zoom stopped at the body: the page adopts the distance
    } else if (msg.type === 'state' && msg.state) {
      this.hooks.onServerState?.(msg.state);  // changed through PATCH /api/sessions/{id}
    }
  }

  async onBinary(buf) {
    let frame;
    try { frame = parseFrame(buf); } catch (err) { console.warn(err); return; }
    const { header, jpeg } = frame;
    const seq = ++this.frameCounter;
    const frameId = header.frame_id ?? seq;
    let bitmap;
    let block = null, codes = null;
    try {
      if (frame.depth !== null && this.depth) {
        block = parseDepth(buf, frame.depth);
        [bitmap, codes] = await Promise.all([createImageBitmap(new Blob([jpeg], { type: 'image/jpeg' })), inflateDepth(block)]);
      } else {
        bitmap = await createImageBitmap(new Blob([jpeg], { type: 'image/jpeg' }));
      }
    } catch (err) {
      console.warn('undecodable frame', err);
      this.ack(frameId);
      return;
    }
    if (seq < this.lastShownId) { bitmap.close(); this.ack(frameId); return; }  // a newer one is shown
    this.lastShownId = seq;
    // Input-to-frame latency: from sending state `seq` to showing the first frame that holds it.
    let latency = null;
    const sent = this.sentAt.get(header.client_seq);
    if (sent !== undefined) {
      latency = performance.now() - sent;
      for (const k of this.sentAt.keys()) if (k <= header.client_seq) this.sentAt.delete(k);
    }
    // a pending frame stands in (the old paint) for its state: it never shows the present state
    this.shownJson = header.pending ? null : this.sentJson.get(header.client_seq) ?? null;
    if (this.depth) this.hooks.onDepthFrame?.(bitmap, header, block, codes, this.sentJson.get(header.client_seq) ?? null);
    this.hooks.onFrame(bitmap, header, buf.byteLength, latency, this.isCurrent());
    this.markCurrent();
    this.ack(frameId);
  }

  /** data-frame-current: 'true' when the frame on screen shows the page's present state. */
  markCurrent() {
    const current = this.isCurrent();
    document.body.dataset.frameCurrent = String(current);
    this.hooks.onCurrent?.(current);
  }

  isCurrent() {
    return this.shownJson !== null && this.shownJson === JSON.stringify(this.wireState());
  }

  ack(frameId) {
    if (this.ws && this.ws.readyState === WebSocket.OPEN) this.wsSend(JSON.stringify({ type: 'ack', frame_id: frameId }));
  }

  /** Send on the socket (after half the simulated link delay, when there is one). */
  wsSend(text) {
    const ws = this.ws;
    if (this.linkDelayMs > 0) setTimeout(() => { if (ws.readyState === WebSocket.OPEN) ws.send(text); }, this.linkDelayMs / 2);
    else ws.send(text);
  }
}
