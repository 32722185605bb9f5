// The flop chart: L* and chroma C*ab against aspecular angle, as SVG.
// C*ab = sqrt(a*^2 + b*^2) (CIE 15:2004, eq. 8.13); taken from the server where it sends it.

import { svg } from './dom.js';

/**
 * The rows of a /api/paints/{id}/flop answer, whatever container it uses: a list of
 * {aspecular, L, a, b[, C]} (also under `angles`, `geometries`, `samples`, `data`), or an object
 * keyed by geometry name ("45as15": {L, a, b}).
 *
 * @returns {{incidence: number|null, aspecular: number, L: number, a: number, b: number, C: number, name: string}[]}
 *   sorted by aspecular angle (degrees)
 */
export function flopRows(flop) {
  if (Array.isArray(flop?.Lab) && Array.isArray(flop?.aspecular ?? flop?.aspecular_deg)) {
    // column form: aspecular (n,) and Lab (n, 3)
    const as = flop.aspecular ?? flop.aspecular_deg;
    const inc = flop.incidence_deg ?? flop.incidence ?? 45;
    return flopRows(as.map((a, i) => ({ incidence: inc, aspecular: a, name: `${inc}as${a}`, L: flop.Lab[i][0], a: flop.Lab[i][1], b: flop.Lab[i][2] })));
  }
  let list = Array.isArray(flop) ? flop
    : flop?.angles ?? flop?.geometries ?? flop?.samples ?? flop?.data ?? flop?.lab ?? flop?.rows ?? null;
  if (list && !Array.isArray(list) && typeof list === 'object') {
    list = Object.entries(list).map(([name, v]) => ({ name, ...v }));
  }
  if (!Array.isArray(list)) return [];
  const rows = list.map((r) => {
    const lab = Array.isArray(r.lab) ? r.lab : Array.isArray(r.Lab) ? r.Lab : null;
    const L = r.L ?? r['L*'] ?? lab?.[0];
    const a = r.a ?? r['a*'] ?? lab?.[1];
    const b = r.b ?? r['b*'] ?? lab?.[2];
    let as = r.aspecular ?? r.aspecular_deg ?? r.as ?? r.angle;
    let inc = r.incidence ?? r.incidence_deg ?? flop?.incidence_deg ?? null;
    const name = r.name ?? r.geometry ?? '';
    const m = /^(\d+)as(-?\d+)$/.exec(name);
    if (as === undefined && m) { inc = Number(m[1]); as = Number(m[2]); }
    const C = r.C ?? r['C*'] ?? r.chroma ?? Math.hypot(a, b);
    return { incidence: inc, aspecular: Number(as), L: Number(L), a: Number(a), b: Number(b), C: Number(C), name };
  }).filter((r) => [r.aspecular, r.L, r.a, r.b].every(Number.isFinite));
  return rows.sort((p, q) => p.aspecular - q.aspecular);
}

export function flopIndex(flop) {
  const v = flop?.flop_index ?? flop?.flopIndex ?? flop?.flop;
  return typeof v === 'number' ? v : null;
}

/** Axis top: the next multiple of 20 above the largest value (L* and C* share the axis). */
const niceTop = (max) => Math.max(20, Math.ceil(max / 20) * 20);

/**
 * Draw the chart.
 *
 * @param {ReturnType<typeof flopRows>} rows  one incidence's rows (the first incidence is drawn)
 * @returns {SVGSVGElement}
 */
export function flopChart(rows) {
  const W = 300, H = 170, m = { l: 34, r: 10, t: 10, b: 28 };
  const inc = rows.find((r) => r.incidence !== null)?.incidence ?? null;
  const pts = inc === null ? rows : rows.filter((r) => r.incidence === inc);
  const xs = pts.map((r) => r.aspecular);
  const x0 = Math.min(-15, ...xs), x1 = Math.max(110, ...xs);
  const y1 = niceTop(Math.max(...pts.map((r) => Math.max(r.L, r.C)), 0));
  const X = (v) => m.l + ((v - x0) / (x1 - x0)) * (W - m.l - m.r);
  const Y = (v) => H - m.b - (v / y1) * (H - m.t - m.b);
  const chart = svg('svg', { class: 'flop-chart', viewBox: `0 0 ${W} ${H}`, role: 'img',
    'aria-label': `Flop chart: L* and C*ab against aspecular angle${inc !== null ? ` at ${inc}° incidence` : ''}` });
  const grid = svg('g', { class: 'grid' });
  const axis = svg('g', { class: 'axis' });
  for (let v = 0; v <= y1; v += 20) {
    grid.append(svg('line', { x1: m.l, x2: W - m.r, y1: Y(v), y2: Y(v) }));
    axis.append(svg('text', { x: m.l - 4, y: Y(v) + 3, 'text-anchor': 'end' }, String(v)));
  }
  for (const v of xs) {
    axis.append(svg('text', { x: X(v), y: H - m.b + 12, 'text-anchor': 'middle' }, String(Math.round(v))));
  }
  axis.append(svg('line', { x1: m.l, x2: W - m.r, y1: H - m.b, y2: H - m.b }));
  axis.append(svg('line', { x1: m.l, x2: m.l, y1: m.t, y2: H - m.b }));
  axis.append(svg('text', { x: (m.l + W - m.r) / 2, y: H - 4, 'text-anchor': 'middle' }, 'aspecular angle (°)'));
  chart.append(grid, axis);
  for (const key of ['L', 'C']) {
    const d = pts.map((r, i) => `${i ? 'L' : 'M'}${X(r.aspecular).toFixed(1)},${Y(r[key]).toFixed(1)}`).join('');
    chart.append(svg('path', { class: key, d, 'data-series': key }));
    for (const r of pts) chart.append(svg('circle', { class: key, cx: X(r.aspecular), cy: Y(r[key]), r: 2.2 },
      svg('title', {}, `${r.name || `as ${r.aspecular}°`}: ${key === 'L' ? 'L*' : 'C*'} ${r[key].toFixed(1)}`)));
  }
  return chart;
}
