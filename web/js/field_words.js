// A field path in the API's machine naming (Q_diag[0], controller.R, x0[1], params.m_c,
// poles[2][1], actuator.saturation_v) in a student's words: "Q at row 1, column 1", "the start
// theta", "the parameter m_c (kg)". The one place the page turns fields into words: the design
// and run panels' errors, for their own checks and for the server's messages. The API keeps
// its machine `field` (the error boxes carry it in data-field and their title); the state
// names come from the plant (GET /api/plants), never from a plant's id.
import { state } from './state.js';

const cell = (name, i, j) => `${name} at row ${Number(i) + 1}, column ${Number(j) + 1}`;

function stateName(plant, i) {
  const names = plant && Array.isArray(plant.states) ? plant.states : [];
  return names[Number(i)] ?? `state ${Number(i) + 1}`;
}

function parameterWords(plant, name) {
  const p = plant && Array.isArray(plant.parameters) ? plant.parameters.find((q) => q.name === name) : null;
  return `the parameter ${name}${p && p.unit ? ` (${p.unit})` : ''}`;
}

// [pattern, words(match groups...)]: each a whole token (not part of a longer name).
const RULES = [
  [/(?:controller\.)?Q_diag\[(\d+)\]/, (p, i) => cell('Q', i, i)],
  [/(?:controller\.)?Q_diag(?![\w[])/, () => 'the diagonal of Q'],
  [/(?:controller\.)?([QRN])\[(\d+)\]\[(\d+)\]/, (p, m, i, j) => cell(m, i, j)],
  [/(?:controller\.)?([QRN])\[(\d+)\](?!\[)/, (p, m, i) => `row ${Number(i) + 1} of ${m}`],
  [/(?:controller\.)?K\[(\d+)\]\[(\d+)\]/, (p, i, j) => cell('K', i, j)],
  [/(?:controller\.)?(observer_poles|poles)\[(\d+)\](?:\[[01]\])?/,
    (p, which, k) => `${which === 'poles' ? 'pole' : 'observer pole'} ${Number(k) + 1}`],
  [/x0\[(\d+)\]/, (p, i) => `the start ${stateName(p, i)}`],
  [/params\.([A-Za-z_]\w*)/, (p, name) => parameterWords(p, name)],
  [/actuator\.saturation_v/, () => 'the saturation voltage'],
  [/metrics\.limits_deg\.(\w+)/, (p, s) => `the limit on ${s}`],
  [/metrics\.band/, () => 'the balance band'],
  [/metrics\.window_s/, () => 'the I_p window'],
  [/duration_s/, () => 'the duration'],
  [/dt_s/, () => 'dt (the sample time)'],
];

// Whole tokens only: not preceded by a letter, digit, '_' or '.', nor followed by one.
const compiled = RULES.map(([re, words]) => [new RegExp(`(?<![\\w.])${re.source}(?![\\w.])`, 'g'), words]);

// The words for one field path ('' for none); a path no rule knows is left as it is.
export function fieldWords(field, plant = state.plant) {
  if (!field) return '';
  const f = field.replace(/^controller\./, '');
  for (const [re, words] of compiled) {
    re.lastIndex = 0;
    const m = new RegExp(`^${re.source}$`).exec(f);
    if (m) return words(plant, ...m.slice(1));
  }
  return f;
}

// A message with every field path in it put in words. When the message names no field at
// all and `field` is given, it is led by the field's words ("the start theta: ...").
export function inWords(message, field = '', plant = state.plant) {
  let text = String(message ?? '');
  let named = false;
  for (const [re, words] of compiled) {
    re.lastIndex = 0;
    text = text.replace(re, (...m) => {
      named = true;
      return words(plant, ...m.slice(1, -2));
    });
  }
  const lead = fieldWords(field, plant);
  if (!named && lead && !text.startsWith(lead) && !text.includes(field)) text = `${lead}: ${text}`;
  // A sentence starts with a capital.
  return text.charAt(0).toUpperCase() + text.slice(1);
}
