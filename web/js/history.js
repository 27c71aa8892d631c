// The run history panel, assembled from web/js/history/: a table of stored runs (GET
// /api/runs), one page of 50 at a time, filtered by plant and status on the server and by
// name here (toolbar.js), sorted here over the loaded page. Per row (rows.js): pick for an
// overlay, Open, Rename inline (rename.js), Delete with an inline confirmation (delete.js).
// Below the table, the opened run's settings and "Load these settings" (run_settings.js).
// Rows are kept by id between reloads, so polling (every 2 s while a run goes, every 5 s
// otherwise, for runs started elsewhere) neither moves the focus nor throws away a rename
// being typed.
import { api } from './api.js';
import { bus } from './state.js';
import { el } from './dom.js';
import { PAGE, POLL_MS, IDLE_POLL_MS, LIVE, COLUMNS, setText, setAttr, describe } from './history/format.js';
import { createToolbar } from './history/toolbar.js';
import { createRows } from './history/rows.js';
import { createRename } from './history/rename.js';
import { createDelete } from './history/delete.js';
import { createRunSettings } from './history/run_settings.js';

export function initHistory(section) {
  const errorBox = el('div', { id: 'history-error', role: 'alert', class: 'error' });
  // The panel the parts share.
  const hist = {
    view: {
      runs: [],            // the loaded page, in the server's order
      total: 0,
      offset: 0,
      plant: '',
      status: '',
      verdict: '',
      search: '',
      sortKey: 'created',
      sortDir: 'desc',
      picked: new Set(),   // run ids picked for an overlay (kept across pages and filters)
      editing: new Map(),  // id -> {draft, error, busy}
      confirming: new Set(),
      openedId: null,
      loaded: false,
    },
    rows: new Map(),       // id -> {tr, pick, c (cells), nameMode, actionsMode, run, editor?}
    load: () => load(),
    render: () => render(),
    setError: (msg) => setText(errorBox, msg),
    focusIn(id, selector) {
      const row = hist.rows.get(id);
      const target = row && row.tr.querySelector(selector);
      if (target) target.focus();
    },
  };
  const { view, rows } = hist;
  hist.toolbar = createToolbar(hist);
  hist.rowParts = createRows(hist);
  hist.rename = createRename(hist);
  hist.del = createDelete(hist);

  const headRow = el('tr');
  headRow.append(el('th', { scope: 'col', class: 'col-pick' }, el('span', { class: 'sr-only', text: 'Overlay' })));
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

  section.classList.add('history');
  // The opened run's settings, K and start state, and "Load these settings".
  hist.runSettings = createRunSettings();
  section.append(hist.toolbar.filters, errorBox, hist.toolbar.overlayBar, scroller, empty, hist.toolbar.pager, hist.toolbar.statusLine,
    hist.runSettings.box);

  // ---- loading ----------------------------------------------------------------------------
  let loadSeq = 0;
  let loading = null;
  let again = false;
  let pollTimer = null;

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
        const res = await api.runs({ limit: PAGE, offset: view.offset, plant: view.plant, status: view.status, verdict: view.verdict });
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
        if (view.total === 0 && !view.plant && !view.status && !view.verdict) view.picked.clear(); // nothing left to pick
        hist.setError('');
      } catch (e) {
        if (seq !== loadSeq) return;
        hist.setError(`Could not load the run history: ${describe(e)}`);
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
        row = hist.rowParts.make(run.id);
        rows.set(run.id, row);
      }
      hist.rowParts.update(row, run);
      const at = tbody.children[i];
      if (at !== row.tr) tbody.insertBefore(row.tr, at || null);
    });
    while (tbody.children.length > list.length) tbody.lastElementChild.remove();

    // Empty states.
    let emptyText = '';
    if (view.loaded && list.length === 0) {
      if (view.total === 0 && !view.plant && !view.status && !view.verdict) emptyText = 'No runs yet. Start one in the Run panel; it appears here.';
      else if (view.runs.length === 0) emptyText = 'No runs match these filters.';
      else emptyText = `No run on this page has a name containing “${view.search.trim()}”.`;
    }
    empty.hidden = !emptyText;
    setText(empty, emptyText);
    table.classList.toggle('is-empty', list.length === 0);

    hist.toolbar.renderPager();
    hist.toolbar.updateOverlayBar();
  }

  function toggleSort(key) {
    if (view.sortKey === key) view.sortDir = view.sortDir === 'asc' ? 'desc' : 'asc';
    else {
      view.sortKey = key;
      view.sortDir = 'asc';
    }
    render();
  }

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
