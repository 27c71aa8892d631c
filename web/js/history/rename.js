// Renaming a run in its history row: an inline editor (Enter saves, Escape cancels), PATCH
// /api/runs/{id}, the server's error shown under the input, naming the field.
import { api } from '../api.js';
import { bus } from '../state.js';
import { el } from '../dom.js';
import { setText, setAttr, describe } from './format.js';

// The PATCH answer is the full run; the list keeps the light fields only.
function stripHeavy(run) {
  const { spec, ...rest } = run;
  void spec;
  return rest;
}

// hist: the panel (history.js): view, rows, render(), focusIn(), setError().
export function createRename(hist) {
  const { view } = hist;

  function buildEditor(row, edit) {
    const id = row.id;
    const input = el('input', {
      type: 'text', class: 'rename-input', maxlength: '200', 'aria-label': `new name of run ${id}`,
      'aria-describedby': `history-rename-error-${id}`,
    });
    input.value = edit.draft;
    input.addEventListener('input', () => {
      edit.draft = input.value;
      if (edit.error) {
        edit.error = '';
        syncEditor(row, edit);
      }
    });
    input.addEventListener('keydown', (e) => {
      if (e.key === 'Enter') {
        e.preventDefault();
        save(id);
      } else if (e.key === 'Escape') {
        e.preventDefault();
        e.stopPropagation();
        cancel(id);
      }
    });
    const saveButton = el('button', { type: 'button', class: 'rename-save', text: 'Save', 'aria-label': `save the name of run ${id}` });
    const cancelButton = el('button', { type: 'button', class: 'rename-cancel', text: 'Cancel', 'aria-label': `cancel renaming run ${id}` });
    saveButton.addEventListener('click', () => save(id));
    cancelButton.addEventListener('click', () => cancel(id));
    const err = el('div', { class: 'error rename-error', role: 'alert', id: `history-rename-error-${id}` });
    row.c.name.replaceChildren(el('div', { class: 'rename' }, input, saveButton, cancelButton), err);
    row.editor = { input, save: saveButton, cancel: cancelButton, err };
    row.nameMode = 'edit';
  }

  function syncEditor(row, edit) {
    const { input, save: saveButton, cancel: cancelButton, err } = row.editor;
    setText(err, edit.error || '');
    setAttr(input, 'aria-invalid', edit.error ? 'true' : null);
    input.readOnly = !!edit.busy;
    saveButton.disabled = !!edit.busy;
    cancelButton.disabled = !!edit.busy;
  }

  function start(id) {
    const row = hist.rows.get(id);
    if (!row) return;
    view.confirming.delete(id);
    view.editing.set(id, { draft: row.run.name || '', error: '', busy: false });
    hist.render();
    const { input } = hist.rows.get(id).editor;
    input.focus();
    input.select();
  }

  function cancel(id) {
    view.editing.delete(id);
    hist.render();
    hist.focusIn(id, 'button.rename-run');
  }

  async function save(id) {
    const edit = view.editing.get(id);
    const row = hist.rows.get(id);
    if (!edit || edit.busy || !row) return;
    const name = row.editor.input.value;
    const bytes = new TextEncoder().encode(name).length;
    if (bytes > 200) {
      edit.error = `name: at most 200 bytes (this one has ${bytes})`;
      syncEditor(row, edit);
      row.editor.input.focus();
      return;
    }
    edit.busy = true;
    edit.error = '';
    syncEditor(row, edit);
    try {
      const updated = await api.renameRun(id, name);
      view.editing.delete(id);
      const i = view.runs.findIndex((r) => r.id === id);
      if (i >= 0) view.runs[i] = { ...view.runs[i], ...(updated && typeof updated === 'object' ? stripHeavy(updated) : { name }) };
      hist.render();
      hist.focusIn(id, 'button.rename-run');
      bus.emit('runs-changed', {});
    } catch (e) {
      edit.busy = false;
      // Name the field: the server's own (its message usually starts with it), else "name".
      const msg = e && e.message ? e.message : String(e);
      const field = (e && e.field) || 'name';
      edit.error = msg.startsWith(field) ? msg : `${field}: ${msg}`;
      const r = hist.rows.get(id);
      if (r && r.editor) {
        syncEditor(r, edit);
        r.editor.input.focus();
      } else {
        hist.setError(`Could not rename run ${id}: ${describe(e)}`);
      }
    }
  }

  return { buildEditor, syncEditor, start, cancel };
}
