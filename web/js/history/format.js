// The run history's columns and how its cells are written: the sortable columns and the
// value each sorts on, times, wall time, and DOM updates that touch a node only when its
// text or attribute changes (so polling neither moves the focus nor re-reads the screen).

export const PAGE = 50;
export const POLL_MS = 2000;
// Runs also start from scripts, the CLI or another student's browser: the list looks for
// them every 5 s while the page is visible (one GET of at most 50 rows).
export const IDLE_POLL_MS = 5000;
export const STATUSES = ['queued', 'running', 'completed', 'stopped', 'failed', 'interrupted'];
export const LIVE = new Set(['queued', 'running']);

export function metric(run, key) {
  const v = run.metrics ? run.metrics[key] : null;
  return typeof v === 'number' && Number.isFinite(v) ? v : null;
}

export function timeOf(iso) {
  const t = iso ? Date.parse(iso) : NaN;
  return Number.isNaN(t) ? null : t;
}

// Sortable columns: key, header, tooltip, the value sorted on (null sorts last either way).
export const COLUMNS = [
  { key: 'id', label: 'ID', value: (r) => r.id, num: true },
  { key: 'name', label: 'Name', value: (r) => (r.name || '').toLowerCase() },
  { key: 'plant', label: 'Plant', value: (r) => r.plant || '' },
  { key: 'status', label: 'Status', title: 'whether the run ran to its end (completed, stopped, failed, ...)', value: (r) => r.status || '' },
  { key: 'verdict', label: 'Verdict', title: "the server's verdict on the run: its rig's checks all pass, or not", value: (r) => verdictOf(r) },
  { key: 'created', label: 'Created', value: (r) => timeOf(r.created), num: true, left: true },
  { key: 'samples', label: 'Samples', title: 'stored samples, and the wall time the run took', value: (r) => r.samples, num: true },
  { key: 'balance_time_s', label: 't_b', unit: 's', title: 'balance time t_b (metrics.balance_time_s)', value: (r) => metric(r, 'balance_time_s'), num: true },
  { key: 'deviation_index', label: 'I_p', title: 'deviation index I_p (metrics.deviation_index)', value: (r) => metric(r, 'deviation_index'), num: true },
];

// The server's one verdict on a run (metrics.verdict.result): 'pass', 'fail', or 'none'
// (still going, no metrics, or stored before the server judged runs).
export const VERDICTS = ['pass', 'fail', 'none'];
export function verdictOf(run) {
  const v = run && run.metrics && run.metrics.verdict;
  return v && VERDICTS.includes(v.result) ? v.result : 'none';
}

export function setText(node, text) {
  if (node.textContent !== text) node.textContent = text;
}

export function setAttr(node, name, value) {
  if (value === null || value === undefined || value === '') {
    if (node.hasAttribute(name)) node.removeAttribute(name);
  } else if (node.getAttribute(name) !== String(value)) {
    node.setAttribute(name, value);
  }
}

const pad = (n) => String(n).padStart(2, '0');

// Local time, compact: "Dec 14 23:40:56" this year, "2025-12-14 23:40" before.
export function formatCreated(iso) {
  const t = timeOf(iso);
  if (t === null) return { text: '—', title: '' };
  const d = new Date(t);
  const hms = `${pad(d.getHours())}:${pad(d.getMinutes())}:${pad(d.getSeconds())}`;
  const full = `${d.getFullYear()}-${pad(d.getMonth() + 1)}-${pad(d.getDate())} ${hms}`;
  const text = d.getFullYear() === new Date().getFullYear()
    ? `${d.toLocaleString(undefined, { month: 'short' })} ${d.getDate()} ${hms}`
    : full.slice(0, 16);
  return { text, title: `${full} local time` };
}

export function wallSeconds(run) {
  const a = timeOf(run.started);
  if (a === null) return null;
  const b = timeOf(run.finished) ?? (LIVE.has(run.status) ? Date.now() : null);
  return b === null ? null : Math.max(0, (b - a) / 1000);
}

export function formatWall(s) {
  if (s === null) return '';
  if (s < 10) return `${s.toFixed(2)} s`;
  if (s < 120) return `${s.toFixed(1)} s`;
  return `${Math.floor(s / 60)} min ${Math.round(s % 60)} s`;
}

export function describe(e) {
  const msg = e && e.message ? e.message : String(e);
  return e && e.field && !msg.includes(e.field) ? `${e.field}: ${msg}` : msg;
}
