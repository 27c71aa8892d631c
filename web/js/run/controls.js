// The run panel's Run and Stop. Run checks the design panel's parameters
// (state.paramsReady()) and the settings, POSTs /api/runs and shows the new run live; Stop
// stops the run started here while it goes, whatever the plots show, else a running run
// the plots show. Run waits while a run started here goes.
import { api } from '../api.js';
import { state, bus } from '../state.js';
import { el } from '../dom.js';
import { FieldError } from './settings.js';
import { chosenPlant } from './layout.js';

// The design panel's parameter overrides, checked (state.paramsReady, when it has one).
async function readyParams() {
  if (typeof state.paramsReady !== 'function') return { ok: true, params: state.params || {} };
  return state.paramsReady();
}

// p: the run panel (run.js).
export function createControls(p) {
  const runButton = el('button', { type: 'submit', id: 'run-button', class: 'primary' }, 'Run');
  const stopButton = el('button', { type: 'button', id: 'stop-button', class: 'danger', disabled: true }, 'Stop');
  let starting = false;  // Run was pressed: parameters checked, the POST under way

  // What Stop stops.
  const stopTarget = () => p.live.get() || p.viewer.shownLiveEntry();

  function update() {
    const target = stopTarget();
    stopButton.disabled = !target || target.stopping;
    stopButton.title = target ? `Stop run ${target.id}` : '';
    runButton.disabled = starting || Boolean(target);
    runButton.title = target ? `Run ${target.id} is in progress: stop it first` : '';
  }

  async function run() {
    if (runButton.disabled || starting || p.live.active()) return;
    p.error.clear();
    starting = true;  // Run stays disabled while the parameters are checked
    update();
    let spec;
    try {
      const r = await readyParams();
      if (!r || !r.ok) {
        const err = new FieldError((r && r.field) || 'params', (r && r.message) || 'not valid');
        err.params = true;
        throw err;
      }
      spec = p.settings.spec(chosenPlant(), r.params || {});
    } catch (e) {
      starting = false;
      update();
      p.error.show(e);
      return;
    }
    p.progress.setStatus('starting');
    let res;
    try {
      res = await api.startRun(spec);
    } catch (e) {
      starting = false;
      p.progress.setStatus('error');
      // The rig is in use or latched in fault: what to do, in the student's words.
      if (e && e.status === 409 && e.field === 'rig.port') p.error.say(await p.settings.rig.refusal(e), e.field);
      else p.error.show(e);
      update();
      return;
    }
    starting = false;
    const plant = chosenPlant();
    p.live.start({ id: res.id, plant, spec });
    bus.emit('run-started', { id: res.id, realtime: res.realtime !== undefined ? res.realtime : spec.realtime });
    p.viewer.showOwn(res.id, plant, spec, res.status || 'running');
  }

  async function stop() {
    const target = stopTarget();
    if (!target || target.stopping) return;
    const id = target.id;
    const shown = p.viewer.shownLiveEntry();
    const isShown = () => Boolean(shown && shown === p.viewer.shownLiveEntry() && shown.id === id);
    target.stopping = true;
    if (shown && shown.id === id) shown.stopping = true;
    p.live.sync();
    if (isShown()) p.progress.setStatus('stopping');
    try {
      await api.stopRun(id);
    } catch (e) {
      target.stopping = false;
      if (shown && shown.id === id) shown.stopping = false;
      p.error.show(e, `Stop run ${id}: `);
      if (isShown()) p.progress.setStatus('running');
      p.live.sync();
    }
    // "done" (status stopped) follows on the stream, or the poll of the live run finds it.
  }

  stopButton.addEventListener('click', stop);

  return {
    els: [runButton, stopButton],
    update,
    // The settings form's submit (Run, or Enter in a field).
    submit(ev) {
      ev.preventDefault();
      return run();
    },
  };
}
