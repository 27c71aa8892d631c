// The run history panel: a table of stored runs (GET /api/runs), one page of 50 at a time,
// filtered by plant and status on the server and by name here, sorted here over the loaded
// page. Per row: pick for an overlay, Open, Rename (inline), Delete (inline confirmation).
// Rows are kept by id between reloads, so polling (every 2 s while a run goes, every 5 s
// otherwise, for runs started elsewhere) neither moves the focus nor throws away a rename
// being typed.
import { api } from './api.js';
import { state, bus, fmt } from './state.js';
import { el } from './dom.js';

const PAGE = 50;
const POLL_MS = 2000;
// Runs also start from scripts, the CLI or another student's browser: the list looks for
// them every 5 s while the page is visible (one GET of at most 50 rows).
const IDLE_POLL_MS = 5000;
const STATUSES = ['queued', 'running', 'completed', 'stopped', 'failed', 'interrupted'];
const LIVE = new Set(['queued', 'running']);
const FALLBACK_PLANTS = ['seesaw', 'qube', 'furuta'];

// Sortable columns: key, header, tooltip, the value sorted on (null sorts last either way).
const COLUMNS = [
  { key: 'id', label: 'ID', value: (r) => r.id, num: true },
  { key: 'name', label: 'Name', value: (r) => (r.name || '').toLowerCase() },
  { key: 'plant', label: 'Plant', value: (r) => r.plant || '' },
  { key: 'status', label: 'Status', value: (r) => r.status || '' },
  { key: 'created', label: 'Created', value: (r) => timeOf(r.created), num: true, left: true },
  { key: 'samples', label: 'Samples', title: 'stored samples, and the wall time the run took', value: (r) => r.samples, num: true },
  { key: 'balance_time_s', label: 't_b', unit: 's', title: 'balance time t_b (metrics.balance_time_s)', value: (r) => metric(r, 'balance_time_s'), num: true },
  { key: 'deviation_index', label: 'I_p', title: 'deviation index I_p (metrics.deviation_index)', value: (r) => metric(r, 'deviation_index'), num: true },
];

function metric(run, key) {
  const v = run.metrics ? run.metrics[key] : null;
  return typeof v === 'number' && Number.isFinite(v) ? v : null;
}

function timeOf(iso) {
  const t = iso ? Date.parse(iso) : NaN;
  return Number.isNaN(t) ? null : t;
}


function setText(node, text) {
  if (node.textContent !== text) node.textContent = text;
}

function setAttr(node, name, value) {
  if (value === null || value === undefined || value === '') {
    if (node.hasAttribute(name)) node.removeAttribute(name);
  } else if (node.getAttribute(name) !== String(value)) {
    node.setAttribute(name, value);
  }
}

const pad = (n) => String(n).padStart(2, '0');

// Local time, compact: "Dec 14 23:40:56" this year, "2025-12-14 23:40" before.
function formatCreated(iso) {
  const t = timeOf(iso);
  if (t === null) return { text: '—', title: '' };
  const d = new Date(t);
  const hms = `${pad(d.getHours())}:${pad(d.getMinutes())}:${pad(d.getSeconds())}`;
  const full = `${d.getFullYear()}-${pad(d.getMonth() + 1)}-${pad(d.getDate())} ${hms}`;
  const text = d.getFullYear() === new Date().getFullYear()
    ? `${d.toLocaleString(undefined, { month: 'short' })} ${d.getDate()} ${hms}`
    : full.slice(0, 16);
  return { text, title: `${full} local time` };
}

function wallSeconds(run) {
  const a = timeOf(run.started);
  if (a === null) return null;
  const b = timeOf(run.finished) ?? (LIVE.has(run.status) ? Date.now() : null);
  return b === null ? null : Math.max(0, (b - a) / 1000);
}

function formatWall(s) {
  if (s === null) return '';
  if (s < 10) return `${s.toFixed(2)} s`;
  if (s < 120) return `${s.toFixed(1)} s`;
  return `${Math.floor(s / 60)} min ${Math.round(s % 60)} s`;
}

export function initHistory(section) {
  const view = {
    runs: [],            // the loaded page, in the server's order
    total: 0,
    offset: 0,
    plant: '',
    status: '',
    search: '',
    sortKey: 'created',
    sortDir: 'desc',
    picked: new Set(),   // run ids picked for an overlay (kept across pages and filters)
    editing: new Map(),  // id -> {draft, error, busy}
    confirming: new Set(),
    openedId: null,
    loaded: false,
  };
  const rows = new Map(); // id -> {tr, cells..., sig, mode}
  let loadSeq = 0;
  let loading = null;
  let again = false;
  let pollTimer = null;

  // ---- the static parts -------------------------------------------------------------------

  const plantIds = (state.plants && state.plants.length ? state.plants.map((p) => p.id) : FALLBACK_PLANTS);
  const plantName = (id) => {
    const p = (state.plants || []).find((q) => q.id === id);
    return p ? p.name : '';
  };

  const plantSelect = el('select', { id: 'history-filter-plant' },
    el('option', { value: '', text: 'all' }),
    ...plantIds.map((id) => el('option', { value: id, text: id, title: plantName(id) || null })));
  const statusSelect = el('select', { id: 'history-filter-status' },
    el('option', { value: '', text: 'all' }),
    ...STATUSES.map((s) => el('option', { value: s, text: s })));
  const searchInput = el('input', {
    id: 'history-search', type: 'search', placeholder: 'part of a name', autocomplete: 'off', spellcheck: 'false',
  });
  const reloadButton = el('button', { type: 'button', class: 'history-reload', text: 'Reload', title: 'load the list again' });

  const filters = el('div', { class: 'history-toolbar', role: 'search', 'aria-label': 'filter runs' },
    el('label', { class: 'field', for: 'history-filter-plant' }, el('span', { text: 'Plant' }), plantSelect),
    el('label', { class: 'field', for: 'history-filter-status' }, el('span', { text: 'Status' }), statusSelect),
    el('label', { class: 'field history-search-field', for: 'history-search' }, el('span', { text: 'Name contains' }), searchInput),
    reloadButton);

  const overlayButton = el('button', { id: 'overlay-button', type: 'button', class: 'primary', disabled: true, text: 'Overlay' });
  const pickedInfo = el('span', { class: 'history-picked', 'aria-live': 'polite' });
  const clearPicks = el('button', { type: 'button', class: 'history-clear-picks', text: 'Clear picks', hidden: true });
  const overlayBar = el('div', { class: 'history-overlay-bar' }, overlayButton, pickedInfo, clearPicks);

  const errorBox = el('div', { id: 'history-error', role: 'alert', class: 'error' });
  const statusLine = el('div', { class: 'history-status', role: 'status', 'aria-live': 'polite' });

  const headRow = el('tr');
  const pickTh = el('th', { scope: 'col', class: 'col-pick' }, el('span', { class: 'sr-only', text: 'Overlay' }));
  headRow.append(pickTh);
  const sortThs = new Map();
  for (const c of COLUMNS) {
    const arrow = el('span', { class: 'sort-arrow', 'aria-hidden': 'true' });
    const btn = el('button', { type: 'button', class: 'sort', title: c.title || null },
      el('span', { text: c.label }), c.unit ? el('span', { class: 'unit', text: ` (${c.unit})` }) : null, arrow);
    btn.addEventListener('click', () => toggleSort(c.key));
    const th = el('th', { scope: 'col', class: `col-${c.key}${c.num && !c.left ? ' num' : ''}`, dataset: { sort: c.key } }, btn);
    sortThs.set(c.key, { th, arrow });
    headRow.append(th);
  }
  headRow.append(el('th', { scope: 'col', class: 'col-actions' }, el('span', { text: 'Actions' })));

  const tbody = el('tbody');
  const table = el('table', { id: 'history-table', class: 'data history-table' },
    el('caption', { class: 'sr-only', text: 'Stored runs, newest first unless sorted otherwise' }),
    el('thead', {}, headRow), tbody);
  const empty = el('p', { class: 'history-empty', hidden: true });
  const scroller = el('div', { class: 'history-scroll', role: 'region', 'aria-label': 'run history table', tabindex: '0' }, table);

  const prevButton = el('button', { type: 'button', class: 'history-prev', text: '‹ Prev', disabled: true, 'aria-label': 'previous page' });
  const nextButton = el('button', { type: 'button', class: 'history-next', text: 'Next ›', disabled: true, 'aria-label': 'next page' });
  const totalText = el('span', { class: 'history-total', id: 'history-total' });
  const pageText = el('span', { class: 'history-page hint' });
  const pager = el('div', { class: 'history-pager' }, totalText, pageText, el('span', { class: 'spacer' }), prevButton, nextButton);

  section.classList.add('history');
  section.append(filters, errorBox, overlayBar, scroller, empty, pager, statusLine);

  // ---- loading ----------------------------------------------------------------------------

  function schedulePoll() {
    clearTimeout(pollTimer);
    pollTimer = null;
    const live = view.runs.some((r) => LIVE.has(r.status));
    if (live || document.visibilityState === 'visible') pollTimer = setTimeout(() => load(), live ? POLL_MS : IDLE_POLL_MS);
  }
  document.addEventListener('visibilitychange', () => {
    if (document.visibilityState === 'visible') load();
  });

  async function load() {
    if (loading) {
      again = true;
      return loading;
    }
    const seq = ++loadSeq;
    clearTimeout(pollTimer);
    section.setAttribute('aria-busy', 'true');
    loading = (async () => {
      try {
        const res = await api.runs({ limit: PAGE, offset: view.offset, plant: view.plant, status: view.status });
        if (seq !== loadSeq) return;
        const list = Array.isArray(res && res.runs) ? res.runs : [];
        view.total = Number.isFinite(res && res.total) ? res.total : list.length;
        // A page past the end (after deletes): step back to the last one that has runs.
        if (list.length === 0 && view.offset > 0 && view.total > 0) {
          view.offset = Math.max(0, Math.floor((view.total - 1) / PAGE) * PAGE);
          again = true;
        }
        view.runs = list;
        view.loaded = true;
        if (view.total === 0 && !view.plant && !view.status) view.picked.clear(); // nothing left to pick
        setError('');
      } catch (e) {
        if (seq !== loadSeq) return;
        setError(`Could not load the run history: ${describe(e)}`);
      } finally {
        section.removeAttribute('aria-busy');
      }
      render();
    })();
    try {
      await loading;
    } finally {
      loading = null;
      if (again) {
        again = false;
        load();
      } else {
        schedulePoll();
      }
    }
  }

  function describe(e) {
    const msg = e && e.message ? e.message : String(e);
    return e && e.field && !msg.includes(e.field) ? `${e.field}: ${msg}` : msg;
  }

  function setError(msg) {
    setText(errorBox, msg);
  }

  // ---- rendering --------------------------------------------------------------------------

  function visibleRuns() {
    const q = view.search.trim().toLowerCase();
    let list = q ? view.runs.filter((r) => (r.name || '').toLowerCase().includes(q)) : view.runs.slice();
    const col = COLUMNS.find((c) => c.key === view.sortKey);
    if (col) {
      const dir = view.sortDir === 'asc' ? 1 : -1;
      list = list
        .map((r, i) => ({ r, i, v: col.value(r) }))
        .sort((a, b) => {
          const an = a.v === null || a.v === undefined;
          const bn = b.v === null || b.v === undefined;
          if (an || bn) return an === bn ? a.i - b.i : an ? 1 : -1; // missing values last
          let d = col.num ? a.v - b.v : String(a.v).localeCompare(String(b.v), undefined, { numeric: true });
          if (d === 0) d = a.r.id - b.r.id;
          return d * dir;
        })
        .map((x) => x.r);
    }
    return list;
  }

  function render() {
    // Header sort state.
    for (const [key, { th, arrow }] of sortThs) {
      const on = key === view.sortKey;
      setAttr(th, 'aria-sort', on ? (view.sortDir === 'asc' ? 'ascending' : 'descending') : 'none');
      setText(arrow, on ? (view.sortDir === 'asc' ? ' ▲' : ' ▼') : '');
      th.classList.toggle('sorted', on);
    }

    const list = visibleRuns();
    const ids = new Set(list.map((r) => r.id));
    // Drop rows that left the view (deleted, filtered out, other page).
    for (const [id, row] of rows) {
      if (!ids.has(id)) {
        row.tr.remove();
        rows.delete(id);
      }
    }
    // Forget the edit / confirm state of runs no longer loaded.
    const loadedIds = new Set(view.runs.map((r) => r.id));
    for (const id of [...view.editing.keys()]) if (!loadedIds.has(id)) view.editing.delete(id);
    for (const id of [...view.confirming]) if (!loadedIds.has(id)) view.confirming.delete(id);

    // Create or update each row, then put them in order moving as few as possible (a moved
    // row that holds the focus would lose it).
    list.forEach((run, i) => {
      let row = rows.get(run.id);
      if (!row) {
        row = makeRow(run.id);
        rows.set(run.id, row);
      }
      updateRow(row, run);
      const at = tbody.children[i];
      if (at !== row.tr) tbody.insertBefore(row.tr, at || null);
    });
    while (tbody.children.length > list.length) tbody.lastElementChild.remove();

    // Empty states.
    let emptyText = '';
    if (view.loaded && list.length === 0) {
      if (view.total === 0 && !view.plant && !view.status) emptyText = 'No runs yet. Start one in the Run panel; it appears here.';
      else if (view.runs.length === 0) emptyText = 'No runs match these filters.';
      else emptyText = `No run on this page has a name containing “${view.search.trim()}”.`;
    }
    empty.hidden = !emptyText;
    setText(empty, emptyText);
    table.classList.toggle('is-empty', list.length === 0);

    // Pager.
    const filtered = view.plant || view.status;
    setText(totalText, `${view.total} run${view.total === 1 ? '' : 's'}${filtered ? ' match' + (view.total === 1 ? 'es' : '') : ''}`);
    const first = view.runs.length ? view.offset + 1 : 0;
    const last = view.offset + view.runs.length;
    const pages = Math.max(1, Math.ceil(view.total / PAGE));
    const page = Math.floor(view.offset / PAGE) + 1;
    setText(pageText, view.total > PAGE ? `${first}–${last}, page ${page} of ${pages}` : '');
    prevButton.disabled = view.offset <= 0;
    nextButton.disabled = view.offset + PAGE >= view.total;

    const live = view.runs.filter((r) => LIVE.has(r.status)).length;
    setText(statusLine, live ? `${live} run${live === 1 ? '' : 's'} going; refreshing every ${POLL_MS / 1000} s` : '');

    updateOverlayBar();
  }

  function makeRow(id) {
    const tr = el('tr', { dataset: { runId: String(id) } });
    const pick = el('input', { type: 'checkbox', class: 'overlay-pick', 'aria-label': `overlay run ${id}` });
    pick.addEventListener('change', () => {
      if (pick.checked) view.picked.add(id);
      else view.picked.delete(id);
      updateOverlayBar();
    });
    const c = {
      pick: el('td', { class: 'col-pick' }, pick),
      id: el('td', { class: 'col-id num mono' }),
      name: el('td', { class: 'col-name' }),
      plant: el('td', { class: 'col-plant' }),
      status: el('td', { class: 'col-status' }),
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
        cancelDelete(id);
      }
    });
    return { id, tr, pick, c, nameMode: '', actionsMode: '', run: null };
  }

  function updateRow(row, run) {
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
      if (row.nameMode !== 'edit') buildEditor(row, edit);
      syncEditor(row, edit);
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

  function setMetric(td, run, key) {
    const v = metric(run, key);
    setText(td, v === null ? '—' : fmt(v));
    setAttr(td, 'data-value', v === null ? null : String(v));
    const reason = run.metrics && run.metrics.reasons ? run.metrics.reasons[key] : '';
    setAttr(td, 'title', v === null ? (reason || (LIVE.has(run.status) ? 'not known while the run goes' : 'not available')) : null);
  }

  function buildActions(row, mode) {
    const id = row.id;
    const { actions } = row.c;
    if (mode === 'confirm') {
      const yes = el('button', { type: 'button', class: 'danger confirm-delete', text: 'Yes', 'aria-label': `yes, delete run ${id}` });
      const no = el('button', { type: 'button', class: 'cancel-delete', text: 'No', 'aria-label': `no, keep run ${id}` });
      yes.addEventListener('click', () => doDelete(id));
      no.addEventListener('click', () => cancelDelete(id));
      const q = el('span', { class: 'confirm-text', id: `history-confirm-${id}`, text: `Delete run ${id}?` });
      actions.replaceChildren(el('div', { class: 'confirm', role: 'group', 'aria-labelledby': q.id }, q, yes, no));
    } else {
      const open = el('button', { type: 'button', class: 'open-run', text: 'Open', 'aria-label': `open run ${id}` });
      const rename = el('button', { type: 'button', class: 'rename-run', text: 'Rename', 'aria-label': `rename run ${id}` });
      const del = el('button', { type: 'button', class: 'delete-run', text: 'Delete', 'aria-label': `delete run ${id}` });
      open.addEventListener('click', () => {
        view.openedId = id;
        bus.emit('open-run', { id });
        render();
      });
      rename.addEventListener('click', () => startRename(id));
      del.addEventListener('click', () => askDelete(id));
      actions.replaceChildren(el('div', { class: 'actions' }, open, rename, del));
    }
    row.actionsMode = mode;
  }

  // ---- rename -----------------------------------------------------------------------------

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
        saveRename(id);
      } else if (e.key === 'Escape') {
        e.preventDefault();
        e.stopPropagation();
        cancelRename(id);
      }
    });
    const save = el('button', { type: 'button', class: 'rename-save', text: 'Save', 'aria-label': `save the name of run ${id}` });
    const cancel = el('button', { type: 'button', class: 'rename-cancel', text: 'Cancel', 'aria-label': `cancel renaming run ${id}` });
    save.addEventListener('click', () => saveRename(id));
    cancel.addEventListener('click', () => cancelRename(id));
    const err = el('div', { class: 'error rename-error', role: 'alert', id: `history-rename-error-${id}` });
    row.c.name.replaceChildren(el('div', { class: 'rename' }, input, save, cancel), err);
    row.editor = { input, save, cancel, err };
    row.nameMode = 'edit';
  }

  function syncEditor(row, edit) {
    const { input, save, cancel, err } = row.editor;
    setText(err, edit.error || '');
    setAttr(input, 'aria-invalid', edit.error ? 'true' : null);
    input.readOnly = !!edit.busy;
    save.disabled = !!edit.busy;
    cancel.disabled = !!edit.busy;
  }

  function startRename(id) {
    const row = rows.get(id);
    if (!row) return;
    view.confirming.delete(id);
    view.editing.set(id, { draft: row.run.name || '', error: '', busy: false });
    render();
    const { input } = rows.get(id).editor;
    input.focus();
    input.select();
  }

  function cancelRename(id) {
    view.editing.delete(id);
    render();
    focusIn(id, 'button.rename-run');
  }

  async function saveRename(id) {
    const edit = view.editing.get(id);
    const row = rows.get(id);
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
      render();
      focusIn(id, 'button.rename-run');
      bus.emit('runs-changed', {});
    } catch (e) {
      edit.busy = false;
      // Name the field: the server's own (its message usually starts with it), else "name".
      const msg = e && e.message ? e.message : String(e);
      const field = (e && e.field) || 'name';
      edit.error = msg.startsWith(field) ? msg : `${field}: ${msg}`;
      const r = rows.get(id);
      if (r && r.editor) {
        syncEditor(r, edit);
        r.editor.input.focus();
      } else {
        setError(`Could not rename run ${id}: ${describe(e)}`);
      }
    }
  }

  // The PATCH answer is the full run; the list keeps the light fields only.
  function stripHeavy(run) {
    const { spec, ...rest } = run;
    void spec;
    return rest;
  }

  // ---- delete -----------------------------------------------------------------------------

  function askDelete(id) {
    view.confirming.add(id);
    render();
    focusIn(id, 'button.cancel-delete');
  }

  function cancelDelete(id) {
    view.confirming.delete(id);
    render();
    focusIn(id, 'button.delete-run');
  }

  async function doDelete(id) {
    const row = rows.get(id);
    if (!row || row.deleting) return;
    row.deleting = true;
    render();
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
      setError('');
      render();
      if (nextId !== null && rows.has(nextId)) focusIn(nextId, 'button.delete-run');
      else searchInput.focus();
      setText(statusLine, `Run ${id} deleted.`);
      bus.emit('runs-changed', {});
    } catch (e) {
      row.deleting = false;
      setError(`Could not delete run ${id}: ${describe(e)}`);
      render();
      focusIn(id, 'button.cancel-delete');
    }
  }

  function focusIn(id, selector) {
    const row = rows.get(id);
    const target = row && row.tr.querySelector(selector);
    if (target) target.focus();
  }

  // ---- sort, filters, paging, overlay -----------------------------------------------------

  function toggleSort(key) {
    if (view.sortKey === key) view.sortDir = view.sortDir === 'asc' ? 'desc' : 'asc';
    else {
      view.sortKey = key;
      view.sortDir = 'asc';
    }
    render();
  }

  function updateOverlayBar() {
    const n = view.picked.size;
    overlayButton.disabled = n < 1;
    setText(overlayButton, n > 1 ? `Overlay ${n} runs` : n === 1 ? 'Overlay 1 run' : 'Overlay');
    setText(pickedInfo, n ? `picked: ${[...view.picked].sort((a, b) => a - b).join(', ')}` : 'Pick runs to draw them on the same axes.');
    pickedInfo.classList.toggle('hint', !n);
    clearPicks.hidden = n === 0;
    for (const row of rows.values()) {
      row.pick.checked = view.picked.has(row.id);
      row.tr.classList.toggle('picked', row.pick.checked);
    }
  }

  overlayButton.addEventListener('click', () => {
    const ids = [...view.picked].sort((a, b) => a - b);
    if (ids.length) bus.emit('overlay', { ids });
  });
  clearPicks.addEventListener('click', () => {
    view.picked.clear();
    updateOverlayBar();
    overlayButton.focus();
  });

  plantSelect.addEventListener('change', () => {
    view.plant = plantSelect.value;
    view.offset = 0;
    load();
  });
  statusSelect.addEventListener('change', () => {
    view.status = statusSelect.value;
    view.offset = 0;
    load();
  });
  searchInput.addEventListener('input', () => {
    view.search = searchInput.value;
    render();
  });
  searchInput.addEventListener('keydown', (e) => {
    if (e.key === 'Escape' && searchInput.value) {
      e.preventDefault();
      searchInput.value = '';
      view.search = '';
      render();
    }
  });
  reloadButton.addEventListener('click', () => load());
  prevButton.addEventListener('click', () => {
    view.offset = Math.max(0, view.offset - PAGE);
    load();
  });
  nextButton.addEventListener('click', () => {
    if (view.offset + PAGE < view.total) view.offset += PAGE;
    load();
  });

  // ---- the bus ----------------------------------------------------------------------------

  bus.on('runs-changed', () => load());
  bus.on('run-started', () => load());
  bus.on('run-finished', () => load());
  bus.on('open-run', (d) => {
    const id = d && Number(d.id);
    if (Number.isFinite(id) && id !== view.openedId) {
      view.openedId = id;
      render();
    }
  });

  render();
  load();
}
