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
  root.append(picker.section, params.section, summary.section, controllerSection, view.section);
  // Identified parameters (the identification panel's "Use these parameters"): into the
  // table when they are for the plant shown; the panel is opened so the student sees them.
  bus.on('apply-params', guard(report, ({ plant, params: values }) => {
    if (!state.plant || plant !== state.plant.id) return;
    params.apply(values);
    params.section.open = true;
  }));
  state.controllerSpec = controllerSpec;
  state.paramsReady = () => params.ready(settle);
  if (!state.plants.length) {
    picker.showError('The server lists no plants.');
    return;
  }
  const first = state.plants.find((p) => p.default === true) || state.plants[0];
  await picker.load(first.id);
}
