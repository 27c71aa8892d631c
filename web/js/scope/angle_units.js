// The angle-unit preference (radians or degrees) of the run panel: how the plots, the
// cursor readouts and the start-state inputs show angles. Only the display changes: every
// number sent to the server stays in SI radians. Kept in localStorage; `onAngleUnit` tells
// the plots and the settings form when it changes.

const KEY = 'fulcrum.angleUnit';
const TO_DEG = 180 / Math.PI;
const listeners = new Set();

function stored() {
  try {
    return localStorage.getItem(KEY) === 'deg' ? 'deg' : 'rad';
  } catch {
    return 'rad';
  }
}

let current = stored();

export const angleUnit = () => current;

export function setAngleUnit(unit) {
  const next = unit === 'deg' ? 'deg' : 'rad';
  if (next === current) return;
  current = next;
  try {
    localStorage.setItem(KEY, next);
  } catch { /* private mode: the choice lasts for this page */ }
  for (const fn of listeners) fn(next);
}

export function onAngleUnit(fn) {
  listeners.add(fn);
  return () => listeners.delete(fn);
}

// An SI unit that is an angle (rad) or an angular rate (rad/s, rad/s^2).
export const isAngleUnit = (unit) => typeof unit === 'string' && /^rad(\/|$)/.test(unit);

// The unit a column of SI unit `unit` is shown in, and the factor from SI to it.
export function displayUnit(unit, pref = current) {
  return pref === 'deg' && isAngleUnit(unit) ? unit.replace(/^rad/, 'deg') : unit;
}
export function displayFactor(unit, pref = current) {
  return pref === 'deg' && isAngleUnit(unit) ? TO_DEG : 1;
}

// A value of SI unit `unit` as shown, and a shown value back in SI.
export const toDisplay = (v, unit, pref = current) => v * displayFactor(unit, pref);
export const fromDisplay = (v, unit, pref = current) => (displayFactor(unit, pref) === 1 ? v : v / TO_DEG);

// The <select id="angle-unit"> with its label, following the preference both ways.
export function angleUnitControl(doc = document) {
  const wrap = doc.createElement('label');
  wrap.className = 'angle-unit';
  wrap.append(doc.createTextNode('Angles in '));
  const sel = doc.createElement('select');
  sel.id = 'angle-unit';
  sel.title = 'How the plots, the cursors and the start state show angles; the server always gets radians';
  for (const [v, text] of [['rad', 'radians'], ['deg', 'degrees']]) {
    const o = doc.createElement('option');
    o.value = v;
    o.textContent = text;
    sel.append(o);
  }
  sel.value = current;
  sel.addEventListener('change', () => setAngleUnit(sel.value));
  onAngleUnit((u) => { sel.value = u; });
  wrap.append(sel);
  return wrap;
}
