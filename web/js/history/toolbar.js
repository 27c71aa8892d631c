// The run history's controls around the table: the filters (plant, status and verdict on
// the server, name here), Reload, the overlay bar (#overlay-button, the picked runs) and the
// pager. The plants are the server's (GET /api/plants, state.plants).
import { state, bus } from '../state.js';
import { el } from '../dom.js';
import { PAGE, POLL_MS, STATUSES, VERDICTS, LIVE, setText } from './format.js';

// hist: the panel (history.js): view, rows, load(), render().
export function createToolbar(hist) {
  const { view } = hist;
  const plants = state.plants || [];
  const plantSelect = el('select', { id: 'history-filter-plant' },
    el('option', { value: '', text: 'all' }),
    ...plants.map((p) => el('option', { value: p.id, text: p.id, title: p.name || null })));
  const statusSelect = el('select', { id: 'history-filter-status' },
    el('option', { value: '', text: 'all' }),
    ...STATUSES.map((s) => el('option', { value: s, text: s })));
  const verdictSelect = el('select', { id: 'history-filter-verdict' },
    el('option', { value: '', text: 'all' }),
    ...VERDICTS.map((v) => el('option', { value: v, text: v === 'none' ? 'none (not judged)' : v })));
  const searchInput = el('input', {
    id: 'history-search', type: 'search', placeholder: 'part of a name', autocomplete: 'off', spellcheck: 'false',
  });
  const reloadButton = el('button', { type: 'button', class: 'history-reload', text: 'Reload', title: 'load the list again' });
  const filters = el('div', { class: 'history-toolbar', role: 'search', 'aria-label': 'filter runs' },
    el('label', { class: 'field', for: 'history-filter-plant' }, el('span', { text: 'Plant' }), plantSelect),
    el('label', { class: 'field', for: 'history-filter-status' }, el('span', { text: 'Status' }), statusSelect),
    el('label', { class: 'field', for: 'history-filter-verdict' }, el('span', { text: 'Verdict' }), verdictSelect),
    el('label', { class: 'field history-search-field', for: 'history-search' }, el('span', { text: 'Name contains' }), searchInput),
    reloadButton);

  const overlayButton = el('button', { id: 'overlay-button', type: 'button', class: 'primary', disabled: true, text: 'Overlay' });
  const pickedInfo = el('span', { class: 'history-picked', 'aria-live': 'polite' });
  const clearPicks = el('button', { type: 'button', class: 'history-clear-picks', text: 'Clear picks', hidden: true });
  const overlayBar = el('div', { class: 'history-overlay-bar' }, overlayButton, pickedInfo, clearPicks);

  const prevButton = el('button', { type: 'button', class: 'history-prev', text: '‹ Prev', disabled: true, 'aria-label': 'Prev: previous page' });
  const nextButton = el('button', { type: 'button', class: 'history-next', text: 'Next ›', disabled: true, 'aria-label': 'next page' });
  const totalText = el('span', { class: 'history-total', id: 'history-total' });
  const pageText = el('span', { class: 'history-page hint' });
  const pager = el('div', { class: 'history-pager' }, totalText, pageText, el('span', { class: 'spacer' }), prevButton, nextButton);
  const statusLine = el('div', { class: 'history-status', role: 'status', 'aria-live': 'polite' });

  function updateOverlayBar() {
    const n = view.picked.size;
    overlayButton.disabled = n < 1;
    setText(overlayButton, n > 1 ? `Overlay ${n} runs` : n === 1 ? 'Overlay 1 run' : 'Overlay');
    setText(pickedInfo, n ? `picked: ${[...view.picked].sort((a, b) => a - b).join(', ')}` : 'Pick runs to draw them on the same axes.');
    pickedInfo.classList.toggle('hint', !n);
    clearPicks.hidden = n === 0;
    for (const row of hist.rows.values()) {
      row.pick.checked = view.picked.has(row.id);
      row.tr.classList.toggle('picked', row.pick.checked);
    }
  }

  // The pager and the status line for the loaded page.
  function renderPager() {
    const filtered = view.plant || view.status || view.verdict;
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
    hist.load();
  });
  statusSelect.addEventListener('change', () => {
    view.status = statusSelect.value;
    view.offset = 0;
    hist.load();
  });
  verdictSelect.addEventListener('change', () => {
    view.verdict = verdictSelect.value;
    view.offset = 0;
    hist.load();
  });
  searchInput.addEventListener('input', () => {
    view.search = searchInput.value;
    hist.render();
  });
  searchInput.addEventListener('keydown', (e) => {
    if (e.key === 'Escape' && searchInput.value) {
      e.preventDefault();
      searchInput.value = '';
      view.search = '';
      hist.render();
    }
  });
  reloadButton.addEventListener('click', () => hist.load());
  prevButton.addEventListener('click', () => {
    view.offset = Math.max(0, view.offset - PAGE);
    hist.load();
  });
  nextButton.addEventListener('click', () => {
    if (view.offset + PAGE < view.total) view.offset += PAGE;
    hist.load();
  });

  return {
    filters, overlayBar, pager, statusLine, searchInput,
    updateOverlayBar,
    renderPager,
    // A line of its own in the status ("Run 3 deleted.").
    say: (text) => setText(statusLine, text),
  };
}
