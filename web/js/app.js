// Boots the dashboard: checks the server, loads the plants, then hands each panel its section.
import { api } from './api.js';
import { state, bus } from './state.js';
import { initDesign } from './design.js';
import { initRun } from './run.js';
import { initHistory } from './history.js';

async function boot() {
  const status = document.getElementById('server-status');
  try {
    const h = await api.health();
    status.textContent = `server ${h.status}, version ${h.version}`;
    status.className = 'ok';
  } catch (e) {
    status.textContent = `server not reachable: ${e.message}`;
    status.className = 'bad';
    return;
  }
  state.plants = await api.plants();
  initRun(document.getElementById('run-panel'));
  initHistory(document.getElementById('history-panel'));
  await initDesign(document.getElementById('design-panel'));
  document.body.dataset.ready = 'true';  // the end-to-end tests wait for this
}

window.addEventListener('error', (e) => {
  const status = document.getElementById('server-status');
  if (status) {
    status.textContent = `dashboard error: ${e.message}`;
    status.className = 'bad';
  }
});

boot();
export { bus };
