// Environment upload and delete: a Radiance .hdr (equirectangular, 2:1) goes to
// POST /api/environments with a progress bar for the bytes; the server validates it with the
// renderer's own loader. The environment list itself is the light panel's (lights.js); the upload
// form's file field and bar, the offered id and deleting an upload are assets.js', shared with the
// Car panel (meshes.js).

import { api } from './api.js';
import { AssetDelete, freeId, ProgressBar, renderDeleteButton, showResult } from './assets.js';
import { FieldErrors } from './problems.js';

export class EnvironmentUpload {
  /**
   * @param {object} opts  store, lights (LightsPanel), form, file (input), progress (div), submit (button),
   *   remove (button), result (div), errors: {file, environment} slots; release(partialState) -> Promise
   */
  constructor(opts) {
    Object.assign(this, opts);
    this.bar = new ProgressBar(this.progress);
    this.fieldErrors = new FieldErrors({ file: this.errors.file, id: this.errors.file }, this.result);
    this.listErrors = new FieldErrors({ id: this.errors.environment }, this.errors.environment);
    this.deleting = new AssetDelete({
      noun: 'environment', store: this.store, release: this.release, request: api.deleteEnvironment,
      fallback: () => this.list.find((e) => e.builtin)?.id ?? 'showroom',
      slot: this.errors.environment, listErrors: this.listErrors, result: this.result, reload: () => this.load(),
    });
    this.form.addEventListener('submit', (e) => { e.preventDefault(); this.send(); });
    this.remove.addEventListener('click', () => this.deleting.confirm(this.store.get().environment));
    this.store.subscribe((s, changed) => { if (changed.includes('environment')) this.render(); });
    this.list = [];
  }

  async load() {
    try { this.list = await api.environments(); } catch { this.list = []; }
    this.lights.setEnvironments(this.list);
    this.render();
  }

  render() {
    renderDeleteButton(this.remove, this.list.find((e) => e.id === this.store.get().environment), 'environment');
  }

  async send() {
    const file = this.file.files[0];
    this.fieldErrors.clear();
    if (!file) { this.fieldErrors.show({ problems: [{ field: 'file', reason: 'choose a Radiance .hdr file first' }] }); return; }
    const id = freeId(file.name, new Set(this.list.map((e) => e.id)));
    this.submit.disabled = true;
    this.bar.reset();
    try {
      const info = await api.uploadEnvironment(file, id, this.bar.sending(file, { after: ['load', 'Checking the image…'] }));
      this.bar.set('done', 1, `Loaded ${file.name}`);
      showResult(this.result, 'ok', `Added the environment “${info.id}”.`);
      this.file.value = '';
      await this.load();
      this.store.update({ environment: info.id });
    } catch (err) {
      this.bar.set('failed', 1, 'Not added');
      this.fieldErrors.show(err, `${file.name} was refused`);
    } finally {
      this.submit.disabled = false;
    }
  }
}
