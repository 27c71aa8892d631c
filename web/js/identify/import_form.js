// Import a measured run from CSV (POST /api/runs/import): the file is read here, its header
// offered as the columns to map (time, each measured state of the chosen plant, the input),
// each with its unit; the server reads and stores the rows (a bad cell: its line and column
// in #import-error). The stored run then appears in the history and in the fit's run lists.
import { api, ApiError } from '../api.js';
import { state, bus } from '../state.js';
import { el as h } from '../dom.js';
import { csvHeader, guessColumn, UNITS } from './csv_header.js';

const NONE = '';

function select(id, options, value, label) {
  const s = h('select', { id, 'aria-label': label });
  for (const [v, text] of options) s.append(h('option', { value: v, text }));
  s.value = value;
  return s;
}

export function createImportForm({ onImported }) {
  const file = h('input', { type: 'file', id: 'import-file', accept: '.csv,.txt,text/csv' });
  const name = h('input', { type: 'text', id: 'import-name', placeholder: 'run name', maxlength: 200 });
  const mapping = h('div', { id: 'import-mapping', class: 'import-mapping' });
  const button = h('button', { type: 'button', id: 'import-button', text: 'Import', disabled: true });
  const status = h('span', { id: 'import-status', class: 'hint', role: 'status', 'aria-live': 'polite' });
  const error = h('div', { id: 'import-error', class: 'error', role: 'alert' });
  const box = h('details', { id: 'import-box', class: 'id-section dp-section' },
    h('summary', {}, h('h3', { text: 'Import a measured run (CSV)' })),
    h('p', { class: 'hint', text: 'A header row, then one row per sample. Map the columns to the plant\'s measured states and give their units; the run is stored in SI units.' }),
    h('div', { class: 'row' }, h('label', { for: 'import-file', text: 'File' }), file),
    mapping,
    h('div', { class: 'row' }, h('label', { for: 'import-name', text: 'Name' }), name, button, status),
    error);

  let text = '';
  let fileName = '';
  let selects = [];  // [{key, column: select, unit: select | null, role}]

  function unitSelect(id, si, label) {
    return select(id, (UNITS[si] || [si]).map((u) => [u, u]), si, label);
  }

  // The mapping rows for the chosen plant and the file's header.
  function build() {
    mapping.replaceChildren();
    selects = [];
    const plant = state.plant;
    if (!plant || !text) {
      button.disabled = true;
      return;
    }
    const names = csvHeader(text);
    const columnOptions = (optional) => [...(optional ? [[NONE, '— none —']] : []), ...names.map((n) => [n, n])];
    const row = (key, label, guess, si, optional) => {
      const col = select(`import-col-${key}`, columnOptions(optional), guess, `${label}: column`);
      const unit = si ? unitSelect(`import-unit-${key}`, si, `${label}: unit`) : null;
      selects.push({ key, column: col, unit });
      mapping.append(h('div', { class: 'row', dataset: { map: key } },
        h('label', { for: col.id, text: label }), col, unit || ''));
    };
    row('t', 'time', guessColumn(names, 't', ['time', 'time_s'], 's') || names[0] || '', 's', false);
    for (const s of plant.measured || []) {
      const i = plant.states.indexOf(s);
      row(s, s, guessColumn(names, s, [], plant.units[i]), plant.units[i], true);
    }
    row('input', 'input u', guessColumn(names, 'u', ['volts', 'voltage', 'input'], 'V'), 'V', true);
    button.disabled = false;
  }

  function body() {
    const columns = { outputs: {} };
    const units = {};
    for (const { key, column, unit } of selects) {
      if (column.value === NONE) continue;
      if (key === 't') columns.t = column.value;
      else if (key === 'input') columns.input = column.value;
      else columns.outputs[key] = column.value;
      if (unit && unit.selectedIndex > 0) units[column.value] = unit.value;
    }
    return { plant: state.plant.id, name: name.value.trim() || fileName, file: fileName, csv: text, columns, units };
  }

  file.addEventListener('change', async () => {
    error.textContent = '';
    status.textContent = '';
    const f = file.files && file.files[0];
    if (!f) return;
    fileName = f.name;
    text = await f.text();
    if (!name.value.trim()) name.value = f.name.replace(/\.[^.]*$/, '');
    build();
    status.textContent = `${csvHeader(text).length} columns in ${f.name}`;
  });

  button.addEventListener('click', async () => {
    error.textContent = '';
    status.textContent = 'importing…';
    button.disabled = true;
    try {
      const r = await api.importRun(body());
      status.textContent = `imported as run ${r.id} (${r.samples} samples)`;
      bus.emit('runs-changed', {});
      onImported(r.id);
    } catch (e) {
      status.textContent = '';
      if (!(e instanceof ApiError)) throw e;
      error.textContent = e.field ? `${e.field}: ${e.message}` : e.message;
    } finally {
      button.disabled = false;
    }
  });

  return { box, build };
}
