// The paint detail panel: identity, flop chart, flop index, and the measurement table.

import { api } from './api.js';
import { el, fmt } from './dom.js';
import { flopChart, flopIndex, flopRows } from './flopchart.js';

/** Rows shown of a long goniometric table before "n more": enough to read, short enough to scroll past. */
const MAX_TABLE_ROWS = 40;

function measurementRows(paint) {
  const m = paint?.measurement;
  if (!m) return [];
  const rows = [];
  for (const set of m.multi_angle ?? []) {
    for (const s of set.samples) rows.push({ instrument: set.instrument, incidence: s.incidence, geom: `as ${fmt(s.aspecular, 0)}${s.azimuth ? ` az ${fmt(s.azimuth, 0)}` : ''}`, L: s.L, a: s.a, b: s.b });
  }
  if (m.goniometric) {
    for (const s of m.goniometric.samples) rows.push({ instrument: m.goniometric.instrument, incidence: s.incidence, geom: `r ${fmt(s.reception, 0)}`, L: s.L, a: s.a, b: s.b });
  }
  return rows;
}

function measurementTable(rows) {
  const shown = rows.slice(0, MAX_TABLE_ROWS);
  const instruments = [...new Set(rows.map((r) => r.instrument))].join(', ');
  return el('div', { class: 'table-wrap' }, el('table', { 'data-table': 'measurement' },
    el('caption', {}, `Measurement, CIELAB D65/10° — ${instruments}`),
    el('thead', {}, el('tr', {}, ['i (°)', 'geometry (°)', 'L*', 'a*', 'b*'].map((h) => el('th', { scope: 'col' }, h)))),
    el('tbody', {}, shown.map((r) => el('tr', {},
      el('td', {}, fmt(r.incidence, 0)), el('td', {}, r.geom),
      el('td', {}, fmt(r.L)), el('td', {}, fmt(r.a)), el('td', {}, fmt(r.b)))))),
  rows.length > shown.length ? el('p', { class: 'hint' }, `${rows.length - shown.length} more geometries not shown`) : null);
}

export class DetailPanel {
  constructor(body) {
    this.body = body;
    this.shownId = null;
    this.token = 0;
  }

  async show(id) {
    if (!id) return;
    this.shownId = id;
    const token = ++this.token;
    this.body.replaceChildren(el('p', { class: 'hint' }, 'Loading…'));
    const [paint, flop] = await Promise.allSettled([api.getPaint(id), api.flop(id)]);
    if (token !== this.token) return;  // another paint was picked meanwhile
    const p = paint.status === 'fulfilled' ? (paint.value.paint ?? paint.value) : null;
    const parts = [];
    parts.push(el('div', { class: 'detail-head' },
      el('img', { src: api.swatchUrl(id), alt: '', width: 56, height: 56 }),
      el('div', {}, el('div', { class: 'name', 'data-detail-name': id }, p?.name ?? id),
        el('div', { class: 'hint' }, [p?.kind, p?.maker, p?.code].filter(Boolean).join(' · ')))));
    if (p?.description) parts.push(el('p', { class: 'hint' }, p.description));
    if (flop.status === 'fulfilled') {
      const rows = flopRows(flop.value);
      const fi = flopIndex(flop.value);
      const dl = el('dl', { class: 'kv' },
        el('dt', {}, 'Flop index'), el('dd', { 'data-flop-index': '' }, fi === null ? '–' : fmt(fi, 2)));
      if (p?.clearcoat) {
        dl.append(el('dt', {}, 'Gloss 20°'), el('dd', {}, `${fmt(p.clearcoat.gloss_20_gu, 0)} GU`),
          el('dt', {}, 'DOI'), el('dd', {}, fmt(p.clearcoat.doi, 0)));
      }
      if (p?.flakes) dl.append(el('dt', {}, 'Flakes'), el('dd', {}, `${fmt(p.flakes.size_um, 0)} µm, ${fmt(100 * p.flakes.coverage, 0)} % cover`));
      if (p?.source) dl.append(el('dt', {}, 'Source'), el('dd', {}, p.source.kind));
      parts.push(dl);
      if (rows.length) {
        parts.push(flopChart(rows), el('div', { class: 'legend' },
          el('span', {}, el('i', { style: 'background:#e6e6e6' }), 'L*'),
          el('span', {}, el('i', { style: 'background:#9fb9d0' }), 'C*ab')));
      }
    } else {
      parts.push(el('p', { class: 'hint' }, `Flop data unavailable: ${flop.reason.message}`));
    }
    const rows = measurementRows(p);
    if (rows.length) parts.push(measurementTable(rows));
    if (p?.source?.citation) parts.push(el('p', { class: 'hint' }, p.source.citation));
    this.body.replaceChildren(...parts);
  }
}
