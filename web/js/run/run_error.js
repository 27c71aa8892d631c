// The run panel's #run-error (role="alert"): a problem with a run, naming the field, with the
// input it names marked aria-invalid and focused. Fields of the design panel (controller.*,
// params.*) say so.
import { el } from '../dom.js';
import { inWords } from '../field_words.js';

// root: the panel (its invalid marks are cleared); inputFor(field): the run inputs a spec
// field names.
export function createRunError({ root, inputFor }) {
  const box = el('div', { id: 'run-error', class: 'error', role: 'alert' });

  function clear() {
    box.textContent = '';
    for (const e of root.querySelectorAll('[aria-invalid="true"]')) e.removeAttribute('aria-invalid');
  }

  // e: an Error with an optional field, `controller` (from the design panel's controller)
  // or `params` (from its parameters).
  function show(e, prefix = '') {
    const f = e && e.field ? e.field : '';
    // In the student's words (field_words.js), led by the field's when it names none.
    let msg = inWords(e && e.message ? e.message : String(e), f);
    if (e && e.controller) msg = `Controller (design panel) — ${msg}`;
    if (e && e.params) msg = `Plant parameters (design panel) — ${msg}`;
    box.textContent = prefix ? `${prefix}${msg}` : msg;
    const inputs = inputFor(f);
    inputs.forEach((i) => i.setAttribute('aria-invalid', 'true'));
    box.dataset.field = f;
    box.title = f ? `API field: ${f}` : '';
    if (inputs[0]) inputs[0].focus();
  }

  return {
    el: box,
    clear,
    show,
    // A message of its own (no field).
    text: (msg) => { box.textContent = msg; },
    // A message written for the student, the inputs of `f` marked (focus stays where it is).
    say(msg, f = '') {
      box.textContent = msg;
      box.dataset.field = f;
      inputFor(f).forEach((i) => i.setAttribute('aria-invalid', 'true'));
    },
  };
}
