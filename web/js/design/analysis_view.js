// The design panel's Analysis section (issue 13, "Before running" and "Analysis"): after a
// Design, the same request is posted again with an "analysis" block (docs/cli.md, "fulcrum
// design", "analysis"): the Run panel's start state x0 and saturation (state.runStart()), or
// the plant's defaults. It shows
//   #analysis-preview  the linear closed loop from x0: the balanced signal with the band and
//                      t_b, u with the saturation lines, and #analysis-peak in words
//                      ("the linear loop needs 264 V; the rig clips at 6 V"); the step on the
//                      first state's reference (#analysis-step)
//   #analysis-margins  gain and phase margins with their crossovers, #bode-mag / #bode-phase
//   #analysis-locus    eig(A - k B K) for k in [0, k_max], the k = 1 poles marked, #locus-k
//                      (a slider) with the poles at that k
//   #analysis-damping  damping ratio, natural frequency and time constant per closed-loop pole
// A collapsible section in the design column's scroll area (after the pinned Result), closed
// until opened, so the page layout stays as it is.
import { api, ApiError } from '../api.js';
import { state, bus, fmt } from '../state.js';
import { el as h } from '../dom.js';
import { formatPole, poleFull } from '../splane.js';
import { panelSection } from './fields.js';
import { drawChart } from './analysis_plot.js';

const svg = (id, label) => {
  const s = document.createElementNS('http://www.w3.org/2000/svg', 'svg');
  s.id = id;
  s.setAttribute('aria-label', label);
  return s;
};
const num = (v, digits = 4) => (typeof v === 'number' && Number.isFinite(v) ? fmt(v, digits) : '—');
const value = (tag, attrs, v, text) => h(tag, { ...attrs, dataset: { ...(attrs.dataset || {}), value: v === null || v === undefined ? '' : String(v) } }, text);

// The sentence about the input the linear loop needs against the rig's limit.
export function peakSentence(p) {
  if (typeof p.peak_abs_u_v !== 'number')
    return `The linear loop's input grows past any number (the closed loop is unstable)${typeof p.saturation_v === 'number' ? `; the rig clips at ${fmt(p.saturation_v, 3)} V` : ''}.`;
  const peak = `${fmt(p.peak_abs_u_v, 3)} V`;
  if (typeof p.saturation_v !== 'number') return `The linear loop needs ${peak} at most (t = ${fmt(p.peak_u_time_s, 3)} s); no saturation is set.`;
  const sat = `${fmt(p.saturation_v, 3)} V`;
  return p.exceeds_saturation
    ? `The linear loop needs ${peak}; the rig clips at ${sat}.`
    : `The linear loop needs at most ${peak}, within the rig's ${sat}.`;
}

export function marginsSentence(m) {
  const gm = typeof m.gain_margin_db === 'number'
    ? `Gain margin ${fmt(m.gain_margin_db, 4)} dB at ${fmt(m.phase_crossover_rad_s, 4)} rad/s${m.gain_margin < 1 ? ` (an open-loop unstable plant: the gain may not fall below ${fmt(m.gain_margin, 3)} times the design's)` : ` (the gain may grow ${fmt(m.gain_margin, 3)} times)`}`
    : `Gain margin infinite (${m.gain_margin_reason || 'no phase crossover'})`;
  const pm = typeof m.phase_margin_deg === 'number'
    ? `phase margin ${fmt(m.phase_margin_deg, 4)}° at ${fmt(m.gain_crossover_rad_s, 4)} rad/s`
    : `phase margin infinite (${m.phase_margin_reason || 'no gain crossover'})`;
  return `${gm}; ${pm}.`;
}

export function createAnalysisView() {
  const status = h('p', { class: 'hint', id: 'analysis-status', role: 'status', text: 'Press Design: the analysis of the designed loop appears here.' });
  const refresh = h('button', { type: 'button', id: 'analysis-refresh', disabled: true, text: 'Update from the Run panel’s x0' });
  const error = h('p', { class: 'error', id: 'analysis-error', role: 'alert' });

  const peak = h('p', { id: 'analysis-peak', class: 'analysis-sentence' });
  const figures = h('ul', { id: 'analysis-figures', class: 'analysis-figures' });
  const previewY = svg('analysis-preview-plot', 'Linear closed-loop preview: the balanced signal');
  const previewU = svg('analysis-preview-u', 'Linear closed-loop preview: the input u with the saturation');
  const stepText = h('p', { id: 'analysis-step', class: 'analysis-sentence' });
  const stepPlot = svg('analysis-step-plot', 'Step on the reference of the first state');
  const preview = h('div', { id: 'analysis-preview' },
    h('h4', { text: 'Linear closed-loop preview' }), peak, figures, previewY, previewU,
    h('h4', { text: 'Step on a reference' }), stepText, stepPlot);

  const marginsText = h('p', { id: 'analysis-margins-text', class: 'analysis-sentence' });
  const bodeMag = svg('bode-mag', 'Bode magnitude of the loop transfer at the plant input');
  const bodePhase = svg('bode-phase', 'Bode phase of the loop transfer at the plant input');
  const margins = h('div', { id: 'analysis-margins' },
    h('h4', { text: 'Loop at the plant input: Bode and margins' }), marginsText, bodeMag, bodePhase);

  const locusPlot = svg('locus-plot', 'Root locus of eig(A − k B K)');
  const kInput = h('input', { type: 'range', id: 'locus-k', min: '0', max: '0', step: '1', value: '0' });
  const kValue = h('output', { id: 'locus-k-value', for: 'locus-k' });
  const kPoles = h('ul', { id: 'locus-k-poles', class: 'pole-list' });
  const locusText = h('p', { id: 'analysis-locus-text', class: 'analysis-sentence' });
  const locus = h('div', { id: 'analysis-locus' },
    h('h4', { text: 'Root locus in a gain scale k (u = −k K x)' }), locusText, locusPlot,
    h('div', { class: 'row' }, h('label', { for: 'locus-k', text: 'Gain scale k' }), kInput, kValue), kPoles);

  const dampTable = h('table', { id: 'analysis-damping', class: 'matrix damping-table' });
  const damping = h('div', { class: 'analysis-damping' }, h('h4', { text: 'Closed-loop poles: damping and natural frequency' }), dampTable);

  const body = h('div', { id: 'analysis-body', hidden: true }, preview, margins, locus, damping);
  const section = panelSection('Analysis', 'dp-analysis', h('div', { class: 'row' }, status, refresh), error, body);
  section.open = false;

  let last = null;     // {request, analysis}
  let seq = 0;

  function startFromRunPanel() {
    try {
      return typeof state.runStart === 'function' ? state.runStart() : null;
    } catch (e) {
      return { invalid: e && e.message ? e.message : String(e) };
    }
  }

  async function analyse(request) {
    const mine = ++seq;
    const start = startFromRunPanel();
    const a = {};
    let note = '';
    if (start && !start.invalid) {
      if (Array.isArray(start.x0)) a.x0 = start.x0;
      if (start.saturation_v !== undefined) a.saturation_v = start.saturation_v;
    } else if (start && start.invalid) {
      note = ` The Run panel's start is not valid (${start.invalid}): previewing from the plant's default start.`;
    }
    status.textContent = 'Analysing the designed loop…';
    error.textContent = '';
    let response;
    try {
      response = await api.design({ ...request, analysis: a });
    } catch (e) {
      if (mine !== seq) return;
      status.textContent = '';
      error.textContent = e instanceof ApiError ? `Analysis: ${e.message}` : `Analysis failed: ${e.message || e}`;
      body.hidden = true;
      return;
    }
    if (mine !== seq) return;
    last = { request, analysis: response.analysis, K: response.K };
    render(response.analysis, request);
    status.textContent = `Analysis of the design (${response.analysis.domain}${response.analysis.domain === 'discrete' ? `, Ts = ${response.analysis.Ts} s` : ''}).${note}`;
    refresh.disabled = false;
  }

  function render(an, request) {
    body.hidden = false;
    const plant = state.plant;
    const units = (name) => {
      const i = plant && plant.states ? plant.states.indexOf(name) : -1;
      return i >= 0 && plant.units ? plant.units[i] : '';
    };
    // Preview.
    const p = an.preview;
    if (p) {
      peak.replaceChildren(peakSentence(p));
      peak.dataset.peakV = String(p.peak_abs_u_v);
      peak.dataset.saturationV = p.saturation_v === null ? '' : String(p.saturation_v);
      peak.dataset.exceeds = String(p.exceeds_saturation);
      const y = p.x[p.balanced_state];
      figures.replaceChildren(
        value('li', { id: 'analysis-tb' }, p.balance_time_s,
          p.balance_time_s === null ? `t_b: none (${p.balance_time_reason})` : `t_b = ${fmt(p.balance_time_s, 4)} s (${p.balanced_state} first within ±${p.band})`),
        value('li', { id: 'analysis-overshoot' }, p.overshoot_percent,
          p.overshoot_percent === null ? `overshoot: — (${p.overshoot_reason})` : `overshoot of ${p.balanced_state}: ${fmt(p.overshoot_percent, 3)} % of its start`),
        value('li', { id: 'analysis-x0' }, JSON.stringify(p.x0), `from x0 = [${p.x0.map((v) => fmt(v, 4)).join(', ')}]`));
      const sat = typeof p.saturation_v === 'number' ? p.saturation_v : null;
      drawChart(previewY, {
        title: `${p.balanced_state} (linear loop)`, xLabel: 't (s)', yLabel: `${p.balanced_state} ${units(p.balanced_state)}`,
        series: [{ x: p.t, y, cls: 'y', label: p.balanced_state }],
        hLines: [{ y: p.band, cls: 'band', label: `+${p.band}` }, { y: -p.band, cls: 'band', label: `−${p.band}` }],
        vLines: p.balance_time_s === null ? [] : [{ x: p.balance_time_s, cls: 'tb', label: `t_b = ${p.balance_time_s} s` }],
      });
      previewY.dataset.tb = p.balance_time_s === null ? '' : String(p.balance_time_s);
      drawChart(previewU, {
        title: 'u (V), linear loop', xLabel: 't (s)', yLabel: 'u (V)',
        series: p.u.map((u, i) => ({ x: p.t, y: u, cls: `u u${i}`, label: p.u.length > 1 ? `u${i}` : 'u' })),
        hLines: sat === null ? [] : [{ y: sat, cls: 'sat', label: `+${sat} V` }, { y: -sat, cls: 'sat', label: `−${sat} V` }],
      });
      previewU.dataset.peakV = String(p.peak_abs_u_v);
    } else {
      peak.textContent = an.preview_reason || 'No preview.';
      figures.replaceChildren();
      previewY.replaceChildren();
      previewU.replaceChildren();
    }
    const s = an.step;
    if (s) {
      const u = units(s.state);
      stepText.replaceChildren(`A step of ${fmt(s.size, 3)}${u ? ` ${u}` : ''} on the ${s.state} reference: ${s.state} goes to ${num(s.steady_state)}${u ? ` ${u}` : ''}`
        + `, overshoot ${s.overshoot_percent === null ? '—' : `${fmt(s.overshoot_percent, 3)} %`}`
        + `, settles (2 %) ${s.settling_time_s === null ? 'not within the preview' : `in ${fmt(s.settling_time_s, 3)} s`}`
        + `; peak input ${fmt(s.peak_abs_u_v, 3)} V${typeof s.saturation_v === 'number' ? (s.exceeds_saturation ? ` (the rig clips at ${fmt(s.saturation_v, 3)} V)` : ` (within ${fmt(s.saturation_v, 3)} V)`) : ''}.`);
      stepText.dataset.peakV = String(s.peak_abs_u_v);
      drawChart(stepPlot, {
        title: `${s.state} after a step on its reference`, xLabel: 't (s)', yLabel: `${s.state} ${u}`,
        series: [{ x: s.t, y: s.x[s.state], cls: 'y', label: s.state }],
        hLines: [{ y: s.steady_state, cls: 'band', label: `steady state ${s.steady_state}` }],
      });
    } else {
      stepText.textContent = '';
      stepPlot.replaceChildren();
    }
    // Margins and Bode.
    const m = an.margins;
    if (m) {
      marginsText.replaceChildren(marginsSentence(m));
      Object.assign(marginsText.dataset, {
        gmDb: m.gain_margin_db === null ? 'inf' : String(m.gain_margin_db),
        wpc: m.phase_crossover_rad_s === null ? '' : String(m.phase_crossover_rad_s),
        pmDeg: m.phase_margin_deg === null ? 'inf' : String(m.phase_margin_deg),
        wgc: m.gain_crossover_rad_s === null ? '' : String(m.gain_crossover_rad_s),
      });
      const b = an.bode;
      const marks = [];
      if (m.gain_crossover_rad_s !== null) marks.push({ x: m.gain_crossover_rad_s, cls: 'wgc', label: `gain crossover ${m.gain_crossover_rad_s} rad/s` });
      if (m.phase_crossover_rad_s !== null) marks.push({ x: m.phase_crossover_rad_s, cls: 'wpc', label: `phase crossover ${m.phase_crossover_rad_s} rad/s` });
      drawChart(bodeMag, {
        title: '|L| (dB)', xLabel: 'ω (rad/s)', yLabel: 'dB', logX: true,
        series: [{ x: b.w_rad_s, y: b.magnitude_db, cls: 'mag' }],
        hLines: [{ y: 0, cls: 'ref', label: '0 dB' }], vLines: marks,
      });
      // The phase shifted by whole turns so that its mean lies in (-360, 0] deg (the API's
      // starts in (-180, 180]): a phase crossover then sits on the -180 deg line.
      const finite = b.phase_deg.filter(Number.isFinite);
      const mean = finite.reduce((a, v) => a + v, 0) / Math.max(1, finite.length);
      const turn = mean > 0 ? -360 * Math.ceil(mean / 360) : mean <= -360 ? 360 * Math.floor(-mean / 360) : 0;
      bodePhase.dataset.shiftDeg = String(turn);
      drawChart(bodePhase, {
        title: `∠L (deg)${turn ? `, shifted by ${turn}°` : ''}`, xLabel: 'ω (rad/s)', yLabel: 'deg', logX: true,
        series: [{ x: b.w_rad_s, y: b.phase_deg.map((v) => (v === null ? null : v + turn)), cls: 'phase' }],
        hLines: [{ y: -180, cls: 'ref', label: '−180°' }],
        vLines: marks,
      });
    } else {
      marginsText.textContent = an.margins_reason || '';
      bodeMag.replaceChildren();
      bodePhase.replaceChildren();
    }
    // Root locus.
    const rl = an.root_locus;
    kInput.max = String(rl.k.length - 1);
    kInput.value = String(rl.design_index);
    const bc = rl.boundary_crossings;
    // On the boundary a pole's real part (s) is zero to rounding: shown as 0.
    const onAxis = (p) => (rl.plane === 's' && Math.abs(p[0]) < 1e-9 * Math.max(1, Math.abs(p[1])) ? [0, p[1]] : p);
    locusText.replaceChildren(bc.length
      ? `The loop changes stability at k = ${bc.map((c) => fmt(c.k, 4)).join(', ')} (pole ${bc.map((c) => formatPole(onAxis(c.pole), 4)).join(', ')}).`
      : `The loop keeps its stability for every k in (0, ${rl.k_max}].`);
    locusText.dataset.crossings = JSON.stringify(bc.map((c) => c.k));
    drawLocus(rl);
    // Damping.
    dampTable.replaceChildren(
      h('caption', { text: 'Each closed-loop pole (k = 1): ζ = −Re s / |s|, ωn = |s|, τ = −1 / Re s' + (an.domain === 'discrete' ? '; s = ln(z) / Ts' : '') }),
      h('thead', {}, h('tr', {}, ['pole', 'ζ', 'ωn (rad/s)', 'τ (s)'].map((t) => h('th', { scope: 'col', text: t })))),
      h('tbody', {}, an.damping.map((d) => h('tr', { dataset: { re: String(d.pole[0]), im: String(d.pole[1]) } },
        h('th', { scope: 'row', title: poleFull(d.pole), text: formatPole(d.pole, 4) }),
        value('td', { dataset: { col: 'zeta' } }, d.damping_ratio, num(d.damping_ratio, 4)),
        value('td', { dataset: { col: 'wn' } }, d.natural_frequency_rad_s, num(d.natural_frequency_rad_s, 4)),
        value('td', { dataset: { col: 'tau' } }, d.time_constant_s, d.time_constant_s === null ? '∞' : num(d.time_constant_s, 4))))));
  }

  function drawLocus(rl) {
    const discrete = rl.plane === 'z';
    const series = rl.branches.map((br, i) => ({ x: br.map((p) => p[0]), y: br.map((p) => p[1]), cls: `branch b${i}`, label: `branch ${i + 1}` }));
    const i = Number(kInput.value);
    const k = rl.k[i];
    const points = [
      ...rl.branches.map((br) => ({ x: br[0][0], y: br[0][1], cls: 'locus-open', r: 2.5, label: `k = 0: ${formatPole(br[0])}` })),
      ...rl.design_poles.map((p) => ({ x: p[0], y: p[1], cls: 'locus-design', r: 4, label: `k = 1 (the design): ${formatPole(p)}`, data: { re: p[0], im: p[1] } })),
      ...rl.branches.map((br) => ({ x: br[i][0], y: br[i][1], cls: 'locus-current', r: 3, label: `k = ${k}: ${formatPole(br[i])}`, data: { re: br[i][0], im: br[i][1] } })),
    ];
    // The view: the open-loop and the design's poles with room about them (a branch that runs
    // far off with k is clipped; the list below the slider gives its poles).
    const near = [...rl.branches.map((br) => br[0]), ...rl.design_poles];
    const reach = Math.max(discrete ? 1.1 : 1, ...near.map((p) => 1.6 * Math.hypot(p[0], p[1])));
    const xRange = [Math.max(-reach, Math.min(...near.map((p) => p[0])) - 0.2 * reach), Math.min(reach, Math.max(0, ...near.map((p) => p[0])) + 0.2 * reach)];
    drawChart(locusPlot, {
      title: `${discrete ? 'z-plane' : 's-plane'}: ○ k = 1 (the design), ● k shown`, xLabel: 'Re', yLabel: 'Im', equalAspect: true, circle: discrete,
      series, points, vLines: discrete ? [] : [{ x: 0, cls: 'ref', label: 'imaginary axis' }],
      xRange, yRange: [-reach / 2, reach / 2],
    });
    kValue.textContent = `k = ${fmt(k, 4)}${i === rl.design_index ? ' (the design)' : ''}`;
    kValue.dataset.value = String(k);
    kInput.setAttribute('aria-valuetext', kValue.textContent);
    kPoles.replaceChildren(...rl.branches.map((br) => h('li', { dataset: { re: String(br[i][0]), im: String(br[i][1]) }, title: poleFull(br[i]), text: formatPole(br[i], 4) })));
  }

  kInput.addEventListener('input', () => { if (last) drawLocus(last.analysis.root_locus); });
  refresh.addEventListener('click', () => { if (last) analyse(last.request); });

  bus.on('design-changed', ({ request, response }) => {
    if (response.method === 'K' || response.computed_in_browser) {
      seq++;
      last = null;
      body.hidden = true;
      refresh.disabled = true;
      status.textContent = 'A K entered directly is not analysed here: design it with LQR or poles (or post it with "analysis" to the API).';
      return;
    }
    if (response.input_delay_samples) {
      seq++;
      body.hidden = true;
      refresh.disabled = true;
      status.textContent = 'The analysis is of the loop without input delay: this design has one.';
      return;
    }
    analyse(request);
  });
  bus.on('design-cleared', () => {
    seq++;
    if (last) status.textContent = 'The design changed: the analysis below is of an earlier design. Press Design.';
  });

  return { section, current: () => last };
}
