// What the run panel shows for one run: started here (own) or opened from the history
// ("open-run"). Its samples stream into the plots (stream.js), then, once it is final, its
// stored record fills the metrics panel; frames skipped while following live are replayed
// from the store, and a stream lost before the end waits for the stored run to be final.
import { api } from '../api.js';
import { bus } from '../state.js';
import { RunData, signalGroups, plottedColumns, estimateFallback, PALETTE } from '../plots.js';
import { renderMetrics, renderEmpty } from '../metrics.js';
import { FINAL } from './progress.js';
import { follow, replayAll } from './stream.js';
import { rolesOf, plantFor } from './layout.js';

const DEFAULT_BAND = 0.05;  // fulcrum metrics --band default (rad)

// A run as the plots hold it. run: GET /api/runs/{id} (null for a run started here);
// groups: the plot groups (an overlay passes the first run's to all). Its data keeps the
// estimates of the plotted states too, which draw a state the run has no values for
// (estimateFallback: a hardware run's states).
export function newEntry(id, plant, spec, run, color = PALETTE[0], groups = null) {
  const g = groups || signalGroups(plant, rolesOf(run, plant), { estimates: true });
  const plotted = plottedColumns(g);
  const estimates = rolesOf(run, plant).estimates.map((c) => c.name)
    .filter((n) => plotted.includes(n.replace(/_hat$/, '')) && !plotted.includes(n));
  const cols = [...plotted, ...estimates].filter((c) => !run || !run.columns || run.columns.includes(c));
  return {
    id, plant, spec: spec || (run && run.spec) || {}, run: run || null, color,
    label: `#${id}`,
    layout: (run && Array.isArray(run.layout) && run.layout) || null,
    data: new RunData(cols),
    tb: run && run.metrics && typeof run.metrics.balance_time_s === 'number' ? run.metrics.balance_time_s : null,
    duration: (spec && spec.duration_s) || (run && run.spec && run.spec.duration_s) || 0,
    dropped: 0, droppedRows: 0, doneMsg: null, finished: false, live: false, stopping: false, own: false,
    groups: g, fallback: new Map(), fallbackSeen: false,
  };
}

// Whether the states `entry` is drawn from the estimates of changed (decided on its first
// rows, checked again on all of them at the end).
export function updateFallback(entry) {
  const fb = estimateFallback(entry.groups, entry.data);
  const same = fb.size === entry.fallback.size && [...fb].every(([k, v]) => entry.fallback.get(k) === v);
  entry.fallback = fb;
  return !same;
}

// p: the run panel (run.js).
export function createViewer(p) {
  // The shown run when it is running (opened from the history while it goes, or our own).
  function shownLiveEntry() {
    const s = p.sessions.current();
    const e = s && s.mode === 'single' ? s.entries[0] : null;
    return e && !e.finished && e.live ? e : null;
  }

  function showSingle(session, entry, { own, storedStatus }) {
    session.entries = [entry];
    p.hideLegend();
    p.progress.setDropped(null);
    const band = entry.run && entry.run.metrics && entry.run.metrics.band > 0 ? entry.run.metrics.band
      : (entry.spec.metrics && entry.spec.metrics.band) || DEFAULT_BAND;
    p.plots.show({ groups: entry.groups, runs: [entry], xMax: entry.duration, band });
    p.progress.setProgress(entry);
    p.progress.setRunLabel(entry.id, (entry.run && entry.run.name) || entry.spec.name);
    entry.live = own || storedStatus === 'running' || storedStatus === 'queued';
    if (entry.run && FINAL.has(entry.run.status)) {
      renderMetrics(p.metricsEl, { run: entry.run, metrics: entry.run.metrics, plant: entry.plant, data: entry.data });
      p.progress.setStatus('loading', 'Loading samples…');
    } else {
      renderEmpty(p.metricsEl, 'The metrics appear when the run ends.');
      p.progress.setStatus(storedStatus || 'running');
    }
    p.live.sync();
    follow(session, entry, {
      // A run started here learns its columns from its first frame: the plots follow them
      // (drawn anew once that frame's rows are in, below).
      layout: (e) => {
        if (e.data.n) return;
        const g = signalGroups(e.plant, rolesOf(e, e.plant), { estimates: true });
        const cols = plottedColumns(g);
        if (cols.join(',') === ['t', ...e.data.names].join(',')) return;
        e.groups = g;
        e.data = new RunData(cols);
        e.reshow = true;
      },
      samples: (e) => {
        p.progress.setProgress(e);
        // The first rows say which states have no values (drawn from their estimates).
        if (!e.fallbackSeen && e.data.n) {
          e.fallbackSeen = true;
          if (updateFallback(e)) e.reshow = true;
        }
        if (e.reshow) {
          e.reshow = false;
          p.plots.show({ groups: e.groups, runs: [e], xMax: e.duration, band: p.plots.band });
        } else {
          p.plots.schedule();
        }
      },
      dropped: (e) => p.progress.setDropped(e),
      done: (e, msg) => finish(session, e, msg.status, msg.metrics),
      lost: (e) => lost(session, e),
    });
  }

  async function finish(session, entry, status, metrics) {
    if (entry.tb === null && metrics && typeof metrics.balance_time_s === 'number') entry.tb = metrics.balance_time_s;
    if (metrics && metrics.band > 0) p.plots.band = metrics.band;
    p.plots.drawNow();
    p.progress.setProgress(entry);
    if (status === 'completed') p.progress.setFraction(1);
    const wasLive = entry.live;
    let run = entry.run;
    if (wasLive || !run || !FINAL.has(run.status)) {
      try {
        run = await api.run(entry.id);
      } catch (e) {
        run = { ...(entry.run || {}), id: entry.id, status, metrics, name: entry.spec.name };
        if (!session.closed) p.error.show(e, `Run ${entry.id} ended, but its record could not be read: `);
      }
    }
    if (session.closed) return;
    // Frames skipped while following live: the stored run has them all, replayed at our pace.
    if (run && typeof run.samples === 'number' && entry.data.n < run.samples) {
      p.progress.setStatus(p.progress.status(), `Loading the ${run.samples - entry.data.n} skipped samples…`);
      const full = await replayAll(session, entry);
      if (session.closed) return;
      if (full) {
        entry.data = full;
        p.plots.drawNow();
        p.progress.setProgress(entry);
        if (entry.dropped) p.progress.setReloaded(entry.dropped);
      }
    }
    if (updateFallback(entry)) p.plots.show({ groups: entry.groups, runs: [entry], xMax: entry.duration, band: p.plots.band });
    entry.run = run;
    entry.finished = true;
    entry.live = false;
    renderMetrics(p.metricsEl, { run, metrics: run.metrics || metrics, plant: entry.plant, data: entry.data });
    p.progress.setRunLabel(entry.id, run.name);
    const final = run.status && FINAL.has(run.status) ? run.status : status || 'completed';
    if (final === 'failed' && run.error) p.error.text(`Run ${entry.id} failed: ${run.error}`);
    p.progress.setStatus(final);
    p.progress.setVerdict((run.metrics || metrics || {}).verdict || null);
    p.controls.update();
    if (entry.own) {
      p.live.end(entry.id, run);
    } else if (wasLive) {
      bus.emit('run-finished', { id: entry.id, run });
      bus.emit('runs-changed', {});
    }
  }

  // The stream closed before "done": wait for the stored run to be final.
  async function lost(session, entry) {
    if (session.closed) return;
    p.progress.setStatus(p.progress.status(), 'Stream closed: waiting for the run to end…');
    const poll = async () => {
      if (session.closed) return;
      let run = null;
      try {
        run = await api.run(entry.id);
      } catch (e) {
        if (!session.closed) {
          p.error.show(e, `Lost run ${entry.id}: `);
          p.progress.setStatus('error', 'Stream lost');
          entry.live = false;
          // Our own run: no longer followed here, so watched in the background.
          entry.own = false;
          p.live.sync();
        }
        return;
      }
      if (session.closed) return;
      if (FINAL.has(run.status)) {
        finish(session, entry, run.status, run.metrics);
      } else {
        session.timers.push(setTimeout(poll, 1000));
      }
    };
    poll();
  }

  // A run started here (or the live one shown again): followed from its first sample.
  function showOwn(id, plant, spec, storedStatus) {
    const session = p.sessions.open('single');
    const entry = newEntry(id, plant, spec, null);
    entry.own = true;
    showSingle(session, entry, { own: true, storedStatus });
  }

  bus.on('open-run', async (d) => {
    const id = d && Number(d.id);
    if (!Number.isFinite(id)) return;
    const live = p.live.get();
    if (live && id === live.id) {
      p.live.show();
      return;
    }
    p.error.clear();
    const session = p.sessions.open('single');
    p.controls.update();
    p.progress.setStatus('loading', `Loading run ${id}…`);
    p.progress.setRunLabel(id, '');
    let run;
    try {
      run = await api.run(id);
    } catch (e) {
      if (session.closed) return;
      p.error.show(e, `Open run ${id}: `);
      p.progress.setStatus('error', 'Not loaded');
      return;
    }
    if (session.closed) return;
    showSingle(session, newEntry(id, plantFor(run), run.spec, run), { own: false, storedStatus: run.status });
  });

  return { shownLiveEntry, showOwn };
}
