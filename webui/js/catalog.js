// The paint catalog: swatches, text search, kind filter. Clicking a paint shows it (and its
// detail); the "compare" box adds it to the comparison set (2-4 paints).

import { api } from './api.js';
import { el } from './dom.js';

/** Search waits 200 ms after the last key so typing does not send a request per letter. */
const SEARCH_DEBOUNCE_MS = 200;

export class Catalog {
  /**
   * @param {object} opts  list (ul), search (input), kind (select), count (p);
   *   onPick(paint), onToggleCompare(paint, on), isCompared(id), current() -> id shown
   */
  constructor(opts) {
    Object.assign(this, opts);
    this.paints = [];
    this.byId = new Map();
    let timer = null;
    this.search.addEventListener('input', () => { clearTimeout(timer); timer = setTimeout(() => this.load(), SEARCH_DEBOUNCE_MS); });
    this.kind.addEventListener('change', () => this.load());
  }

  async load() {
    const q = this.search.value.trim();
    const kind = this.kind.value;
    try {
      const { data, count } = await api.listPaints({ q, kind });
      this.paints = data;
      for (const p of data) this.byId.set(p.id, p);
      this.count.textContent = `${data.length} of ${count} paint${count === 1 ? '' : 's'}`;
      this.render();
    } catch (err) {
      this.count.textContent = `Catalog unavailable: ${err.message}`;
    }
    return this.paints;
  }

  /** Every paint, unfiltered (used to resolve ids in a shared link). */
  async all() {
    const { data } = await api.listPaints({ limit: 500 });
    for (const p of data) this.byId.set(p.id, p);
    return data;
  }

  name(id) { return this.byId.get(id)?.name ?? id; }

  render() {
    const current = this.current();
    this.list.replaceChildren(...this.paints.map((p) => {
      const sub = [p.kind, p.maker, p.code].filter(Boolean).join(' · ');
      const pick = el('button', { type: 'button', class: 'pick', 'data-paint': p.id, title: p.description || p.name },
        el('img', { class: 'swatch', src: api.swatchUrl(p.id), alt: '', loading: 'lazy', width: 36, height: 36 }),
        el('span', { class: 'meta' }, el('span', { class: 'name' }, p.name), el('span', { class: 'sub' }, sub)));
      pick.addEventListener('click', () => this.onPick(p));
      const box = el('input', { type: 'checkbox', 'data-compare': p.id, 'aria-label': `Compare ${p.name}` });
      box.checked = this.isCompared(p.id);
      box.addEventListener('change', () => this.onToggleCompare(p, box.checked));
      const li = el('li', { class: p.id === current ? 'current' : '' }, pick, el('label', { class: 'cmp' }, box, 'compare'));
      if (p.id === current) pick.setAttribute('aria-current', 'true');
      return li;
    }));
  }
}
