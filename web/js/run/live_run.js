// The run started from this page, tracked apart from what the plots show, so opening or
// overlaying stored runs does not abandon it: Stop still stops it, Run waits for it, and
// while the plots show something else #live-run-bar says "run N is running — Show" and
// GET /api/runs/{id} every second finds its end (then "run-finished", as when shown).
import { api } from '../api.js';
import { bus } from '../state.js';
import { el } from '../dom.js';
import { FINAL } from './progress.js';

// p: the run panel (run.js): p.sessions, p.controls, p.viewer.
export function createLiveRun(p) {
  const text = el('span', { class: 'live-run-text' });
  const showButton = el('button', { type: 'button', id: 'live-run-show', class: 'small', text: 'Show' });
  const bar = el('div', { id: 'live-run-bar', class: 'live-run-bar', role: 'status', hidden: true },
    el('span', { class: 'live-run-dot', 'aria-hidden': 'true' }), text, showButton);

  let live = null;  // {id, plant, spec, stopping, finished, timer, polling, gen}

  const active = () => Boolean(live && !live.finished);

  // The plots show the live run now.
  function shown() {
    const s = p.sessions.current();
    if (!active() || !s || s.closed || s.mode !== 'single') return false;
    const e = s.entries[0];
    return Boolean(e && e.own && e.id === live.id && !e.finished);
  }

  function stopPoll() {
    if (!live) return;
    if (live.timer) clearTimeout(live.timer);
    live.timer = null;
    live.polling = false;
    live.gen += 1;
  }

  function startPoll() {
    if (!live || live.polling) return;
    const me = live;
    me.polling = true;
    const gen = me.gen;
    const stale = () => me !== live || me.gen !== gen || me.finished;
    const tick = async () => {
      me.timer = null;
      if (stale()) return;
      let run = null;
      let wait = 1000;
      try {
        run = await api.run(me.id);
      } catch (e) {
        if (stale()) return;
        if (e.status === 404) {  // deleted from the history (which stops it first)
          end(me.id, null);
          return;
        }
        wait = 5000;  // the server is away: try again, less often
      }
      if (stale()) return;
      if (run && FINAL.has(run.status)) {
        end(me.id, run);
        return;
      }
      me.timer = setTimeout(tick, wait);
    };
    me.timer = setTimeout(tick, 1000);
  }

  // The bar, the poll and the buttons for where the live run is now.
  function sync() {
    const on = active();
    const inPlots = shown();
    bar.hidden = !on || inPlots;
    if (on) {
      text.textContent = `run ${live.id} is ${live.stopping ? 'stopping' : 'running'} — `;
      showButton.setAttribute('aria-label', `Show run ${live.id} in the plots`);
    }
    if (on && !inPlots) startPoll();
    else stopPoll();
    p.controls.update();
  }

  // The live run is final (run: GET /api/runs/{id}, or null when it is gone).
  function end(id, run) {
    if (!live || live.id !== id || live.finished) return;
    stopPoll();
    live.finished = true;
    live = null;
    sync();
    if (run) bus.emit('run-finished', { id, run });
    bus.emit('runs-changed', {});
  }

  showButton.addEventListener('click', () => {
    if (active()) bus.emit('open-run', { id: live.id });  // the history marks the row too
  });

  return {
    bar,
    active,
    shown,
    sync,
    end,
    // The run just started here: {id, plant, spec}.
    start(rec) {
      live = { ...rec, stopping: false, finished: false, timer: null, polling: false, gen: 0 };
    },
    // The live run's record while it goes, else null.
    get: () => (active() ? live : null),
    // The live run in the plots again: its stored samples replayed, then followed live.
    show() {
      if (!active() || shown()) return;
      p.error.clear();
      p.viewer.showOwn(live.id, live.plant, live.spec, live.stopping ? 'stopping' : 'running');
    },
  };
}
