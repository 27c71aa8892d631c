// The help panel (#help-panel, a <dialog>): what the run metrics are (t_b, I_p, max |y| after
// t_b, the mean / RMS-4 / RMS-6 spreads) with the formulas the server computes them by
// (core/metrics/metrics.hpp, shared/REFERENCE.md "Metric definitions"), and what each rig's
// checks mean, built from GET /api/plants (state.plants: each plant's `checks` and
// `balanced_signal`; no plant is named here). helpButton(key, label) is the small "?"
// button a metric shows beside its label; openHelp(key) opens the panel at that entry,
// focused; Escape or Close goes back to the button. The header's #help-open opens it at the top.
import { state } from './state.js';
import { el } from './dom.js';

// Entry keys: the metric keys of the metrics panel (data-metric), "spread.<kind>" for a
// spread whatever its signal, "checks" and "check:<plant id>:<check id>".
export function spreadKey(metricKey) {
  const m = /^spread\.(?:.+\.)?(mean|rms4|rms6)$/.exec(metricKey);
  return m ? `spread.${m[1]}` : metricKey;
}

const formula = (...lines) => el('p', { class: 'help-formula', 'data-formula': '' }, ...lines.flatMap((l, i) => (i ? [el('br'), l] : [l])));
const para = (...parts) => el('p', {}, ...parts);
const code = (t) => el('code', { text: t });

// The balanced signal of each plant, as the server names it.
function balancedSignals() {
  const names = [...new Set(state.plants.map((p) => p.balanced_signal).filter(Boolean))];
  return names.length ? ` (${names.join(', ')} on the rigs served here)` : '';
}

function metricEntries() {
  return [
    {
      key: 'balance_time_s', title: 't_b — balance time', source: 'seed 000',
      body: [
        para('When the controller first brings the balanced signal y', balancedSignals(),
          ' into the balance band: the first sample time at which |y| is within the band, b = 0.05 rad unless the run sets another.'),
        formula('t_b = min { t_k : |y(t_k)| ≤ b },  b = 0.05 rad'),
        para('It is the first entry, literally: y may leave the band again afterwards (the "stays balanced" check looks at that). Undefined when no sample is in the band.'),
      ],
    },
    {
      key: 'deviation_index', title: 'I_p — balance deviation index', source: 'seed 000',
      body: [
        para('How far y strays on average in the 10 s after t_b: the mean of |y| over that window, in the unit of y.'),
        formula('I_p = (1/W) ∫ from t_b to t_b + W of |y(t)| dt,  W = 10 s'),
        para('The integral is the trapezoid rule on |y| at the samples, y interpolated linearly at the window ends. Undefined when there is no t_b or the run ends before t_b + 10 s.'),
      ],
    },
    {
      key: 'max_abs_after_balance', title: 'max |y| after t_b', source: 'the run',
      body: [
        para('The largest deviation of the balanced signal from t_b to the end of the run.'),
        formula('max { |y(t_k)| : t_k ≥ t_b }'),
      ],
    },
    {
      key: 'spread.mean', title: 'mean — steady-state spread', source: 'seed 001, section 6.2',
      body: [
        para('The spreads describe how widely a signal x swings once balanced, over the window from t_b to the end of the run. The window\'s samples are centred by their mean and split into those above zero (set A) and below zero (set B); exact zeros belong to neither; each mean is over its own set.'),
        formula('e_k = x_k − mean(x),  A = { e_k > 0 },  B = { e_k < 0 }', 'mean = mean_A(e) − mean_B(e)'),
        para('The average swing above plus the average swing below the centre. Undefined (with the two RMS spreads) when the window has fewer than 2 samples or A or B is empty.'),
      ],
    },
    {
      key: 'spread.rms4', title: 'RMS-4 — steady-state spread', source: 'seed 001, section 6.2',
      body: [
        para('As the mean spread, with 4th-power means: large swings weigh more than in the mean.'),
        formula('RMS-4 = (mean_A(e⁴))^(1/4) + (mean_B(|e|⁴))^(1/4)'),
      ],
    },
    {
      key: 'spread.rms6', title: 'RMS-6 — steady-state spread', source: 'seed 001, section 6.2',
      body: [
        para('As RMS-4 with 6th powers: closer still to the largest swing on each side.'),
        formula('RMS-6 = (mean_A(e⁶))^(1/6) + (mean_B(|e|⁶))^(1/6)'),
      ],
    },
  ];
}

// What a check's metric is, in words, from its metric key (GET /api/plants' checks).
function checkMeaning(c) {
  const unit = c.unit ? ` ${c.unit}` : '';
  const below = `below ${c.threshold}${unit}`;
  const m = String(c.metric || '');
  if (m === 'balance_time_s') return { text: `passes when t_b is ${below}: the rig balances soon enough.`, see: 'balance_time_s' };
  if (m === 'deviation_index') return { text: `passes when I_p is ${below}: it stays close to upright in the 10 s after t_b.`, see: 'deviation_index' };
  if (m === 'stays_balanced') {
    return { text: `passes when, after t_b, the balanced signal is out of the balance band for ${below} in all and is inside the band at the end of the run: it did not fall over after first reaching the band.`, see: 'balance_time_s' };
  }
  let k = /^limits\.(.+)$/.exec(m);
  if (k) return { text: `passes when the largest |${k[1]}| from t_b to the end of the run is ${below}.`, see: 'max_abs_after_balance' };
  k = /^spread\.(.+)\.(mean|rms4|rms6)$/.exec(m);
  if (k) {
    const name = { mean: 'mean', rms4: 'RMS-4', rms6: 'RMS-6' }[k[2]];
    return { text: `passes when the ${name} spread of ${k[1]} (from t_b to the end of the run) is ${below}.`, see: `spread.${k[2]}` };
  }
  return { text: `passes when ${m || 'its metric'} is ${below}.`, see: null };
}

function checkEntries() {
  const intro = {
    key: 'checks', title: 'Checks — the rig\'s pass/fail verdicts', source: 'the server',
    body: [
      para('Each rig defines its own checks (the plant\'s facts on the server); the server judges every run by them when it is stored, and the run passes when every check passes. A check passes when its metric is defined and below the threshold; an undefined metric (the run never balanced, or ended too early) fails, with its reason.'),
    ],
  };
  const out = [intro];
  for (const p of state.plants) {
    const checks = Array.isArray(p.checks) ? p.checks : [];
    const name = p.name || p.id;
    if (!checks.length) {
      out.push({ key: `check:${p.id}:`, title: `${name}: no checks`, source: '', body: [para('This rig has no checks: its runs get no verdict.')], plant: p.id });
      continue;
    }
    for (const c of checks) {
      const meaning = checkMeaning(c);
      out.push({
        key: `check:${p.id}:${c.id}`, title: `${name}: ${c.label || c.id}`, source: c.source || '', plant: p.id,
        body: [
          para(`${c.label || c.id} — ${meaning.text}`),
          formula(`${c.metric} < ${c.threshold}${c.unit ? ` ${c.unit}` : ''}`),
          c.description ? para(String(c.description)) : null,
          meaning.see ? para(el('a', { href: `#help-${slug(meaning.see)}`, 'data-help-link': meaning.see, text: 'how the metric is computed' })) : null,
        ],
      });
    }
  }
  return out;
}

const slug = (key) => key.replace(/[^A-Za-z0-9_-]+/g, '-');

let dialog = null;
let body = null;
let opener = null;

function entryNode(e) {
  const id = `help-${slug(e.key)}`;
  return el('section', { class: 'help-entry', id, 'data-help-entry': e.key, tabindex: '-1', 'aria-labelledby': `${id}-title` },
    el('h3', { id: `${id}-title`, text: e.title }),
    ...e.body,
    e.source ? el('p', { class: 'help-source hint', text: `Source: ${e.source}` }) : null);
}

// (Re)builds the entries: the checks follow state.plants, known only after boot.
function render() {
  const metrics = metricEntries();
  const checks = checkEntries();
  const toc = el('nav', { class: 'help-toc', 'aria-label': 'Help topics' },
    el('ul', {}, [...metrics, checks[0]].map((e) => el('li', {}, el('a', { href: `#help-${slug(e.key)}`, 'data-help-link': e.key, text: e.title.split(' — ')[0] })))));
  body.replaceChildren(toc,
    el('h3', { class: 'help-group', text: 'Metrics' }), ...metrics.map(entryNode),
    el('h3', { class: 'help-group', text: 'Checks' }), ...checks.map(entryNode));
}

function build() {
  if (dialog) return;
  dialog = document.getElementById('help-panel');
  if (!dialog) {
    dialog = el('dialog', { id: 'help-panel' });
    document.body.append(dialog);
  }
  dialog.classList.add('help-panel');
  dialog.setAttribute('aria-labelledby', 'help-heading');
  body = el('div', { class: 'help-body' });
  const close = el('button', { type: 'button', id: 'help-close', text: 'Close' });
  close.addEventListener('click', () => dialog.close());
  dialog.replaceChildren(el('div', { class: 'help-head' }, el('h2', { id: 'help-heading', text: 'Help: metrics and checks' }), close), body);
  dialog.addEventListener('close', () => {
    const back = opener;
    opener = null;
    if (back && back.isConnected) back.focus();
  });
  // A link between entries moves to that entry (focus and scroll inside the panel).
  body.addEventListener('click', (ev) => {
    const a = ev.target.closest('a[data-help-link]');
    if (!a) return;
    ev.preventDefault();
    show(a.dataset.helpLink);
  });
}

function show(key) {
  for (const n of body.querySelectorAll('.help-entry[aria-current]')) n.removeAttribute('aria-current');
  const entries = [...body.querySelectorAll('.help-entry')];
  let entry = key ? entries.find((n) => n.dataset.helpEntry === key) : null;
  // A check of a plant not listed: the same check id on another rig, else the checks' intro.
  if (!entry && key && key.startsWith('check:')) {
    const id = key.split(':').slice(2).join(':');
    entry = entries.find((n) => n.dataset.helpEntry.startsWith('check:') && n.dataset.helpEntry.endsWith(`:${id}`))
      || entries.find((n) => n.dataset.helpEntry === 'checks');
  }
  if (!entry) {
    body.scrollTop = 0;
    dialog.querySelector('#help-close').focus();
    return;
  }
  entry.setAttribute('aria-current', 'true');
  body.scrollTop += entry.getBoundingClientRect().top - body.getBoundingClientRect().top - 6;
  entry.focus({ preventScroll: true });
}

// Opens the panel at the entry for `key` (a metric key, "spread.<signal>.<kind>" included,
// or "check:<plant>:<id>"); focus returns to `from` on close.
export function openHelp(key, from = document.activeElement) {
  build();
  render();
  opener = from instanceof HTMLElement ? from : null;
  if (!dialog.open) dialog.showModal();
  show(key ? spreadKey(key) : null);
}

// The "?" beside a metric's label: opens the help at its entry.
export function helpButton(key, label) {
  const b = el('button', {
    type: 'button', class: 'help-link', 'data-help': spreadKey(key), 'aria-haspopup': 'dialog',
    'aria-label': `Help: ${label}`, title: `What is ${label}?`, text: '?',
  });
  b.addEventListener('click', () => openHelp(key, b));
  return b;
}

const headerButton = document.getElementById('help-open');
if (headerButton) headerButton.addEventListener('click', () => openHelp(null, headerButton));
