// The design panel's Design button: POST /api/design for the editor's gain spec (or, for a
// K entered directly, eig(A − BK) in the browser), the answer shown by result_view.js, and
// what keeps it honest: every input the design depends on bumps a sequence, an answer for
// an older sequence is dropped, and the K shown is marked stale once the editor changes.
//
// Shares through state.js: state.design ({request, response} of the last good design, or
// null). Events: design-changed, design-cleared.
import { api, ApiError } from '../api.js';
import { state, bus } from '../state.js';
import { eigenvalues } from '../splane.js';
import { el as h } from '../dom.js';
import { FieldError, setInvalid, clearInvalid } from './fields.js';
import { OP, linearizationOf } from './model_summary.js';
import { inWords } from '../field_words.js';

// deps: plantId(), settle() (waits for a plant switch and the model update), params
// (parameters.js), gain (controller_editor.js), view (result_view.js, set later with
// setView), inputsForField(field, message), editorRoot (where invalid marks are cleared).
export function createDesignRequest({ plantId, settle, params, gain, inputsForField, editorRoot }) {
  const button = h('button', { type: 'button', id: 'design-button', class: 'primary', text: 'Design' });
  const status = h('span', { class: 'hint', id: 'design-status', 'aria-live': 'polite' });
  const error = h('div', { id: 'design-error', class: 'error', role: 'alert' });
  const row = h('div', { class: 'row design-row' }, button, status);

  let view = null;
  let lastResult = null;  // {request, response, discrete, Ts, fresh}
  let lastK = null;       // the latest designed K, for "use the last designed K"
  // Bumps on every input the design depends on (the method editor, the parameters, the
  // run's dt for a discrete design) and on every plant switch. A design answer that arrives
  // for an older sequence is dropped, not shown: the editor no longer holds what it was
  // computed for (the K shown, if any, has been marked stale by the edit already).
  let editSeq = 0;
  let running = 0;

  // The message in the student's words (field_words.js); the API's field stays in the title.
  function showError(message, inputs, field = '') {
    const text = inWords(message, field);
    error.textContent = text;
    error.title = field ? `API field: ${field}` : '';
    setInvalid(inputs, text);
    if (inputs.length && inputs[0]) error.dataset.field = inputs[0].dataset.q ?? inputs[0].id ?? '';
  }

  // An exception nothing expected (a bug, or an answer of an unexpected shape): shown in
  // #design-error rather than lost in an unhandled rejection; the console keeps the stack.
  function reportUnexpected(e) {
    console.error(e);
    error.textContent = `Unexpected error in the design panel: ${e && e.message ? e.message : String(e)}`;
    error.dataset.field = 'unexpected';
  }

  function clearErrors() {
    error.textContent = '';
    delete error.dataset.field;
    clearInvalid(editorRoot);
  }

  // The last result no longer matches the editor: say so once, and tell the other panels.
  function markStale(reason = 'The editor changed since this design: K is stale. Press Design to update it.') {
    if (!lastResult || !lastResult.fresh) return;
    lastResult.fresh = false;
    state.design = null;
    view.markStale(reason);
    bus.emit('design-cleared', {});
  }

  // A new plant: no result.
  function reset() {
    const had = !!(lastResult && lastResult.fresh);
    lastResult = null;
    state.design = null;
    clearErrors();
    view.clear();
    if (had) bus.emit('design-cleared', {});
  }

  // An input the design depends on changed: answers under way are outdated, the shown K stale.
  function edited(reason) {
    editSeq++;
    markStale(reason);
  }

  async function run() {
    if (!state.plant) return;
    clearErrors();
    running++;
    button.disabled = true;
    status.textContent = 'designing…';
    try {
      await design();
    } catch (e) {
      status.textContent = '';
      reportUnexpected(e);
    } finally {
      running--;
      if (running === 0) {
        button.disabled = false;
        if (status.textContent === 'designing…') status.textContent = '';
      }
    }
  }

  async function design() {
    // A plant switch in progress decides which plant (and editor) this is for.
    await settle();
    const seq = editSeq;
    // The inputs changed while this design was on its way: its answer, good or bad, is dropped.
    const outdated = () => {
      if (seq === editSeq) return false;
      status.textContent = 'The inputs changed while designing: press Design again.';
      return true;
    };
    const fail = (message, inputs = [], field = '') => {
      showError(message, inputs, field);
      status.textContent = '';
      if (lastResult && lastResult.fresh) markStale('The last design failed: the K shown is from an earlier design.');
      else if (state.design) {
        state.design = null;
        bus.emit('design-cleared', {});
      }
    };
    let spec, overrides;
    try {
      overrides = params.read();
      spec = gain.readGainSpec();
    } catch (e) {
      if (!(e instanceof FieldError)) throw e;
      if (e.field.startsWith('params.')) params.showError(e.message, e.inputs);
      fail(e.message, e.inputs, e.field);
      return;
    }
    // The model must be the one of these parameters (settle() ran any pending update).
    const modelError = params.error();
    if (modelError) {
      const name = /^params\.(.+)$/.exec(modelError.field)?.[1];
      fail(modelError.message, name ? [params.input(name)].filter(Boolean) : [], modelError.field);
      return;
    }
    const discrete = gain.isDiscrete();
    const id = plantId();
    let request, response;
    if (spec.K) {
      const lin = linearizationOf(state.plant);
      if (!lin) {
        fail(`no ${OP} linearization for this plant: cannot compute eig(A − BK)`);
        return;
      }
      const { A, B } = lin;
      const K = spec.K;
      const Acl = A.map((row, i) => row.map((a, j) => a - B[i].reduce((s, b, l) => s + b * K[l][j], 0)));
      request = { plant: id, params: overrides, operating_point: OP, K };
      response = {
        K, closed_loop_poles: eigenvalues(Acl), open_loop_poles: lin.open_loop_poles, controllable: lin.controllable,
        ctrb_rank: lin.ctrb_rank, n: A.length, m: B[0].length, Ts: 0, method: 'K', computed_in_browser: true,
      };
    } else {
      request = { plant: id, params: overrides, operating_point: OP, ...spec };
      try {
        response = await api.design(request);
      } catch (e) {
        if (!(e instanceof ApiError)) throw e;
        if (outdated()) return;
        const inputs = inputsForField(e.field, e.message);
        let msg = e.message;
        if (e.field === 'Ts') msg += ' (Ts is the Run panel’s dt)';
        if (e.field.startsWith('params.')) params.showError(e.message, inputs);
        fail(msg, inputs, e.field);
        return;
      }
    }
    if (outdated() || request.plant !== plantId()) return;
    // An answer without a gain is not a design (thrown: run() shows it in #design-error).
    if (!Array.isArray(response?.K) || !response.K.every(Array.isArray) || !Array.isArray(response.closed_loop_poles))
      throw new Error('the design answer has no K or closed_loop_poles');
    lastResult = { request, response, discrete, Ts: discrete ? spec.Ts : 0, fresh: true };
    lastK = response.K;
    state.design = { request, response };
    view.show();
    status.textContent = `designed ${new Date().toLocaleTimeString()}`;
    gain.enableCopy();
    bus.emit('design-changed', { request, response });
  }

  return {
    button,
    row,
    error,
    setView: (v) => { view = v; },
    run,
    edited,
    // A plant switch started: answers under way are outdated (nothing is marked stale yet).
    invalidate: () => { editSeq++; },
    reset,
    reportUnexpected,
    current: () => lastResult,
    lastK: () => lastK,
  };
}
