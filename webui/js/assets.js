// What the Car panel (meshes.js) and the environment upload (environments.js) share: the upload
// form's file field, error slot and progress bar (one <template> in index.html), the bar itself,
// the id an upload is offered, the result line, and deleting an upload (docs/api.md, 'Meshes and
// environments': DELETE refuses an asset an open session shows, 409).

import { el } from './dom.js';

/** Upload ids are 1-64 of a-z, 0-9, '-', '_' (server/api/assets.py's ASSET_ID). */
export function assetId(filename) {
  const stem = filename.replace(/\.[^.]*$/, '').toLowerCase().replace(/[^a-z0-9_-]+/g, '-').replace(/^[-_]+/, '');
  return stem.slice(0, 64) || 'upload';
}

/** The id an upload of `filename` is offered: its stem, or `<stem>-2`, `-3`, ... where `taken`
 *  (a Set of ids) has it. */
export function freeId(filename, taken) {
  const stem = assetId(filename);
  let id = stem;
  for (let n = 2; taken.has(id); n++) id = `${stem.slice(0, 60)}-${n}`;
  return id;
}

export const megabytes = (b) => `${(b / 1e6).toFixed(b < 1e7 ? 1 : 0)} MB`;

/**
 * Fill every `<form data-upload=PREFIX>` of `root` with the `#upload-fields` template: the file
 * input `PREFIX-file` under the label `data-label` (accepting `data-accept`), its error slot
 * `PREFIX-file-error` and the bar `PREFIX-progress` (its name `data-progress-label`), put before
 * what the form holds already (its own options and submit button).
 */
export function buildUploadForms(root = document) {
  const template = root.getElementById('upload-fields');
  for (const form of root.querySelectorAll('form[data-upload]')) {
    if (form.querySelector('input[type=file]')) continue;  // built already
    const prefix = form.dataset.upload;
    const fields = template.content.cloneNode(true);
    fields.querySelector('.label').textContent = form.dataset.label;
    const file = fields.querySelector('input[type=file]');
    file.id = `${prefix}-file`;
    file.accept = form.dataset.accept;
    fields.querySelector('.field-error').id = `${prefix}-file-error`;
    fields.querySelector('.progress').id = `${prefix}-progress`;
    fields.querySelector('progress').setAttribute('aria-label', form.dataset.progressLabel);
    form.prepend(fields);
  }
}

/** The bar and its text: `set(phase, fraction or null for indeterminate, text)`. `data-phase` is
 *  the present phase, `data-phases` every phase seen since the last `reset()`. */
export class ProgressBar {
  constructor(box) {
    this.box = box;
    this.bar = box.querySelector('progress');
    this.text = box.querySelector('.progress-text');
  }

  set(phase, fraction, text) {
    this.box.hidden = false;
    this.box.dataset.phase = phase;
    if (fraction === null) this.bar.removeAttribute('value');
    else this.bar.value = Math.max(0, Math.min(1, fraction));
    this.text.textContent = text;
    const seen = new Set((this.box.dataset.phases || '').split(',').filter(Boolean));
    seen.add(phase);
    this.box.dataset.phases = [...seen].join(',');
  }

  /**
   * The bytes of `file` on their way: phase 'upload' now, and the callback for api.js's
   * `onBytes(fraction)`. Once all are sent the bar goes to `after` ([phase, text], indeterminate:
   * the server is reading the file), or stays on 'upload' at 100 % without one. `size` adds the
   * file's size to the text.
   */
  sending(file, { after = null, size = false } = {}) {
    this.set('upload', 0, `Sending ${file.name}…`);
    const of = size ? ` of ${megabytes(file.size)}` : '';
    return (f) => {
      if (f < 1 || !after) this.set('upload', f, `Sending ${file.name}: ${Math.round(100 * f)} %${of}`);
      else this.set(after[0], null, after[1]);
    };
  }

  reset() { this.box.hidden = true; this.box.dataset.phases = ''; this.box.dataset.phase = ''; }
}

/** The form's result line: `outcome` 'ok' (shown in the ok colour), 'busy' or '' (plain text);
 *  `data-outcome` is what tests and automation wait on. */
export function showResult(result, outcome, text) {
  result.className = outcome === 'ok' ? 'result ok' : 'result';
  result.dataset.outcome = outcome;
  result.textContent = text;
}

/** The picker's Delete button for the chosen item ({id, builtin} or undefined): enabled for an
 *  upload only, its name saying which one. */
export function renderDeleteButton(button, item, noun) {
  const upload = Boolean(item) && item.builtin === false;
  button.disabled = !upload;
  button.setAttribute('aria-label', upload ? `Delete the uploaded ${noun} ${item.id}` : `Delete the uploaded ${noun} (built-ins cannot be deleted)`);
}

/**
 * Deleting an upload, for everyone, after one question beside the picker. The page's own session
 * stops showing it first (DELETE refuses an asset an open session shows); where the server refuses
 * all the same (another session shows it: 409), the view shows it again and the reason goes
 * beside the picker.
 */
export class AssetDelete {
  /**
   * @param {object} opts  noun ('mesh', 'environment': the words and the state's key), store,
   *   release(partialState) -> Promise (main.js: the session stops using an asset),
   *   request(id) -> Promise (the DELETE), fallback() -> the id shown instead,
   *   slot (the picker's error slot), listErrors (FieldErrors that own it), result (the form's
   *   result line), reload() -> Promise (the list again, after a delete)
   */
  constructor(opts) {
    Object.assign(this, opts);
  }

  /** The question, with Delete and Cancel, in the picker's slot. */
  confirm(id) {
    const box = this.slot;
    this.listErrors.clear();
    box.hidden = false;
    box.className = 'field-error confirm';
    box.replaceChildren(`Delete the ${this.noun} “${id}” for everyone? `,
      el('button', { type: 'button', 'data-confirm': 'delete', onclick: () => this.delete(id) }, 'Delete'),
      el('button', { type: 'button', 'data-confirm': 'cancel', onclick: () => { this.listErrors.clear(); box.className = 'field-error'; } }, 'Cancel'));
  }

  async delete(id) {
    this.slot.className = 'field-error';
    this.listErrors.clear();
    const key = this.noun;
    const shown = this.store.get()[key] === id;
    showResult(this.result, 'busy', `Deleting the ${this.noun} “${id}”…`);
    try {
      if (shown) await this.release({ [key]: this.fallback() });
      try { await this.request(id); } catch (err) {
        if (shown) await this.release({ [key]: id }).catch(() => {});  // refused: the view shows it again
        throw err;
      }
      showResult(this.result, 'ok', `Deleted the ${this.noun} “${id}”.`);
      await this.reload();
    } catch (err) {
      this.result.textContent = '';
      this.listErrors.show(err, `“${id}” was not deleted`);
    }
  }
}
