// Several stored runs on the same axes ("overlay" from the history): one colour per run,
// #overlay-legend naming them, a comparison table in the metrics panel, each run streamed
// (and its skipped frames replayed) until all are final.
import { api } from '../api.js';
import { bus } from '../state.js';
import { el } from '../dom.js';
import { signalGroups, PALETTE } from '../plots.js';
import { renderOverlaySummary } from '../metrics.js';
import { FINAL } from './progress.js';
import { follow, replayAll } from './stream.js';
import { rolesOf, plantFor } from './layout.js';
import { newEntry, updateFallback } from './viewer.js';

const DEFAULT_BAND = 0.05;  // fulcrum metrics --band default (rad)

// p: the run panel (run.js).
export function initOverlay(p) {
  const legend = el('div', { id: 'overlay-legend', class: 'overlay-legend', hidden: true, 'aria-label': 'Overlaid runs' });

  function showLegend(entries, plant) {
    legend.replaceChildren(el('span', { class: 'legend-title', text: `Overlay of ${entries.length} runs` }));
    for (const e of entries) {
      const other = e.plant.id !== plant.id ? ` (${e.plant.id}: only the shared signals)` : '';
      legend.append(el('span', { class: 'legend-item', 'data-run-id': String(e.id), title: `run ${e.id}: ${e.run.name || 'unnamed'}${other}` },
        el('span', { class: 'swatch', style: `background:${e.color}`, 'aria-hidden': 'true' }),
        el('span', { class: 'legend-id', text: `#${e.id}` }),
        el('span', { class: 'legend-name', text: `${e.run.name || 'unnamed'}${other}` })));
    }
    legend.hidden = false;
  }

  bus.on('overlay', async (d) => {
    const ids = d && Array.isArray(d.ids) ? [...new Set(d.ids.map(Number).filter(Number.isFinite))] : [];
    if (!ids.length) return;
    p.error.clear();
    const session = p.sessions.open('overlay');
    p.controls.update();
    p.progress.setStatus('loading', `Loading ${ids.length} run${ids.length === 1 ? '' : 's'}…`);
    p.progress.setRunLabel(null);
    p.progress.setDropped(null);
    p.progress.clearTime();
    const got = await Promise.all(ids.map((id) => api.run(id).then((run) => ({ id, run }), (error) => ({ id, error }))));
    if (session.closed) return;
    const bad = got.filter((g) => g.error);
    if (bad.length) p.error.text(`Not overlaid: ${bad.map((g) => `run ${g.id} (${g.error.message})`).join('; ')}`);
    const ok = got.filter((g) => g.run);
    if (!ok.length) {
      p.progress.setStatus('error', 'Nothing to overlay');
      return;
    }
    const plant = plantFor(ok[0].run);
    const groups = signalGroups(plant, rolesOf(ok[0].run, plant));
    const entries = ok.map((g, i) => newEntry(g.id, plantFor(g.run), g.run.spec, g.run, PALETTE[i % PALETTE.length], groups));
    session.entries = entries;
    const xMax = Math.max(...entries.map((e) => e.duration || 0));
    const band = ok[0].run.metrics && ok[0].run.metrics.band > 0 ? ok[0].run.metrics.band : DEFAULT_BAND;
    p.plots.show({ groups, runs: entries, xMax, band });
    showLegend(entries, plant);

    const summary = () => renderOverlaySummary(p.metricsEl, entries.map((e) => {
      const stored = e.run && FINAL.has(e.run.status);
      return {
        id: e.id, run: e.run, color: e.color, data: e.data,
        metrics: stored ? e.run.metrics || null : (e.doneMsg && e.doneMsg.metrics) || null,
        status: stored ? e.run.status : (e.run && e.run.status) || 'loading',
      };
    }));
    summary();
    const totalDuration = entries.reduce((s, e) => s + (e.duration || 0), 0);
    const onProgress = () => {
      const t = entries.reduce((s, e) => s + e.data.lastT(), 0);
      p.progress.setFraction(totalDuration > 0 ? Math.min(1, t / totalDuration) : 0);
    };
    const dropTotals = () => ({ dropped: entries.reduce((s, x) => s + x.dropped, 0), droppedRows: entries.reduce((s, x) => s + x.droppedRows, 0) });
    const settle = async (e, msg) => {
      if (!(e.run && FINAL.has(e.run.status))) {
        try {
          e.run = await api.run(e.id);
        } catch {
          if (msg) e.run = { ...e.run, status: msg.status, metrics: msg.metrics };
        }
      }
      if (session.closed) return;
      // Frames skipped while following live (as for one run): the stored run has them all.
      if (e.run && FINAL.has(e.run.status) && typeof e.run.samples === 'number' && e.data.n < e.run.samples) {
        p.progress.setStatus(p.progress.status(), `Loading the ${e.run.samples - e.data.n} skipped samples of run ${e.id}…`);
        const full = await replayAll(session, e);
        if (session.closed) return;
        if (full) {
          e.data = full;
          e.reloaded = true;
        }
      }
      e.finished = true;
      if (updateFallback(e)) p.plots.show({ groups, runs: entries, xMax, band });
      if (e.tb === null && e.run && e.run.metrics && typeof e.run.metrics.balance_time_s === 'number') e.tb = e.run.metrics.balance_time_s;
      p.plots.drawNow();
      onProgress();
      summary();
      if (entries.every((x) => x.finished)) {
        p.progress.setFraction(1);
        const totals = dropTotals();
        p.progress.setStatus('overlay', `${entries.length} runs overlaid`);
        if (totals.dropped) {
          p.progress.setDropped(totals);
          if (entries.every((x) => !x.dropped || x.reloaded)) p.progress.setReloaded(totals.dropped);
        }
      }
    };
    for (const e of entries) {
      follow(session, e, {
        samples: (x) => {
          onProgress();
          if (!x.fallbackSeen && x.data.n) {
            x.fallbackSeen = true;
            if (updateFallback(x)) p.plots.show({ groups, runs: entries, xMax, band });
          }
          p.plots.schedule();
        },
        dropped: () => p.progress.setDropped(dropTotals()),
        done: (x, msg) => settle(x, msg),
        lost: (x) => settle(x, null),
      });
    }
  });

  return {
    legend,
    hide() {
      legend.hidden = true;
      legend.replaceChildren();
    },
  };
}
