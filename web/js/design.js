// The design panel (left column), assembled from web/js/design/: the plant picker and
// schematic, the parameters and the model they give, the controller editor (gain, estimator,
// catch range and swing-up), Design and its result. Each part owns its DOM and its state;
// this file builds them, passes each what it needs of the others, and sets the two hooks
// the Run panel calls through state.js:
//   state.controllerSpec()  the run spec's "controller" for what the editor holds now
//   state.paramsReady()     the parameter overrides a run may use (see state.js)
// Events (state.js's bus): plant-changed, design-changed, design-cleared; it takes
// apply-params (identified parameters into the table, for the plant shown).
import { state, bus } from './state.js';
import { el as h } from './dom.js';
import { FieldError, panelSection, setInvalid, guard } from './design/fields.js';
import { createPlantPicker } from './design/plant_picker.js';
import { createParameters } from './design/parameters.js';
import { createModelSummary } from './design/model_summary.js';
import { createControllerEditor } from './design/controller_editor.js';
import { createEstimatorEditor } from './design/estimator_editor.js';
import { createCatchSwingUp } from './design/catch_swing_up.js';
import { createDesignRequest } from './design/design_request.js';
import { createResultView } from './design/result_view.js';
import { createAnalysisView } from './design/analysis_view.js';
import { OP } from './design/model_summary.js';

// The controller fields a stored run's spec may have that the design panel (or, for
// excitation, the Run panel) has inputs for.
const LOADABLE = new Set(['method', 'Q_diag', 'Q', 'R', 'poles', 'K', 'Ts', 'estimator', 'catch_deg', 'swing_up', 'excitation', 'operating_point']);

export async function initDesign(root) {
  // The parts refer to each other through these, filled in below in dependency order.
  let request = null;
  let view = null;
  const report = (e) => (request ? request.reportUnexpected(e) : console.error(e));
  const edited = (reason) => request.edited(reason);

  const summary = createModelSummary();
  const picker = createPlantPicker({
    onSwitch: () => request.invalidate(),
    onCommit: commitPlant,
    setStatus: summary.setStatus,
    reportUnexpected: report,
  });
  const params = createParameters({
    plantId: picker.id,
    edited,
    summary,
    onModel: (detail) => {
      view.redrawPoles();
      bus.emit('plant-changed', { plant: detail });
    },
    reportUnexpected: report,
  });
  const gain = createControllerEditor({
    edited,
    redrawPoles: () => view && view.redrawPoles(),
    lastK: () => (request ? request.lastK() : null),
    report,
  });
  const estimator = createEstimatorEditor();
  const swing = createCatchSwingUp();
  const editorRoot = h('div', { id: 'controller-editor' }, gain.el, estimator.box, swing.box);

  // Waits for a pending plant load and model update, also ones started meanwhile.
  async function settle() {
    for (;;) {
      const pl = picker.pending();
      if (pl) await pl;
      await params.settleModel();
      if (pl === picker.pending() && !params.waiting()) return;
    }
  }

  // The inputs an API error's `field` names (the message helps when the field has no index).
  function inputsForField(field = '', message = '') {
    const f = field.replace(/^controller\./, '');
    const m = /^params\.(.+)$/.exec(f);
    if (m) return [params.input(m[1])].filter(Boolean);
    return gain.inputsFor(f, message) ?? estimator.inputsFor(f) ?? swing.inputsFor(f) ?? [];
  }

  request = createDesignRequest({ plantId: picker.id, settle, params, gain, inputsForField, editorRoot });
  view = createResultView({ current: request.current, isDiscrete: gain.isDiscrete });
  request.setView(view);

  // A plant detail is in (GET /api/plants/{id}): every part starts over for it.
  function commitPlant(detail) {
    state.plant = detail;
    state.params = {};
    params.reset(detail);
    summary.render(detail);
    gain.build(detail);
    estimator.build(detail);
    swing.build(detail);
    request.reset();
    bus.emit('plant-changed', { plant: detail });
  }

  // state.controllerSpec: the run spec's "controller" for what the editor holds now.
  function controllerSpec() {
    if (!state.plant || !gain.ready()) throw new Error('controller: no plant loaded yet');
    try {
      const c = gain.readGainSpec();
      const est = estimator.read();
      if (est) c.estimator = est;
      Object.assign(c, swing.read());
      return c;
    } catch (e) {
      if (!(e instanceof FieldError)) throw e;
      setInvalid(e.inputs, e.message);
      // The Run panel's dt is a run field, not a controller one.
      const run = e.field === 'dt_s';
      const err = new Error(run ? e.message : `controller.${e.message}`);
      err.field = run ? 'dt_s' : `controller.${e.field.replace(/ \(.*\)$/, '')}`;
      throw err;
    }
  }

  // state.loadDesign: a stored run's spec (its plant, params and controller) into the panel,
  // as if typed (the plant switched first); resolves to the fields it could not take.
  async function loadSpec(spec) {
    if (!state.plants.some((p) => p.id === spec.plant)) throw new Error(`this server has no plant "${spec.plant}"`);
    await settle();
    if (picker.id() !== spec.plant) await picker.load(spec.plant);
    await settle();
    if (picker.id() !== spec.plant) throw new Error(`the plant "${spec.plant}" could not be loaded`);
    const skipped = [];
    if (spec.parameter_set !== undefined) skipped.push(`parameter_set ${spec.parameter_set}`);
    skipped.push(...params.load(spec.params || {}).map((name) => `params.${name}`));
    const c = spec.controller || {};
    if (c.operating_point !== undefined && c.operating_point !== OP) skipped.push(`controller.operating_point ${c.operating_point} (the panel designs at ${OP})`);
    if (c.method === 'lqrd' && c.Ts !== undefined && c.Ts !== spec.dt_s)
      skipped.push(`controller.Ts ${c.Ts} s (the panel's discrete design is at the run's dt, ${spec.dt_s} s)`);
    for (const k of Object.keys(c)) if (!LOADABLE.has(k)) skipped.push(`controller.${k}`);
    skipped.push(...gain.load(c), ...estimator.load(c.estimator), ...swing.load(c));
    return skipped;
  }

  // Enter in any editor field (parameters included) designs.
  const onEnter = (e) => {
    if (e.key !== 'Enter' || e.isComposing) return;
    if (!(e.target instanceof HTMLInputElement)) return;
    e.preventDefault();
    return request.run();
  };
  editorRoot.addEventListener('keydown', guard(report, onEnter));
  params.body.addEventListener('keydown', guard(report, onEnter));
  request.button.addEventListener('click', guard(report, request.run));

  const controllerSection = panelSection('Controller', 'dp-controller', editorRoot, request.row, request.error);
  root.classList.add('design');
  // The Analysis after the pinned Result, in the column's scroll area (closed until opened).
  const analysis = createAnalysisView();
  root.append(picker.section, params.section, summary.section, controllerSection, view.section, analysis.section);
  // Identified parameters (the identification panel's "Use these parameters"): into the
  // table when they are for the plant shown; the panel is opened so the student sees them.
  bus.on('apply-params', guard(report, ({ plant, params: values }) => {
    if (!state.plant || plant !== state.plant.id) return;
    params.apply(values);
    params.section.open = true;
  }));
  state.controllerSpec = controllerSpec;
  state.loadDesign = loadSpec;
  state.paramsReady = () => params.ready(settle);
  if (!state.plants.length) {
    picker.showError('The server lists no plants.');
    return;
  }
  const first = state.plants.find((p) => p.default === true) || state.plants[0];
  await picker.load(first.id);
}
