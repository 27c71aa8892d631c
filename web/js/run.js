// The run panel (right column, top), assembled from web/js/run/: the settings form
// (settings.js, x0_presets.js; the rig choice and #rig-box: rig_choice.js, rig_status.js),
// Run / Stop (controls.js), the status line (progress.js), #run-error (run_error.js), the
// run started here (live_run.js), one run shown (viewer.js) or several overlaid
// (overlay.js), their streams (stream.js) and columns (layout.js); the plots (plots.js) and
// the metrics (metrics.js).
//
// The parts share one object, `p` below, each reading the others from it when it needs
// them. The panel talks to the other panels only through state.js's bus (events listed there).
import { state, bus } from './state.js';
import { RunPlots } from './plots.js';
import { renderEmpty } from './metrics.js';
import { el } from './dom.js';
import { createSettings } from './run/settings.js';
import { createControls } from './run/controls.js';
import { createProgress } from './run/progress.js';
import { createRunError } from './run/run_error.js';
import { createSessions } from './run/stream.js';
import { createLiveRun } from './run/live_run.js';
import { createViewer } from './run/viewer.js';
import { initOverlay } from './run/overlay.js';
import { chosenPlant } from './run/layout.js';

export function initRun(section) {
  const p = { section };
  p.progress = createProgress();
  p.controls = createControls(p);
  p.settings = createSettings({ actions: el('div', { class: 'run-actions' }, ...p.controls.els, ...p.progress.els) });
  p.error = createRunError({ root: section, inputFor: p.settings.inputFor });
  p.sessions = createSessions({ onOpen: () => p.live.sync() });  // the live run, if not shown now, is followed by polling
  p.live = createLiveRun(p);
  p.viewer = createViewer(p);
  const overlay = initOverlay(p);
  p.hideLegend = overlay.hide;

  const plotsEl = el('div', { id: 'plots', class: 'plots' });
  p.metricsEl = el('section', { id: 'metrics-panel', class: 'metrics-panel', 'aria-label': 'Run metrics' });
  section.classList.add('run-panel');
  section.append(p.settings.form, p.live.bar, p.error.el, overlay.legend, plotsEl,
    el('p', { class: 'hint plots-hint', text: 'Drag across a plot to zoom in time, double-click to reset.' }),
    p.metricsEl);

  p.plots = new RunPlots(plotsEl);
  p.plots.clear('Run a controller, or open a run from the history, to see its signals here.');
  renderEmpty(p.metricsEl, 'The metrics of a run appear here when it ends.');

  p.settings.form.addEventListener('submit', (ev) => p.controls.submit(ev));
  bus.on('plant-changed', () => p.settings.build(chosenPlant()));
  p.settings.build(chosenPlant());
  // "Load this run's settings" (the history): the run settings of a stored spec, once the
  // design panel has switched to its plant (the x0 inputs are that plant's).
  state.loadRunSettings = (spec) => {
    p.settings.build(chosenPlant());
    return p.settings.load(spec);
  };
  // The design panel's Analysis previews from the start state and saturation set here.
  state.runStart = () => p.settings.start(chosenPlant());
  // The rig box reads the rig's state again when a run starts or ends.
  bus.on('run-started', () => p.settings.rig.poke());
  bus.on('run-finished', () => p.settings.rig.poke());
  p.settings.rig.load();
}
