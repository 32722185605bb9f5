// Overlays on the view: quality badge (moving / still), stats (fps, latency, frame size),
// the connection banner and a toast for errors the server sends on the socket.

/** fps counts the frames shown in the last second. */
const FPS_WINDOW_MS = 1000;
/** A toast stays 6 s: long enough to read a field name and a reason. */
const TOAST_MS = 6000;

export class Hud {
  constructor({ quality, stats, banner, bannerText, retry, toast, statsButton }) {
    Object.assign(this, { quality, stats, banner, bannerText, retry, toast, statsButton });
    this.times = [];
    this.latencies = [];
    statsButton.addEventListener('click', () => {
      const on = stats.hidden;
      stats.hidden = !on;
      statsButton.setAttribute('aria-pressed', String(on));
    });
  }

  frame(header, bytes, latency) {
    const now = performance.now();
    this.times.push(now);
    while (this.times.length && now - this.times[0] > FPS_WINDOW_MS) this.times.shift();
    if (latency !== null) { this.latencies.push(latency); if (this.latencies.length > 30) this.latencies.shift(); }
    const tier = header.tier ?? 'interactive';
    this.quality.textContent = tier === 'still' ? 'Still' : 'Moving';
    this.quality.className = `badge quality ${tier === 'still' ? 'still' : 'moving'}`;
    document.body.dataset.quality = tier;
    document.body.dataset.frameSeq = String(header.client_seq ?? '');
    if (this.stats.hidden) return;
    const lat = this.latencies.length ? [...this.latencies].sort((a, b) => a - b)[Math.floor(this.latencies.length / 2)] : null;
    this.stats.textContent = [
      `fps      ${this.times.length}`,
      `latency  ${lat === null ? '–' : `${lat.toFixed(0)} ms`} (median of ${this.latencies.length})`,
      `frame    ${header.width}×${header.height}  ${(bytes / 1024).toFixed(0)} KiB`,
      `render   ${header.render_ms?.toFixed(1) ?? '–'} ms  encode ${header.encode_ms?.toFixed(1) ?? '–'} ms`,
      `tier     ${tier}  #${header.frame_id}`,
    ].join('\n');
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
