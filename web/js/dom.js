// One DOM builder for every panel: el('button', {class: 'primary', text: 'Run', onclick: f}, ...children).
// Attributes: undefined / null / false are skipped; `class`, `text` (textContent), `dataset`
// (object), `on<event>` (a function: a listener); a name the element has as a property
// (value, checked, disabled, min, colSpan, ...) is set as that property; anything else
// (for, data-*, aria-*, role, tabindex) as an attribute, true meaning present. Children:
// nodes or strings, nested arrays flattened, null / undefined / false skipped.
export function el(tag, attrs = {}, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v === undefined || v === null || v === false) continue;
    if (k === 'class') e.className = v;
    else if (k === 'text') e.textContent = v;
    else if (k === 'dataset') Object.assign(e.dataset, v);
    else if (k.startsWith('on') && typeof v === 'function') e.addEventListener(k.slice(2), v);
    else if (!k.includes('-') && k in e) e[k] = v;
    else e.setAttribute(k, v === true ? '' : String(v));
  }
  for (const c of children.flat()) {
    if (c === null || c === undefined || c === false) continue;
    e.append(c instanceof Node ? c : String(c));
  }
  return e;
}
