// Boots the dashboard: checks the server, loads the plants, then hands each panel its section.
// A token-protected server (`fulcrum serve --token`) answers 401 until the page has its token
// (api.js reads it from `#token=` or sessionStorage); then a small form in the header asks
// for it and boots again.
import { api } from './api.js';
import { state, bus } from './state.js';
import { initDesign } from './design.js';
import { initRun } from './run.js';
import { initHistory } from './history.js';
import { initIdentify } from './identify.js';
import { el } from './dom.js';

let panelsStarted = false;  // the panels' init* ran (they cannot run twice)
let booting = false;
let tokenForm = null;

function setServerStatus(text, cls = '') {
  const status = document.getElementById('server-status');
  if (!status) return;
  status.textContent = text;
  status.className = cls;
}

function buildTokenForm() {
  const input = el('input', {
    type: 'password', id: 'token-input', autocomplete: 'off',
    'aria-describedby': 'server-status', placeholder: 'access token',
  });
  const form = el('form', { id: 'token-form', class: 'token-form', 'aria-label': 'Access token', hidden: true },
    el('label', { for: 'token-input', text: 'Access token' }),
    input,
    el('button', { type: 'submit', id: 'token-submit', class: 'small', text: 'Connect' }));
  form.addEventListener('submit', (ev) => {
    ev.preventDefault();
    const value = input.value.trim();
    if (!value) {
      input.setAttribute('aria-invalid', 'true');
      input.focus();
      return;
    }
    input.removeAttribute('aria-invalid');
    api.setToken(value);
    input.value = '';
    form.hidden = true;
    // The panels hold state built on the first boot; they cannot start twice.
    if (panelsStarted) location.reload();
    else boot();
  });
  const status = document.getElementById('server-status');
  if (status && status.parentNode) status.after(form);
  else document.body.prepend(form);
  return form;
}

function askForToken() {
  const hadToken = api.hasToken();
  api.setToken('');  // a token the server refused is of no further use
  setServerStatus(hadToken
    ? 'this server needs its access token: the one given was not accepted'
    : 'this server needs its access token', 'bad');
  if (!tokenForm) tokenForm = buildTokenForm();
  tokenForm.hidden = false;
  const input = tokenForm.querySelector('#token-input');
  if (input) input.focus();
}

function hideTokenForm() {
  if (tokenForm) tokenForm.hidden = true;
}

async function start() {
  setServerStatus('connecting…');
  let h;
  try {
    h = await api.health();
  } catch (e) {
    if (e.status === 401) askForToken();
    else if (e.status === 0) setServerStatus(`server not reachable: ${e.message}`, 'bad');
    else setServerStatus(`server error: ${e.message}`, 'bad');
    return;
  }
  hideTokenForm();
  setServerStatus(`server ${h.status}, version ${h.version}`, 'ok');
  state.plants = await api.plants();
  if (!panelsStarted) {
    panelsStarted = true;
    initRun(document.getElementById('run-panel'));
    initHistory(document.getElementById('history-panel'));
    initIdentify(document.getElementById('identify-panel'));
    await initDesign(document.getElementById('design-panel'));
  }
  document.body.dataset.ready = 'true';  // the end-to-end tests wait for this
}

async function boot() {
  if (booting) return;
  booting = true;
  try {
    await start();
  } catch (e) {
    if (e && e.status === 401) askForToken();
    else setServerStatus(`dashboard did not start: ${e && e.message ? e.message : String(e)}`, 'bad');
  } finally {
    booting = false;
  }
}

window.addEventListener('error', (e) => {
  setServerStatus(`dashboard error: ${e.message}`, 'bad');
});

// A promise that failed with nobody awaiting it: say so instead of failing silently.
window.addEventListener('unhandledrejection', (e) => {
  const r = e.reason;
  const msg = r && r.message ? r.message : String(r);
  setServerStatus(`dashboard error: ${msg}`, 'bad');
});

boot();
export { bus };
