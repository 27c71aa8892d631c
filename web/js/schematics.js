// Line drawings of the rigs for the design panel: one inline SVG per schematic key (the
// plant's "schematic" in GET /api/plants), a generic one for any other plant, each with a
// <title> and <desc> for screen readers. Pure markup; nothing here depends on the model's
// numbers. The only file of web/js that knows the rigs by name.

const SVG_NS = 'http://www.w3.org/2000/svg';

// Colours from app.css: ink, muted, line, accent.
const INK = '#1b1f24';
const MUTED = '#4a5360';
const FIXED = '#dde3ea';
const MOVING = '#0b57d0';
const MOVING_FILL = '#d6e4fb';

function arrowDefs(id) {
  return `<defs>
    <marker id="${id}" viewBox="0 0 10 10" refX="8" refY="5" markerWidth="6" markerHeight="6" orient="auto-start-reverse">
      <path d="M0,0 L10,5 L0,10 z" fill="${MUTED}"/>
    </marker>
  </defs>`;
}

function label(x, y, text, anchor = 'start', cls = 'schem-label') {
  return `<text x="${x}" y="${y}" text-anchor="${anchor}" class="${cls}">${text}</text>`;
}

// Quanser SEESAW-E with the IP02 cart: a beam pivoted below its track, the cart on top.
function seesaw(arrow) {
  const tilt = -10; // degrees, drawn tilted so the angle reads
  const px = 200, py = 100, rArc = 70;
  const ex = px + rArc * Math.sin((tilt * Math.PI) / 180), ey = py - rArc * Math.cos((tilt * Math.PI) / 180);
  return `
  <title>Seesaw schematic</title>
  <desc>A track on a seesaw that tilts on a pivot below it by the angle theta; a motorised cart
  runs on the track at position x_c from the centre. Control input: the cart motor voltage.</desc>
  <line x1="20" y1="146" x2="380" y2="146" stroke="${MUTED}" stroke-width="1.5"/>
  <g stroke="${MUTED}" stroke-width="1">
    ${Array.from({ length: 18 }, (_, i) => `<line x1="${28 + i * 20}" y1="146" x2="${20 + i * 20}" y2="153"/>`).join('')}
  </g>
  <path d="M${px},${py} L${px - 24},146 L${px + 24},146 Z" fill="${FIXED}" stroke="${MUTED}" stroke-width="1.5"/>
  <line x1="${px}" y1="18" x2="${px}" y2="${py}" stroke="${MUTED}" stroke-dasharray="3 3"/>
  <g transform="rotate(${tilt} ${px} ${py})">
    <line x1="${px}" y1="24" x2="${px}" y2="${py}" stroke="${MOVING}" stroke-dasharray="2 3" stroke-width="1"/>
    <path d="M${px},${py} L${px - 72},70 M${px},${py} L${px + 72},70" stroke="${INK}" stroke-width="2" fill="none"/>
    <rect x="${px - 150}" y="66" width="300" height="8" rx="2" fill="${FIXED}" stroke="${INK}" stroke-width="1.5"/>
    <rect x="${px - 148}" y="55" width="6" height="11" fill="${MUTED}"/>
    <rect x="${px + 142}" y="55" width="6" height="11" fill="${MUTED}"/>
    <rect x="${px + 34}" y="47" width="46" height="16" rx="3" fill="${MOVING_FILL}" stroke="${MOVING}" stroke-width="1.8"/>
    <circle cx="${px + 44}" cy="64" r="3.5" fill="#fff" stroke="${MOVING}" stroke-width="1.5"/>
    <circle cx="${px + 70}" cy="64" r="3.5" fill="#fff" stroke="${MOVING}" stroke-width="1.5"/>
    <line x1="${px}" y1="38" x2="${px + 55}" y2="38" stroke="${MUTED}" stroke-width="1.2" marker-end="url(#${arrow})"/>
    ${label(px + 30, 32, 'x<tspan dy="3" font-size="9">c</tspan>', 'middle')}
  </g>
  <circle cx="${px}" cy="${py}" r="4" fill="${INK}"/>
  <path d="M${px},${py - rArc} A${rArc},${rArc} 0 0 0 ${ex.toFixed(1)},${ey.toFixed(1)}" fill="none" stroke="${MUTED}" stroke-width="1.2"
        marker-end="url(#${arrow})"/>
  ${label(px - 20, 28, 'θ', 'middle')}
  ${label(px + 104, 132, 'pivot below the track', 'middle', 'schem-note')}
  ${label(92, 132, 'cart motor: u (V)', 'middle', 'schem-note')}`;
}

// Rotary (Furuta) pendulum: an arm turned by a motor in a base, a pendulum at the arm's tip.
// `style` selects the housing: the QUBE's cube or the Arduino rig's motor on a plate.
function rotary(arrow, style) {
  const qube = style === 'qube';
  const hubY = qube ? 86 : 92;   // top of the housing, where the arm's hub sits
  const y0 = hubY - 6;           // the arm's plane (an ellipse seen from a little above)
  const cx = 165, rx = 120, ry = 18;
  const tip = [285, y0 + 12];
  const top = [tip[0] + 20, tip[1] - 70];
  const at = (deg) => [cx + rx * Math.cos((deg * Math.PI) / 180), y0 + ry * Math.sin((deg * Math.PI) / 180)];
  const [a0, a1] = [at(160), at(122)];
  const len = Math.hypot(top[0] - tip[0], top[1] - tip[1]);
  const rA = 44;
  const arcEnd = [tip[0] + (rA * (top[0] - tip[0])) / len, tip[1] + (rA * (top[1] - tip[1])) / len];
  const f = (p) => `${p[0].toFixed(1)},${p[1].toFixed(1)}`;
  const base = qube
    ? `<rect x="110" y="${hubY}" width="110" height="${146 - hubY}" rx="10" fill="${FIXED}" stroke="${INK}" stroke-width="1.5"/>
       <rect x="124" y="${hubY + 12}" width="82" height="7" rx="2" fill="#fff" stroke="${MUTED}"/>
       ${label(165, 134, 'QUBE-Servo 2', 'middle', 'schem-note')}`
    : `<rect x="90" y="138" width="170" height="8" rx="2" fill="${FIXED}" stroke="${INK}" stroke-width="1.5"/>
       <rect x="148" y="${hubY}" width="34" height="${138 - hubY}" rx="4" fill="${FIXED}" stroke="${INK}" stroke-width="1.5"/>
       <rect x="198" y="120" width="48" height="18" rx="1.5" fill="#e8f1e9" stroke="#116329"/>
       ${label(222, 133, 'Arduino', 'middle', 'schem-note')}`;
  return `
  <title>${qube ? 'QUBE-Servo 2' : 'Rotary (Furuta) pendulum'} schematic</title>
  <desc>A motor turns a horizontal arm by the angle "arm"; at the arm's tip a pendulum swings
  freely by the angle "pendulum", zero when upright. Control input: the motor voltage.</desc>
  <line x1="20" y1="146" x2="380" y2="146" stroke="${MUTED}" stroke-width="1.5"/>
  ${base}
  <ellipse cx="${cx}" cy="${y0}" rx="${rx}" ry="${ry}" fill="none" stroke="${MUTED}" stroke-dasharray="4 3"/>
  <path d="M${f(a0)} A${rx},${ry} 0 0 0 ${f(a1)}" fill="none" stroke="${MUTED}" stroke-width="1.4" marker-end="url(#${arrow})"/>
  ${label(52, y0 + 34, 'arm', 'start')}
  <rect x="${cx - 6}" y="${y0 - 2}" width="12" height="${hubY - y0 + 2}" fill="${MUTED}"/>
  <line x1="${cx}" y1="${y0}" x2="${tip[0]}" y2="${tip[1]}" stroke="${MOVING}" stroke-width="6" stroke-linecap="round"/>
  <line x1="${tip[0]}" y1="${tip[1]}" x2="${tip[0]}" y2="${top[1] - 8}" stroke="${MUTED}" stroke-dasharray="3 3"/>
  <line x1="${tip[0]}" y1="${tip[1]}" x2="${top[0]}" y2="${top[1]}" stroke="${MOVING}" stroke-width="4" stroke-linecap="round"/>
  <circle cx="${top[0]}" cy="${top[1]}" r="4.5" fill="${MOVING}"/>
  <circle cx="${tip[0]}" cy="${tip[1]}" r="4.5" fill="#fff" stroke="${INK}" stroke-width="1.5"/>
  <path d="M${tip[0]},${tip[1] - rA} A${rA},${rA} 0 0 1 ${f(arcEnd)}" fill="none" stroke="${MUTED}" stroke-width="1.2"
        marker-end="url(#${arrow})"/>
  ${label(top[0] + 10, tip[1] - 34, 'pendulum')}
  ${label(top[0] + 10, tip[1] - 21, '0 = upright', 'start', 'schem-note')}
  ${label(338, 138, 'motor: u (V)', 'middle', 'schem-note')}`;
}

let counter = 0;

// The drawings by schematic key (GET /api/plants: "schematic"). A plant without one, or with
// a key this file does not know, gets the generic drawing.
const DRAWINGS = {
  seesaw: (arrow) => seesaw(arrow),
  qube: (arrow) => rotary(arrow, 'qube'),
  furuta: (arrow) => rotary(arrow, 'furuta'),
};

// A labelled box standing for a rig this file has no drawing of: its name, its states and
// its inputs, so the page still says what is being controlled.
function generic(plantName, states, inputs) {
  const esc = (t) => String(t).replace(/[&<>"]/g, (c) => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;' })[c]);
  const name = esc(plantName || 'plant');
  const st = states && states.length ? `states: ${esc(states.join(', '))}` : '';
  const inp = inputs && inputs.length ? `input${inputs.length > 1 ? 's' : ''}: ${esc(inputs.join(', '))}` : '';
  return `<title>${name} (generic schematic)</title>
      <desc>No drawing of this rig: a box standing for the plant, its input on the left, its states on the right.</desc>
      <rect x="120" y="40" width="160" height="70" rx="6" fill="${FIXED}" stroke="${MUTED}" stroke-width="1.5"/>
      ${label(200, 72, name, 'middle')}
      ${label(200, 90, 'no schematic', 'middle', 'schem-note')}
      <line x1="40" y1="75" x2="118" y2="75" stroke="${MUTED}" stroke-width="1.2" marker-end="url(#ARROW)"/>
      <line x1="282" y1="75" x2="360" y2="75" stroke="${MUTED}" stroke-width="1.2" marker-end="url(#ARROW)"/>
      ${label(40, 132, inp, 'start', 'schem-note')}
      ${label(360, 132, st, 'end', 'schem-note')}`;
}

// An <svg id="plant-schematic"> for a schematic key (data-schematic says which drawing it
// is: the key, or "generic").
export function schematicSVG(key, plantName = '', { states = [], inputs = [] } = {}) {
  const svg = document.createElementNS(SVG_NS, 'svg');
  svg.setAttribute('id', 'plant-schematic');
  svg.setAttribute('viewBox', '0 0 400 156');
  svg.setAttribute('role', 'img');
  svg.setAttribute('aria-labelledby', 'plant-schematic-title');
  svg.classList.add('schematic');
  const arrow = `schem-arrow-${++counter}`;
  const draw = key && Object.prototype.hasOwnProperty.call(DRAWINGS, key) ? DRAWINGS[key] : null;
  svg.dataset.schematic = draw ? key : 'generic';
  const body = draw ? draw(arrow) : generic(plantName, states, inputs).replaceAll('#ARROW', `#${arrow}`);
  svg.innerHTML = arrowDefs(arrow) + body;
  const title = svg.querySelector('title');
  if (title) {
    title.setAttribute('id', 'plant-schematic-title');
    // The <title> must be the first child to name the SVG for every reader.
    svg.insertBefore(title, svg.firstChild);
  }
  return svg;
}
