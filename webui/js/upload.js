// Upload of a paint file (JSON, POST /api/paints) or an instrument export (CSV,
// POST /api/paints/import). Where the server refuses one, its reasons are shown field by field.

import { api } from './api.js';
import { el } from './dom.js';

export class Upload {
  /** @param {object} opts form, file (input), result (div), onAdded(paint) */
  constructor(opts) {
    Object.assign(this, opts);
    this.form.addEventListener('submit', (e) => { e.preventDefault(); this.send(); });
  }

  async send() {
    const file = this.file.files[0];
    if (!file) { this.show('error', 'Choose a .json paint file or a .csv instrument export first.'); return; }
    this.show('', `Uploading ${file.name}…`);
    try {
      const isCsv = /\.csv$/i.test(file.name) || file.type === 'text/csv';
      const r = isCsv ? await api.importCsv(file) : await api.createPaint(await file.text());
      // POST /api/paints answers one PaintPublic, the CSV import a list {data: [PaintPublic]}
      const paint = r.data?.[0] ?? r.paint ?? r;
      this.show('ok', `Added “${paint.name ?? paint.id}”.`);
      this.onAdded(paint);
    } catch (err) {
      const problems = err.problems ?? [{ field: '', reason: err.message }];
      this.result.className = 'result error';
      this.result.dataset.outcome = 'error';
      this.result.replaceChildren(
        el('strong', {}, `The server refused ${file.name}${err.status ? ` (HTTP ${err.status})` : ''}:`),
        el('ul', {}, problems.map((p) => el('li', { 'data-field': p.field }, p.field ? el('code', {}, p.field) : null, p.field ? ': ' : '', p.reason))));
    }
  }

  show(kind, text) {
    this.result.className = `result ${kind}`;
    this.result.dataset.outcome = kind;
    this.result.textContent = text;
  }
}
