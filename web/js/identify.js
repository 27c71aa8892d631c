// The identification panel (right column, below the history; docs/api.md "Imported runs and
// identification"): import a measured run from CSV (identify/import_form.js), choose stored
// runs and the parameters to fit with their guesses and bounds (identify/job_form.js), start
// or cancel the fit, watch the cost fall and see the estimates, the fit and the overlay
// (identify/job_view.js); "Use these parameters" puts them into the design panel's table.
import { api, ApiError } from './api.js';
import { bus } from './state.js';
import { el as h } from './dom.js';
import { createImportForm } from './identify/import_form.js';
import { createJobForm, SpecError } from './identify/job_form.js';
import { createJobView } from './identify/job_view.js';

export function initIdentify(section) {
  const form = createJobForm();
  const view = createJobView();
  const importForm = createImportForm({ onImported: (id) => form.loadRuns(id).catch(report) });
  const start = h('button', { type: 'button', id: 'identify-button', class: 'primary', text: 'Identify' });
  const cancel = h('button', { type: 'button', id: 'identify-cancel', text: 'Cancel', disabled: true });
  const error = h('div', { id: 'identify-error', class: 'error', role: 'alert' });
  // The stored identifications, newest first: choosing one shows its result again.
  const past = h('select', { id: 'identify-history', 'aria-label': 'Earlier identifications' },
    h('option', { value: '', text: 'earlier identifications…' }));
  section.classList.add('identify-panel');
  section.append(importForm.box, form.box, h('div', { class: 'row' }, start, cancel, past), error, view.box);

  async function loadPast() {
    const r = await api.identifications();
    const keep = past.value;
    past.replaceChildren(h('option', { value: '', text: `earlier identifications (${r.total})…` }),
      ...r.identifications.map((j) => h('option', {
        value: String(j.id),
        text: `#${j.id} ${j.name || j.plant}: ${j.status}${j.summary && j.summary.parameters ? ` (${Object.keys(j.summary.parameters).join(', ') || 'validation'})` : ''}`,
      })));
    past.value = keep;
  }
  past.addEventListener('change', () => {
    if (!past.value || running !== null) return;
    view.reset(`identification ${past.value}…`);
    view.finish(Number(past.value)).catch(report);
  });

  let running = null;

  function report(e) {
    error.textContent = e && e.message ? e.message : String(e);
  }

  function showError(field, message, input) {
    error.textContent = field ? `${field}: ${message}` : message;
    if (input) {
      input.setAttribute('aria-invalid', 'true');
      input.focus();
    }
  }

  start.addEventListener('click', async () => {
    error.textContent = '';
    for (const x of section.querySelectorAll('[aria-invalid="true"]')) x.removeAttribute('aria-invalid');
    let spec;
    try {
      spec = form.spec();
    } catch (e) {
      if (!(e instanceof SpecError)) throw e;
      showError(e.field, e.message, e.input);
      return;
    }
    let job;
    try {
      job = await api.identify(spec);
    } catch (e) {
      if (!(e instanceof ApiError)) throw e;
      showError(e.field, e.message, form.inputFor(e.field));
      return;
    }
    running = job.id;
    start.disabled = true;
    cancel.disabled = false;
    try {
      await view.follow(job.id);
    } finally {
      running = null;
      start.disabled = false;
      cancel.disabled = true;
      loadPast().catch(report);
    }
  });

  cancel.addEventListener('click', async () => {
    if (running === null) return;
    cancel.disabled = true;
    try {
      await api.cancelIdentify(running);
    } catch (e) {
      if (!(e instanceof ApiError) || e.status !== 409) report(e);  // 409: it ended meanwhile
    }
  });

  // A plant-changed also comes with every parameter edit: the forms start over only for
  // another plant, so a half-filled fit survives a tweak in the design panel.
  let builtFor = null;
  bus.on('plant-changed', ({ plant }) => {
    if (!plant || plant.id === builtFor) return;
    builtFor = plant.id;
    importForm.build();
    form.buildParams();
    form.loadRuns().catch(report);
  });
  bus.on('runs-changed', () => form.loadRuns().catch(report));
  bus.on('run-finished', () => form.loadRuns().catch(report));
  view.reset('Choose runs and the parameters to estimate, then Identify.');
  loadPast().catch(report);
}
