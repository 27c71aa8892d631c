// The lab server's JSON API (docs/api.md), for every panel. Errors become ApiError with the
// server's message, the field it names and its kind, so panels can show them inline.
//
// Access token (`fulcrum serve --token SECRET`, server/README.md "Security"): read once from
// the page address's fragment `#token=SECRET` (then removed from the address bar) or from
// sessionStorage (`fulcrum-token`); sent as `Authorization: Bearer SECRET` on every request
// and as `&token=` on WebSocket URLs. A 401 is ApiError with status 401 (kind "auth").

const TOKEN_KEY = 'fulcrum-token';

export class ApiError extends Error {
  constructor(status, message, field = '', kind = '') {
    super(message);
    this.status = status;
    this.field = field;
    this.kind = kind;
  }
}

function storageGet() {
  try {
    return window.sessionStorage.getItem(TOKEN_KEY) || '';
  } catch {
    return '';  // storage disabled: the token lives for this page only
  }
}

function storageSet(value) {
  try {
    if (value) window.sessionStorage.setItem(TOKEN_KEY, value);
    else window.sessionStorage.removeItem(TOKEN_KEY);
  } catch {
    // storage disabled: keep it in memory only
  }
}

// The fragment's token, if any, taken out of the address bar (and so out of the history and
// of what a screenshot or a shared link shows); the rest of the fragment stays.
function tokenFromFragment() {
  const hash = location.hash ? location.hash.slice(1) : '';
  if (!hash) return '';
  const params = new URLSearchParams(hash);
  if (!params.has('token')) return '';
  const value = params.get('token') || '';
  params.delete('token');
  const rest = params.toString();
  try {
    history.replaceState(history.state, '', `${location.pathname}${location.search}${rest ? `#${rest}` : ''}`);
  } catch {
    // an opaque origin (file:) cannot replace state; nothing else to do
  }
  return value;
}

let token = '';
{
  const fromUrl = tokenFromFragment();
  if (fromUrl) {
    token = fromUrl;
    storageSet(fromUrl);
  } else {
    token = storageGet();
  }
}

function authHeaders(headers = {}) {
  if (token) headers.Authorization = `Bearer ${token}`;
  return headers;
}

async function send(method, path, init) {
  try {
    return await fetch(path, init);
  } catch (e) {
    throw new ApiError(0, `the server does not answer (${e.message})`, '', 'network');
  }
}

async function errorOf(method, path, res) {
  let data = null;
  try {
    const text = await res.text();
    data = text ? JSON.parse(text) : null;
  } catch {
    data = null;
  }
  const message = data && data.error ? data.error : `${method} ${path}: HTTP ${res.status}`;
  return new ApiError(res.status, message, data && data.field ? data.field : '', data && data.kind ? data.kind : (res.status === 401 ? 'auth' : ''));
}

async function request(method, path, body) {
  const init = { method, headers: authHeaders() };
  if (body !== undefined) {
    init.headers['Content-Type'] = 'application/json';
    init.body = typeof body === 'string' ? body : JSON.stringify(body);
  }
  const res = await send(method, path, init);
  if (!res.ok) throw await errorOf(method, path, res);
  const text = await res.text();
  try {
    return text ? JSON.parse(text) : null;
  } catch {
    return null;
  }
}

// A WebSocket URL on this server: the query, then the token (browsers cannot set headers on a
// WebSocket, so it goes in the query).
function wsUrl(path, query = {}) {
  const proto = location.protocol === 'https:' ? 'wss:' : 'ws:';
  const pairs = Object.entries(query);
  if (token) pairs.push(['token', token]);
  const s = pairs.map(([k, v]) => `${k}=${encodeURIComponent(v)}`).join('&');
  return `${proto}//${location.host}${path}${s ? `?${s}` : ''}`;
}

export const api = {
  // The access token: '' when none is known.
  token: () => token,
  hasToken: () => Boolean(token),
  // Sets (or with '' forgets) the token, for this tab's session.
  setToken: (value) => {
    token = String(value || '').trim();
    storageSet(token);
  },

  health: () => request('GET', '/api/health'),
  plants: () => request('GET', '/api/plants'),
  plant: (id) => request('GET', `/api/plants/${encodeURIComponent(id)}`),
  // The model summary with edited parameters: {params: {name: value}}.
  model: (id, params) => request('POST', `/api/plants/${encodeURIComponent(id)}/model`, { params }),
  design: (spec) => request('POST', '/api/design', spec),
  startRun: (spec) => request('POST', '/api/runs', spec),
  runs: (query = {}) => {
    const q = new URLSearchParams();
    for (const [k, v] of Object.entries(query)) if (v !== '' && v !== undefined && v !== null) q.set(k, v);
    const s = q.toString();
    return request('GET', `/api/runs${s ? `?${s}` : ''}`);
  },
  run: (id) => request('GET', `/api/runs/${id}`),
  stopRun: (id) => request('POST', `/api/runs/${id}/stop`),
  deleteRun: (id) => request('DELETE', `/api/runs/${id}`),
  renameRun: (id, name) => request('PATCH', `/api/runs/${id}`, { name }),
  // The physical rigs (fulcrum serve --rig): [{id, driver, port, state, run_id, fault?, info, link}].
  rigs: () => request('GET', '/api/rigs'),
  rig: (id) => request('GET', `/api/rigs/${encodeURIComponent(id)}`),
  // Clears a rig's latched fault (409 while a run holds it).
  resetRig: (id) => request('POST', `/api/rigs/${encodeURIComponent(id)}/reset`),
  // A measured run from CSV: {plant, name, file, csv (the text), columns, units} -> {id, samples, ...}.
  importRun: (body) => request('POST', '/api/runs/import', body),
  // Identification jobs (docs/api.md): start -> {id}, one, the list, cancel.
  identify: (spec) => request('POST', '/api/identify', spec),
  identification: (id) => request('GET', `/api/identify/${id}`),
  identifications: () => request('GET', '/api/identify?limit=20'),
  cancelIdentify: (id) => request('POST', `/api/identify/${id}/cancel`),
  identifyStreamUrl: (id) => wsUrl(`/ws/identify/${id}`),
  // The CSV's address: a plain link works only without a token (a link cannot send the
  // Authorization header); with one, use csvBlob.
  csvUrl: (id) => `/api/runs/${id}/samples.csv`,
  // The CSV as a Blob, fetched with the Authorization header.
  csvBlob: async (id) => {
    const path = `/api/runs/${id}/samples.csv`;
    const res = await send('GET', path, { method: 'GET', headers: authHeaders() });
    if (!res.ok) throw await errorOf('GET', path, res);
    return res.blob();
  },
  // WebSocket URL of a run's stream; from: 'start' (replay, then live) or 'now'. Browsers
  // cannot set headers on a WebSocket, so the token goes in the query.
  streamUrl: (id, from = 'start') => wsUrl(`/ws/runs/${id}`, { from }),
};
