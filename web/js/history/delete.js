// Deleting a run from its history row: an inline confirmation (Yes / No, Escape keeps it),
// DELETE /api/runs/{id} (the server stops a running run first), the focus moved to the
// next row's Delete.
import { api } from '../api.js';
import { bus } from '../state.js';
import { describe } from './format.js';

// hist: the panel (history.js): view, rows, render(), focusIn(), setError(), toolbar.
export function createDelete(hist) {
  const { view } = hist;

  function ask(id) {
    view.confirming.add(id);
    hist.render();
    hist.focusIn(id, 'button.cancel-delete');
  }

  function cancel(id) {
    view.confirming.delete(id);
    hist.render();
    hist.focusIn(id, 'button.delete-run');
  }

  async function confirm(id) {
    const row = hist.rows.get(id);
    if (!row || row.deleting) return;
    row.deleting = true;
    hist.render();
    // Where the focus goes after: the next row's Delete, else the previous row's, else search.
    const next = row.tr.nextElementSibling || row.tr.previousElementSibling;
    const nextId = next ? Number(next.dataset.runId) : null;
    try {
      await api.deleteRun(id);
      view.confirming.delete(id);
      view.editing.delete(id);
      view.picked.delete(id);
      if (view.openedId === id) view.openedId = null;
      view.runs = view.runs.filter((r) => r.id !== id);
      view.total = Math.max(0, view.total - 1);
      hist.setError('');
      hist.render();
      if (nextId !== null && hist.rows.has(nextId)) hist.focusIn(nextId, 'button.delete-run');
      else hist.toolbar.searchInput.focus();
      hist.toolbar.say(`Run ${id} deleted.`);
      bus.emit('runs-changed', {});
    } catch (e) {
      row.deleting = false;
      hist.setError(`Could not delete run ${id}: ${describe(e)}`);
      hist.render();
      hist.focusIn(id, 'button.cancel-delete');
    }
  }

  return { ask, cancel, confirm };
}
