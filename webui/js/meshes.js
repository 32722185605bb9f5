// The car: pick the session's mesh (built-in or uploaded), upload a new one, delete an upload.
//
// An upload takes the API's two steps (docs/api.md, 'Meshes and environments'):
//   1. POST /api/meshes/inspect stages the file and lists its materials; the progress bar
//      follows the bytes sent (XMLHttpRequest's upload progress).
//   2. The form lists the materials with a checkbox each, ticked where the server would paint
//      on its own, and the units / up / forward overrides; POST /api/meshes with the staged token
//      keeps the file, while GET /api/meshes/staged/{token} drives the bar through the load
//      (parse, repair, LOD chain, saving).
// A refusal is shown beside the control whose field the server names (problems.js). The upload
// form's file field and bar, the offered id and deleting an upload are assets.js', shared with
// the environment upload.

import { api } from './api.js';
import { AssetDelete, freeId, megabytes, ProgressBar, renderDeleteButton, showResult } from './assets.js';
import { el } from './dom.js';
import { FieldErrors } from './problems.js';

/** Progress of a loading upload is asked this often: a few requests a second, no load to speak of. */
const PROGRESS_POLL_MS = 250;
/** What the form offers for the file's units and axes (server/geometry/frame.py's Orientation). */
export const UNITS = [['auto', 'Detect'], ['m', 'metres'], ['cm', 'centimetres'], ['mm', 'millimetres'], ['in', 'inches'], ['ft', 'feet']];
export const AXES = ['auto', '+y', '+z', '-y', '-z', '+x', '-x'];

const count = (n) => (Number.isFinite(n) ? n.toLocaleString('en') : '–');

export class MeshPanel {
  /**
   * @param {object} opts  store; select, remove (button), info (p), form, file (input), progress (div),
   *   options (div), id (input), materials (div), units, up, forward (selects), submit (button),
   *   result (div), errors: {mesh, file, id, paint_materials, units, up_axis, forward_axis} slots;
   *   release(partialState) -> Promise: the page's session stops using an asset (before a delete)
   */
  constructor(opts) {
    Object.assign(this, opts);
    this.meshes = [];
    this.staged = null;   // the inspect answer of the chosen file
    this.bar = new ProgressBar(this.progress);
    this.fieldErrors = new FieldErrors({
      file: this.errors.file, staged: this.errors.file, id: this.errors.id, paint_materials: this.errors.paint_materials,
      units: this.errors.units, up_axis: this.errors.up_axis, forward_axis: this.errors.forward_axis,
    }, this.result);
    this.listErrors = new FieldErrors({ id: this.errors.mesh, mesh: this.errors.mesh }, this.errors.mesh);
    this.deleting = new AssetDelete({
      noun: 'mesh', store: this.store, release: this.release, request: api.deleteMesh, fallback: () => 'car',
      slot: this.errors.mesh, listErrors: this.listErrors, result: this.result, reload: () => this.load(),
    });
    this.units.replaceChildren(...UNITS.map(([v, label]) => el('option', { value: v }, label)));
    for (const s of [this.up, this.forward]) s.replaceChildren(...AXES.map((a) => el('option', { value: a }, a === 'auto' ? 'Detect' : a)));
    this.select.addEventListener('change', () => { this.listErrors.clear(); this.store.update({ mesh: this.select.value }); });
    this.remove.addEventListener('click', () => this.deleting.confirm(this.select.value));
    this.file.addEventListener('change', () => this.inspect());
    this.form.addEventListener('submit', (e) => { e.preventDefault(); this.add(); });
    this.store.subscribe((s, changed) => { if (changed.includes('mesh')) this.render(); });
  }

  async load() {
    try {
      this.meshes = await api.meshes();
    } catch (err) {
      this.listErrors.show(err, 'The mesh list is unavailable');
    }
    this.render();
    return this.meshes;
  }

  label(m) {
    if (m.builtin) return `${m.id} (built-in)`;
    return `${m.id} · ${count(m.triangles)} triangles`;
  }

  render() {
    const cur = this.store.get().mesh;
    const list = this.meshes.some((m) => m.id === cur) ? this.meshes : [...this.meshes, { id: cur, builtin: true }];
    this.select.replaceChildren(...list.map((m) => el('option', { value: m.id, 'data-builtin': String(m.builtin) }, this.label(m))));
    this.select.value = cur;
    const m = list.find((x) => x.id === cur);
    renderDeleteButton(this.remove, m, 'mesh');
    this.info.textContent = m && !m.builtin
      ? `${count(m.triangles)} triangles, ${count(m.painted_triangles)} painted${m.framing ? ` · ${framingText(m.framing)}` : ''}`
      : '';
  }

  /** Step 1: send the chosen file, list its materials. */
  async inspect() {
    const file = this.file.files[0];
    this.staged = null;
    this.options.hidden = true;
    this.fieldErrors.clear();
    this.result.textContent = '';
    if (!file) { this.bar.reset(); return; }
    this.bar.reset();
    try {
      this.staged = await api.inspectMesh(file, this.bar.sending(file, { after: ['inspect', 'Reading its materials…'], size: true }));
    } catch (err) {
      this.bar.reset();
      this.fieldErrors.show(err, `${file.name} was refused`);
      return;
    }
    this.bar.set('staged', 1, `${file.name} · ${this.staged.format} · ${megabytes(this.staged.size_bytes)}`
      + (this.staged.triangles ? ` · ${count(this.staged.triangles)} triangles` : ''));
    this.showOptions(file);
  }

  showOptions(file) {
    this.id.value = freeId(file.name, new Set(this.meshes.map((m) => m.id)));
    const mats = this.staged.materials ?? [];
    this.listed = mats;  // kept for the form: a refused load spends the staged token, not the choice
    this.materials.replaceChildren(mats.length
      ? el('ul', { class: 'materials' }, mats.map((m) => {
        const box = el('input', { type: 'checkbox', name: 'paint_materials', value: m.name, 'data-material': m.name });
        box.checked = Boolean(m.paint);
        const tags = [`${count(m.triangles)} triangles`, m.clearcoat ? 'clearcoat' : null].filter(Boolean).join(' · ');
        return el('li', {}, el('label', {}, box, el('span', { class: 'name' }, m.name), el('span', { class: 'sub' }, tags)));
      }))
      : el('p', { class: 'hint' }, `${this.staged.format} has no materials: the largest part is painted.`));
    this.materialsHint.textContent = mats.length
      ? (mats.some((m) => m.paint) ? 'Ticked: the parts the server recognises as paint. Change the choice if it is wrong.'
        : 'No material is recognisably paint: tick the body, or leave all unticked and the largest part is painted.')
      : '';
    this.options.hidden = false;
  }

  chosen() {
    const boxes = [...this.materials.querySelectorAll('input[data-material]')];
    const ticked = boxes.filter((b) => b.checked).map((b) => b.value);
    const guessed = (this.listed ?? []).filter((m) => m.paint).map((m) => m.name);
    // the server's own guess needs no override: the loader's rules then also say how they chose
    const same = ticked.length === guessed.length && ticked.every((n) => guessed.includes(n));
    return { id: this.id.value.trim(), units: this.units.value, up_axis: this.up.value, forward_axis: this.forward.value,
      paint_materials: same ? [] : ticked };
  }

  /** Step 2: keep the staged file with the chosen options; the bar follows the server's load. */
  async add() {
    const file = this.file.files[0];
    this.fieldErrors.clear();
    if (!file) { this.fieldErrors.show({ problems: [{ field: 'file', reason: 'choose a mesh file first' }] }); return; }
    const fields = this.chosen();
    const boxes = [...this.materials.querySelectorAll('input[data-material]')];
    // none ticked would give the paint back to the server's own rules, i.e. to its guess
    if (boxes.length && !boxes.some((b) => b.checked) && (this.listed ?? []).some((m) => m.paint)) {
      this.fieldErrors.show({ problems: [{ field: 'paint_materials', reason: 'tick at least one part to paint' }] });
      return;
    }
    if (this.meshes.some((m) => m.id === fields.id)) {
      this.fieldErrors.show({ problems: [{ field: 'id', reason: `a mesh “${fields.id}” exists: choose another id, or delete that one first` }] });
      return;
    }
    this.submit.disabled = true;
    try {
      // a refused load spends the staged file (the server removes it): send the file again
      if (!this.staged) this.staged = await api.inspectMesh(file, this.bar.sending(file));
      const token = this.staged.staged;
      this.staged = null;
      let done = false;
      const poll = async () => {
        while (!done) {
          try {
            const p = await api.meshProgress(token);
            if (done) break;
            if (p.state === 'loading') this.bar.set('load', p.fraction, `Loading: ${p.stage} (${Math.round(100 * p.fraction)} %)`);
            else if (p.state === 'staged') this.bar.set('load', 0, 'Loading: waiting for an upload worker');
          } catch { /* the answer below says what happened */ }
          await new Promise((resolve) => { setTimeout(resolve, PROGRESS_POLL_MS); });
        }
      };
      this.bar.set('load', 0, 'Loading…');
      poll();
      let info;
      try { info = await api.addMesh({ staged: token, ...fields }); } finally { done = true; }
      this.bar.set('done', 1, `Loaded ${file.name}`);
      showResult(this.result, 'ok', `Added “${info.id}”: ${count(info.triangles)} triangles, ${count(info.painted_triangles)} painted`
        + (info.framing ? `; ${framingText(info.framing)}` : '') + '.');
      this.options.hidden = true;
      this.file.value = '';
      await this.load();
      this.store.update({ mesh: info.id });
    } catch (err) {
      this.bar.set('failed', 1, 'Not loaded');
      this.fieldErrors.show(err, `${file.name} was refused`);
    } finally {
      this.submit.disabled = false;
    }
  }
}

/** The framing the loader chose ({units, scale, up_axis, forward_axis, how}), in words. */
export function framingText(f) {
  const parts = [];
  if (f.units) parts.push(`units ${f.units}${f.scale && f.scale !== 1 ? ` (×${Number(f.scale).toPrecision(3)})` : ''}`);
  if (f.up_axis) parts.push(`up ${f.up_axis}`);
  if (f.forward_axis) parts.push(`front ${f.forward_axis}`);
  return parts.join(', ');
}
