// One row of the run history per run, kept by id between reloads and updated in place:
// pick for an overlay, id, name (or the inline rename editor), plant, status badge,
// created, samples and wall time, t_b, I_p, and the actions (Open, Rename, Delete, or the
// delete confirmation).
import { state, bus, fmt } from '../state.js';
import { el } from '../dom.js';
import { LIVE, metric, setText, setAttr, formatCreated, wallSeconds, formatWall, verdictOf } from './format.js';

const plantName = (id) => {
  const p = (state.plants || []).find((q) => q.id === id);
  return p ? p.name : '';
};

function setMetric(td, run, key) {
  const v = metric(run, key);
  setText(td, v === null ? '—' : fmt(v));
  setAttr(td, 'data-value', v === null ? null : String(v));
  const reason = run.metrics && run.metrics.reasons ? run.metrics.reasons[key] : '';
  setAttr(td, 'title', v === null ? (reason || (LIVE.has(run.status) ? 'not known while the run goes' : 'not available')) : null);
}

// hist: the panel (history.js): view, render(), toolbar, rename, del.
export function createRows(hist) {
  const { view } = hist;

  function make(id) {
    const tr = el('tr', { dataset: { runId: String(id) } });
    const pick = el('input', { type: 'checkbox', class: 'overlay-pick', 'aria-label': `overlay run ${id}` });
    pick.addEventListener('change', () => {
      if (pick.checked) view.picked.add(id);
      else view.picked.delete(id);
      hist.toolbar.updateOverlayBar();
    });
    const c = {
      pick: el('td', { class: 'col-pick' }, pick),
      id: el('td', { class: 'col-id num mono' }),
      name: el('td', { class: 'col-name' }),
      plant: el('td', { class: 'col-plant' }),
      status: el('td', { class: 'col-status' }),
      verdict: el('td', { class: 'col-verdict' }),
      created: el('td', { class: 'col-created' }),
      samples: el('td', { class: 'col-samples num' }),
      tb: el('td', { class: 'col-balance_time_s num', dataset: { metric: 'balance_time_s' } }),
      ip: el('td', { class: 'col-deviation_index num', dataset: { metric: 'deviation_index' } }),
      actions: el('td', { class: 'col-actions' }),
    };
    tr.append(...Object.values(c));
    tr.addEventListener('keydown', (e) => {
      if (e.key === 'Escape' && view.confirming.has(id)) {
        e.preventDefault();
        hist.del.cancel(id);
      }
    });
    return { id, tr, pick, c, nameMode: '', actionsMode: '', run: null };
  }

  function buildActions(row, mode) {
    const id = row.id;
    const { actions } = row.c;
    if (mode === 'confirm') {
      const yes = el('button', { type: 'button', class: 'danger confirm-delete', text: 'Yes', 'aria-label': `yes, delete run ${id}` });
      const no = el('button', { type: 'button', class: 'cancel-delete', text: 'No', 'aria-label': `no, keep run ${id}` });
      yes.addEventListener('click', () => hist.del.confirm(id));
      no.addEventListener('click', () => hist.del.cancel(id));
      const q = el('span', { class: 'confirm-text', id: `history-confirm-${id}`, text: `Delete run ${id}?` });
      actions.replaceChildren(el('div', { class: 'confirm', role: 'group', 'aria-labelledby': q.id }, q, yes, no));
    } else {
      const open = el('button', { type: 'button', class: 'open-run', text: 'Open', 'aria-label': `open run ${id}` });
      const rename = el('button', { type: 'button', class: 'rename-run', text: 'Rename', 'aria-label': `rename run ${id}` });
      const del = el('button', { type: 'button', class: 'delete-run', text: 'Delete', 'aria-label': `delete run ${id}` });
      open.addEventListener('click', () => {
        view.openedId = id;
        bus.emit('open-run', { id });
        hist.render();
      });
      rename.addEventListener('click', () => hist.rename.start(id));
      del.addEventListener('click', () => hist.del.ask(id));
      actions.replaceChildren(el('div', { class: 'actions' }, open, rename, del));
    }
    row.actionsMode = mode;
  }

  function update(row, run) {
    const { c } = row;
    row.run = run;
    row.pick.checked = view.picked.has(run.id);
    row.tr.classList.toggle('picked', row.pick.checked);
    row.tr.classList.toggle('opened', view.openedId === run.id);
    setAttr(row.tr, 'aria-current', view.openedId === run.id ? 'true' : null);
    row.tr.dataset.status = run.status || '';

    setText(c.id, String(run.id));

    // Name: text, or the inline rename editor.
    const edit = view.editing.get(run.id);
    if (edit) {
      if (row.nameMode !== 'edit') hist.rename.buildEditor(row, edit);
      hist.rename.syncEditor(row, edit);
    } else {
      if (row.nameMode !== 'text') {
        c.name.replaceChildren(el('span', { class: 'name-text' }));
        row.nameMode = 'text';
      }
      const span = c.name.firstChild;
      setText(span, run.name || '(unnamed)');
      span.classList.toggle('unnamed', !run.name);
      setAttr(span, 'title', run.name || null);
    }

    setText(c.plant, run.plant || '—');
    setAttr(c.plant, 'title', plantName(run.plant) || null);

    // Status badge; a failed run's error as its tooltip.
    if (!c.status.firstChild) c.status.append(el('span', { class: 'badge' }));
    const badge = c.status.firstChild;
    setText(badge, run.status || '?');
    badge.className = `badge status-${run.status || 'unknown'}`;
    setAttr(c.status, 'data-status', run.status || '');
    setAttr(badge, 'title', run.error ? `error: ${run.error}` : null);

    // The verdict apart from the status: a completed run whose rig fell over fails.
    if (!c.verdict.firstChild) c.verdict.append(el('span', { class: 'badge' }));
    const vb = c.verdict.firstChild;
    const verdict = verdictOf(run);
    const vText = run.metrics && run.metrics.verdict ? run.metrics.verdict.text || '' : '';
    setText(vb, verdict === 'none' ? '—' : verdict);
    vb.className = `badge verdict-${verdict}`;
    setAttr(c.verdict, 'data-verdict', verdict);
    setAttr(vb, 'title', vText || (LIVE.has(run.status) ? 'judged when the run ends' : 'no verdict: no checks were run'));

    const created = formatCreated(run.created);
    if (!c.created.firstChild) c.created.append(el('time'));
    setText(c.created.firstChild, created.text);
    setAttr(c.created.firstChild, 'datetime', run.created || null);
    setAttr(c.created, 'title', created.title || null);

    const wall = wallSeconds(run);
    const n = Number.isFinite(run.samples) ? run.samples : null;
    if (!c.samples.firstChild) c.samples.append(el('span', { class: 'samples-n' }), el('span', { class: 'samples-wall' }));
    setText(c.samples.firstChild, n === null ? '—' : n.toLocaleString('en-US'));
    setText(c.samples.lastChild, wall === null ? '' : formatWall(wall));
    setAttr(c.samples, 'title', `${n === null ? 'no' : n} samples${wall === null ? '' : `; wall time ${wall.toFixed(3)} s`}`);

    setMetric(c.tb, run, 'balance_time_s');
    setMetric(c.ip, run, 'deviation_index');

    // Actions: Open / Rename / Delete, or the delete confirmation.
    const mode = view.confirming.has(run.id) ? 'confirm' : 'normal';
    if (row.actionsMode !== mode) buildActions(row, mode);
    for (const b of c.actions.querySelectorAll('button.rename-run')) b.disabled = !!edit;
    if (mode === 'confirm') for (const b of c.actions.querySelectorAll('button')) b.disabled = !!row.deleting;
  }

  return { make, update };
}
