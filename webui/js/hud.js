// Overlays on the view: quality badge (moving / still), stats (fps, latency, frame size),
// the connection banner and a toast for errors the server sends on the socket.

/**
 * The quality badge of the frame on screen: "Still" only for a still-tier frame that shows the
 * page's present state; "Loading paint…" while the server stands in the old paint for one that
 * bakes; "Updating…" when the state changed and its frame has not arrived; "Moving" while dragging.
 *
 * @param {{tier: 'interactive'|'still'|null, pending: boolean, current: boolean}} shown
 * @returns {{text: string, kind: 'still'|'moving'|'loading'|'updating'|'none'}}
 */
export function badgeFor({ tier, pending, current }) {
  if (!tier) return { text: '—', kind: 'none' };
  if (pending) return { text: 'Loading paint…', kind: 'loading' };
  if (tier === 'interactive') return { text: 'Moving', kind: 'moving' };
  return current ? { text: 'Still', kind: 'still' } : { text: 'Updating…', kind: 'updating' };
}

/** `target[key] = value` unless it holds that already (no style or layout work for a non-change). */
function setIfChanged(target, key, value) {
  if (target[key] !== value) target[key] = value;
}

/** fps counts the frames shown in the last second. */
const FPS_WINDOW_MS = 1000;
/** A toast stays 6 s: long enough to read a field name and a reason. */
const TOAST_MS = 6000;

export class Hud {
  constructor({ quality, stats, banner, bannerText, retry, toast, statsButton, prep }) {
    Object.assign(this, { quality, stats, banner, bannerText, retry, toast, statsButton, prep });
    this.times = [];
    this.latencies = [];
    this.shown = { tier: null, pending: false, current: false };
    statsButton.addEventListener('click', () => {
      const on = stats.hidden;
      stats.hidden = !on;
      statsButton.setAttribute('aria-pressed', String(on));
    });
  }

  /** The frame on screen shows (or no longer shows) the page's present state. */
  current(current) {
    this.shown.current = current;
    this.badge();
  }

  badge() {
    const { text, kind } = badgeFor(this.shown);
    // written only when it changes: a text node replaced on every frame is a layout and a paint
    // of the page each frame, which a software-rasterised browser pays in CPU the frames need
    if (this.quality.textContent !== text) this.quality.textContent = text;
    setIfChanged(this.quality, 'className', `badge quality ${kind}`);
    setIfChanged(document.body.dataset, 'badge', kind);
  }

  frame(header, bytes, latency, current = false) {
    const now = performance.now();
    this.times.push(now);
    while (this.times.length && now - this.times[0] > FPS_WINDOW_MS) this.times.shift();
    if (latency !== null) { this.latencies.push(latency); if (this.latencies.length > 30) this.latencies.shift(); }
    const tier = header.tier ?? 'interactive';
    this.shown = { tier, pending: Boolean(header.pending), current };
    this.badge();
    const data = document.body.dataset;
    setIfChanged(data, 'quality', tier);
    setIfChanged(data, 'pending', String(Boolean(header.pending)));
    data.frameSeq = String(header.client_seq ?? '');
    if (this.stats.hidden) return;
    const lat = this.latencies.length ? [...this.latencies].sort((a, b) => a - b)[Math.floor(this.latencies.length / 2)] : null;
    this.stats.textContent = [
      `fps      ${this.times.length}`,
      `latency  ${lat === null ? '–' : `${lat.toFixed(0)} ms`} (median of ${this.latencies.length})`,
      `frame    ${header.width}×${header.height}  ${(bytes / 1024).toFixed(0)} KiB`,
      `render   ${header.render_ms?.toFixed(1) ?? '–'} ms  encode ${header.encode_ms?.toFixed(1) ?? '–'} ms`,
      `tier     ${tier}${header.pending ? ' (paint loading)' : ''}  #${header.frame_id}`,
    ].join('\n');
  }

  /**
   * What the server is preparing before the first frame (GET /healthz while not ready), or null
   * to hide the note: "Preparing the renderer: 4 of 9 (compiling shader variants)".
   */
  preparing(health) {
    if (!this.prep) return;
    if (!health) { this.prep.hidden = true; return; }
    const w = health.warmup || {};
    const what = /^paint:/.test(w.step || '') ? 'baking the paint' : /^mesh:/.test(w.step || '') ? 'building the car\'s levels of detail'
      : /^variants:/.test(w.step || '') ? 'compiling shader variants' : /^environment:/.test(w.step || '') ? 'the environment' : 'starting';
    const of = w.ready_at ?? w.total;  // the steps before the server is ready
    this.prep.textContent = `Preparing the renderer: ${Math.min(w.done ?? 0, of || 0)} of ${of || '…'} (${what}, ${(w.seconds ?? 0).toFixed(0)} s)`;
    this.prep.hidden = false;
  }

  status(kind, text) {
    this.banner.hidden = kind !== 'closed';
    this.bannerText.textContent = text;
  }

  error(text) { this.show(text, 'error'); }

  note(text) { this.show(text, 'note'); }

  show(text, kind) {
    this.toast.textContent = text;
    this.toast.className = `toast ${kind}`;
    this.toast.hidden = false;
    clearTimeout(this.toastTimer);
    this.toastTimer = setTimeout(() => { this.toast.hidden = true; }, TOAST_MS);
  }
}
