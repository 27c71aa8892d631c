// The lab server's JSON API (docs/api.md), for every panel. Errors become ApiError with the
// server's message, the field it names and its kind, so panels can show them inline.

export class ApiError extends Error {
  constructor(status, message, field = '', kind = '') {
    super(message);
    this.status = status;
    this.field = field;
    this.kind = kind;
  }
}

async function request(method, path, body) {
  const init = { method, headers: {} };
  if (body !== undefined) {
    init.headers['Content-Type'] = 'application/json';
    init.body = typeof body === 'string' ? body : JSON.stringify(body);
  }
  let res;
  try {
    res = await fetch(path, init);
  } catch (e) {
    throw new ApiError(0, `the server does not answer (${e.message})`, '', 'network');
  }
  const text = await res.text();
  let data = null;
  try {
    data = text ? JSON.parse(text) : null;
  } catch {
    data = null;
  }
  if (!res.ok) {
    const message = data && data.error ? data.error : `${method} ${path}: HTTP ${res.status}`;
    throw new ApiError(res.status, message, data && data.field ? data.field : '', data && data.kind ? data.kind : '');
  }
  return data;
}

export const api = {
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
  csvUrl: (id) => `/api/runs/${id}/samples.csv`,
  // WebSocket URL of a run's stream; from: 'start' (replay, then live) or 'now'.
  streamUrl: (id, from = 'start') => {
    const proto = location.protocol === 'https:' ? 'wss:' : 'ws:';
    return `${proto}//${location.host}/ws/runs/${id}?from=${from}`;
  },
};
