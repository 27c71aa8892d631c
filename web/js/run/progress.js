// The run panel's status line: #run-progress (t / duration), #run-status (with data-status
// the run's status: whether it ran to its end), #run-verdict-chip (the server's verdict on a
// finished run, apart from its status: a completed run can fail), the time, the run shown ("run N · name") and the frames this browser
// missed while following live.
import { fmt } from '../state.js';
import { el } from '../dom.js';

export const FINAL = new Set(['completed', 'stopped', 'failed', 'interrupted']);
const STATUS_TEXT = {
  idle: 'Ready', starting: 'Starting…', queued: 'Queued', running: 'Running', stopping: 'Stopping…',
  completed: 'Completed', stopped: 'Stopped', failed: 'Failed', interrupted: 'Interrupted',
  loading: 'Loading…', overlay: 'Overlay', error: 'Not started',
};

export function createProgress() {
  const bar = el('progress', { id: 'run-progress', max: '1', value: '0', 'aria-label': 'Run progress (t / duration)' });
  const statusEl = el('span', { id: 'run-status', class: 'run-status', 'data-status': 'idle', role: 'status', 'aria-live': 'polite', text: STATUS_TEXT.idle });
  const verdictEl = el('span', { id: 'run-verdict-chip', class: 'run-verdict-chip', hidden: true });
  const timeEl = el('span', { id: 'run-time', class: 'run-time mono', 'aria-hidden': 'true' });
  const idEl = el('span', { id: 'run-id', class: 'run-id' });
  const droppedEl = el('span', { id: 'run-dropped', class: 'run-dropped', hidden: true });

  return {
    els: [bar, statusEl, verdictEl, timeEl, idEl, droppedEl],

    setStatus(status, text) {
      statusEl.dataset.status = status;
      statusEl.textContent = text || STATUS_TEXT[status] || status;
      if (!FINAL.has(status)) this.setVerdict(null);
    },
    // verdict: a run's metrics.verdict ({result, text}), or null to hide the chip.
    setVerdict(verdict) {
      const result = verdict && ['pass', 'fail', 'none'].includes(verdict.result) ? verdict.result : null;
      verdictEl.hidden = result === null;
      verdictEl.dataset.verdict = result || '';
      verdictEl.textContent = result === 'pass' ? 'PASS' : result === 'fail' ? 'FAIL' : result ? 'not judged' : '';
      verdictEl.title = verdict && verdict.text ? `verdict: ${verdict.text}` : '';
    },
    status: () => statusEl.dataset.status,

    setRunLabel(id, name) {
      idEl.textContent = id === null || id === undefined ? '' : `run ${id}${name ? ` · ${name}` : ''}`;
      idEl.title = name || '';
    },

    // entry: {dropped, droppedRows}, or null for none.
    setDropped(entry) {
      if (!entry || !entry.dropped) {
        droppedEl.hidden = true;
        droppedEl.textContent = '';
        return;
      }
      droppedEl.hidden = false;
      droppedEl.textContent = `${entry.dropped} frame${entry.dropped === 1 ? '' : 's'} skipped`;
      droppedEl.title = `This browser fell behind the stream: ${entry.dropped} frames (${entry.droppedRows} samples) were not sent to it; the run itself and its CSV have every sample.`;
    },
    // The skipped frames were loaded from the store after all.
    setReloaded(dropped) {
      droppedEl.textContent = `${dropped} frames skipped live, reloaded from the store`;
    },

    // The fraction t / duration of one run.
    setProgress(entry) {
      const d = entry.duration || 0;
      const t = entry.data.lastT();
      bar.value = d > 0 ? Math.min(1, t / d) : 0;
      timeEl.textContent = d > 0 ? `t = ${t.toFixed(2)} / ${fmt(d)} s` : '';
    },
    setFraction(v) {
      bar.value = v;
    },
    clearTime() {
      bar.value = 0;
      timeEl.textContent = '';
    },
  };
}
