// The design result's "Copy as MATLAB" and "Copy as Python (python-control)" buttons: the
// last fresh design as a script (snippets.js) on the clipboard, or, where the page may not
// write it (no permission, not a secure context), in #snippet-text, selected, to copy by hand.
// Enabled only while the design shown is fresh.
import { el as h } from '../dom.js';
import { matlabSnippet, pythonSnippet } from './snippets.js';

// deps: current() (the last result {request, response, fresh}, or null), fallback() (the
// model {A, B, states, plant} of a K entered directly: it has no server answer).
export function createCopySnippets({ current, fallback }) {
  const matlab = h('button', { type: 'button', id: 'copy-matlab', text: 'Copy as MATLAB', disabled: true,
    title: 'A MATLAB / GNU Octave script that builds A, B and the weights or poles and computes K' });
  const python = h('button', { type: 'button', id: 'copy-python', text: 'Copy as Python (python-control)', disabled: true,
    title: 'A Python script (numpy, python-control) that builds A, B and the weights or poles and computes K' });
  const status = h('span', { class: 'hint', id: 'snippet-status', 'aria-live': 'polite' });
  const text = h('textarea', { id: 'snippet-text', class: 'snippet-text', readonly: true, rows: '8', hidden: true,
    style: 'width: 100%; box-sizing: border-box; font: 11px ui-monospace, monospace; white-space: pre;',
    spellcheck: 'false', 'aria-label': 'design snippet, to copy' });
  const el = h('div', { class: 'snippet-box' }, h('div', { class: 'row' }, matlab, python, status), text);

  async function copy(kind) {
    const last = current();
    if (!last || !last.fresh) return;
    let snippet;
    try {
      const make = kind === 'matlab' ? matlabSnippet : pythonSnippet;
      snippet = make({ request: last.request, response: last.response }, fallback());
    } catch (e) {
      status.textContent = `No snippet: ${e.message}`;
      return;
    }
    const label = kind === 'matlab' ? 'MATLAB' : 'Python';
    text.value = snippet;
    text.dataset.kind = kind;
    try {
      await navigator.clipboard.writeText(snippet);
      text.hidden = true;
      status.textContent = `${label} copied (${snippet.split('\n').length - 1} lines).`;
      el.dataset.copied = kind;
    } catch {
      text.hidden = false;
      text.focus();
      text.select();
      status.textContent = `The browser did not let the page copy: the ${label} text is below, selected (Ctrl+C).`;
      el.dataset.copied = `${kind}-shown`;
    }
  }
  matlab.addEventListener('click', () => copy('matlab'));
  python.addEventListener('click', () => copy('python'));

  // The design shown is fresh (on) or stale / gone (off).
  function enable(on) {
    matlab.disabled = !on;
    python.disabled = !on;
    if (!on) {
      status.textContent = '';
      text.hidden = true;
      text.value = '';
      delete el.dataset.copied;
    }
  }

  return { el, enable };
}
