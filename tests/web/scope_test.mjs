// The run plots as a scope (issue 13), and three plot defects, in real Chromium against a real
// server: the pole-map legend covers no pole; overlaid runs of different rigs draw each t_b
// marker only on its own rig's plot; the velocities plot's two y-axes share their zero; y
// zoom, pan, wheel and autoscale; cursors A and B with delta-t and delta-y; a signal hidden
// and shown again; PNG and SVG export; angles in degrees for display and for x0, the API
// still in radians; a live run's y zoom held while samples stream in. Every number is checked against the stored run's CSV or the geometry of
// the page, not against what the page printed before. Screenshots in
// build/web-artifacts/scope/.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import { useLab, openDashboard, screenshots, seeds, relClose, designSeesawLqr1, runFastWith } from './support.mjs';

const lab = useLab();
const shot = screenshots('scope');
const DEG = 180 / Math.PI;

// Every uPlot the page makes, in window.__uplots (a Proxy around the library's constructor,
// installed before the page's scripts run): the tests read scales and canvases through it.
async function probedPage() {
  await lab.browser.context.addInitScript(() => {
    let real;
    Object.defineProperty(window, 'uPlot', {
      configurable: true,
      get() { return real; },
      set(v) {
        real = new Proxy(v, {
          construct(t, args, nt) {
            const u = Reflect.construct(t, args, nt);
            (window.__uplots = window.__uplots || []).push(u);
            return u;
          },
        });
      },
    });
  });
  return openDashboard(lab.browser.context, lab.server.url);
}

// The stored run's samples by column name (the layout's names: the CSV's header adds units).
async function csvOf(id) {
  const text = await (await fetch(`${lab.server.url}/api/runs/${id}/samples.csv`)).text();
  const [head, ...rows] = text.trimEnd().split('\n');
  const { layout } = await (await fetch(`${lab.server.url}/api/runs/${id}`)).json();
  const names = layout.map((c) => c.name);
  assert.equal(head.split(',').length, names.length, head);
  const cols = Object.fromEntries(names.map((n) => [n, []]));
  for (const r of rows) r.split(',').forEach((v, i) => cols[names[i]].push(v === '' ? NaN : Number(v)));
  return cols;
}

const nearest = (ts, v) => ts.reduce((best, t, i) => (Math.abs(t - v) < Math.abs(ts[best] - v) ? i : best), 0);

async function waitRun(id) {
  for (let i = 0; i < 200; i += 1) {
    const run = await (await fetch(`${lab.server.url}/api/runs/${id}`)).json();
    if (run.status === 'completed') return run;
    assert.ok(!['failed', 'stopped'].includes(run.status), `run ${id}: ${run.status}`);
    await new Promise((r) => setTimeout(r, 100));
  }
  assert.fail(`run ${id} did not complete`);
}

async function postRun(spec) {
  const res = await fetch(`${lab.server.url}/api/runs`, { method: 'POST', headers: { 'Content-Type': 'application/json' }, body: JSON.stringify(spec) });
  const text = await res.text();
  assert.equal(res.status, 201, text);
  return waitRun(JSON.parse(text).id);
}

// A short fast run of the design on the page: 5 s at dt 0.01 (501 samples); resolves to
// {id, spec} (the spec as POSTed).
async function runShort(page, name, { preset = 'seed' } = {}) {
  const run = await runFastWith(page, { name, duration: 5, dt: 0.01, preset });
  await page.waitForFunction(() => Number(document.querySelector('#plots .plot[data-signal]').dataset.points) === 501);
  return run;
}

// The live uPlot of the plot `signal`: its y scales' ranges and where y = 0 is on each.
const scalesOf = (page, signal) => page.evaluate((sig) => {
  const u = window.__uplots.filter((x) => x.root.isConnected).find((x) => x.root.closest('.plot').dataset.signal === sig);
  const keys = [...new Set(u.series.slice(1).map((s) => s.scale))];
  return Object.fromEntries(keys.map((k) => [k, { min: u.scales[k].min, max: u.scales[k].max, zeroPx: u.valToPos(0, k) }]));
}, signal);

// Pixels of the plot's canvas near `hex`, in all of it or in one column (css px from the
// plotting area's left edge).
const colourCount = (page, signal, hex, column = null) => page.evaluate(([sig, h, col]) => {
  const cell = document.querySelector(`#plots .plot[data-signal="${sig}"]`);
  const canvas = cell.querySelector('canvas');
  const [R, G, B] = [1, 3, 5].map((i) => parseInt(h.slice(i, i + 2), 16));
  const ctx = canvas.getContext('2d');
  let x0 = 0;
  let w = canvas.width;
  if (col !== null) {
    const over = cell.querySelector('.u-over').getBoundingClientRect();
    const cr = canvas.getBoundingClientRect();
    const ratio = canvas.width / cr.width;
    x0 = Math.round((over.left - cr.left + col) * ratio) - 1;
    w = 3;
  }
  const img = ctx.getImageData(x0, 0, w, canvas.height).data;
  let n = 0;
  for (let i = 0; i < img.length; i += 4) {
    if (img[i + 3] > 128 && Math.abs(img[i] - R) + Math.abs(img[i + 1] - G) + Math.abs(img[i + 2] - B) < 60) n += 1;
  }
  return n;
}, [signal, hex, column]);

test('the pole-map legend covers no pole', async () => {
  const { page, problems } = await probedPage();
  await page.selectOption('#plant-select', 'seesaw');
  await page.waitForSelector('#matrix-A td');
  // Desired poles far left and high: where the legend used to sit (top left of the frame).
  await page.selectOption('#method-select', 'place');
  await page.selectOption('#domain-select', 'continuous');
  const poles = [[-12, 6], [-12, -6], [-1, 0], [-2, 0]];
  await page.fill('input[data-pole-re="0"]', '-12');
  await page.fill('input[data-pole-im="0"]', '6');
  await page.fill('input[data-pole-re="2"]', '-1');
  await page.fill('input[data-pole-im="2"]', '0');
  await page.fill('input[data-pole-re="3"]', '-2');
  await page.fill('input[data-pole-im="3"]', '0');
  await page.click('#design-button');
  await page.waitForSelector('#pole-plot .pole-closed');
  assert.equal(await page.textContent('#design-error'), '');
  const got = await page.$$eval('#pole-plot .pole-closed', (els) => els.map((e) => [Number(e.dataset.re), Number(e.dataset.im)]));
  for (const p of poles) assert.ok(got.some((q) => Math.abs(q[0] - p[0]) < 1e-6 && Math.abs(q[1] - p[1]) < 1e-6), `closed-loop pole ${p} in ${JSON.stringify(got)}`);
  await page.locator('#pole-plot').scrollIntoViewIfNeeded();
  await shot(page, 'pole-legend');
  const layout = await page.evaluate(() => {
    const box = (e) => { const r = e.getBoundingClientRect(); return { l: r.left, t: r.top, r: r.right, b: r.bottom }; };
    const legend = box(document.querySelector('#pole-plot .legend-box'));
    // A pole's mark: its circle or cross (its centre and size as drawn).
    const marks = [...document.querySelectorAll('#pole-plot .pole-open, #pole-plot .pole-closed')].map((g) => ({
      kind: g.getAttribute('class'), re: g.dataset.re, im: g.dataset.im, ...box(g.querySelector('circle, path')) }));
    return { legend, marks };
  });
  assert.equal(layout.marks.length, 8);
  for (const m of layout.marks) {
    const apart = m.r < layout.legend.l || m.l > layout.legend.r || m.b < layout.legend.t || m.t > layout.legend.b;
    assert.ok(apart, `the legend (${JSON.stringify(layout.legend)}) covers the ${m.kind} pole ${m.re} ${m.im}j at ${JSON.stringify(m)}`);
  }
  assert.deepEqual(problems, []);
});

test('overlaid runs of two rigs: each t_b marker only on its own rig\'s plot', async () => {
  const { page, problems } = await probedPage();
  const plants = await (await fetch(`${lab.server.url}/api/plants`)).json();
  const qube = (Array.isArray(plants) ? plants : plants.plants).find((p) => p.id === 'qube');
  const seesawRun = await postRun({ plant: 'seesaw', duration_s: 5, dt_s: 0.005, x0: seeds.seesaw.initial_state,
    controller: { method: 'lqr', Q_diag: seeds.seesaw.lqr[0].Q_diag, R: seeds.seesaw.lqr_R }, actuator: { saturation_v: 6 },
    realtime: false, name: 'seesaw for the overlay' });
  const qubeRun = await postRun({ plant: 'qube', duration_s: 5, dt_s: 0.005, x0: qube.presets.find((p) => p.id === 'tilt').x0,
    // The plant's default weights, Q and R scaled by the same 1e-3 (the same K): the server
    // takes R up to 1e12 and the default's is 5e12.
    controller: { method: 'lqr', Q_diag: qube.default_design.Q_diag.map((q) => q * 1e-3), R: qube.default_design.R * 1e-3 },
    realtime: false, name: 'qube for the overlay' });
  assert.ok(seesawRun.metrics.balance_time_s > 0 && qubeRun.metrics.balance_time_s > 0, 'both runs balance (both have a t_b)');
  await page.waitForSelector(`#history-table tr[data-run-id="${qubeRun.id}"]`);
  await page.check(`#history-table tr[data-run-id="${seesawRun.id}"] input.overlay-pick`);
  await page.check(`#history-table tr[data-run-id="${qubeRun.id}"] input.overlay-pick`);
  await page.click('#overlay-button');
  await page.waitForSelector('#run-status[data-status="overlay"]', { timeout: 30000 });
  await page.waitForTimeout(300);
  await page.locator('#plots').scrollIntoViewIfNeeded();
  await shot(page, 'overlay-two-rigs');
  // The colour of each run, from the overlay legend.
  const colours = await page.$$eval('#overlay-legend [data-run-id]', (els) => Object.fromEntries(els.map((e) => {
    const rgb = getComputedStyle(e.querySelector('.swatch')).backgroundColor.match(/\d+/g).map(Number);
    return [e.dataset.runId, `#${rgb.map((v) => v.toString(16).padStart(2, '0')).join('')}`];
  })));
  // The plots are the first run's; its balanced signal's plot comes first.
  const first = await page.$eval('#plots .plot[data-signal]', (e) => e.dataset.signal);
  const firstRun = first === 'theta' ? seesawRun : qubeRun;
  const otherRun = firstRun === seesawRun ? qubeRun : seesawRun;
  assert.equal(first, firstRun === seesawRun ? 'theta' : 'pendulum');
  const series = await page.$eval('#plots .plot[data-signal]', (e) => e.dataset.series);
  assert.ok(!series.split(' ').some((c) => otherRun.columns.includes(c)), `the other rig has no series on ${first}: ${series}`);
  // Its own marker, a dashed line at t_b (x range 0..5 s), is there...
  const box = await page.locator(`#plots .plot[data-signal="${first}"] .u-over`).boundingBox();
  const atTb = await colourCount(page, first, colours[firstRun.id], (firstRun.metrics.balance_time_s / 5) * box.width);
  assert.ok(atTb > 0.4 * box.height, `run ${firstRun.id}'s t_b marker at ${firstRun.metrics.balance_time_s} s: ${atTb} of ${box.height} px`);
  // ...and nothing of the other rig's colour: its t_b marker is not on this plot.
  const foreign = await colourCount(page, first, colours[otherRun.id]);
  assert.equal(foreign, 0, `${foreign} pixels of run ${otherRun.id}'s colour ${colours[otherRun.id]} (its t_b marker) on the ${first} plot`);
  assert.equal(await page.getAttribute(`#plots .plot[data-signal="${first}"]`, 'data-tb-runs'), String(firstRun.id));
  assert.deepEqual(problems, []);
});

test('the velocities plot\'s two y-axes share their zero, also when zoomed', async () => {
  const { page, problems } = await probedPage();
  await designSeesawLqr1(page);
  const { id } = await runShort(page, 'velocities');
  const csv = await csvOf(id);
  await page.locator('#plots .plot[data-signal="x_c_dot"]').scrollIntoViewIfNeeded();
  await shot(page, 'velocities');
  const s = await scalesOf(page, 'x_c_dot');
  assert.deepEqual(Object.keys(s).sort(), ['m/s', 'rad/s']);
  // Each axis still holds all of its data (the CSV's extremes of its signals).
  const holds = (sc, names) => names.every((n) => {
    const v = [...csv[n], ...(csv[`${n}_hat`] || [])].filter(Number.isFinite);
    return sc.min <= Math.min(...v) && sc.max >= Math.max(...v);
  });
  assert.ok(holds(s['m/s'], ['x_c_dot']), `m/s ${JSON.stringify(s['m/s'])}`);
  assert.ok(holds(s['rad/s'], ['theta_dot']), `rad/s ${JSON.stringify(s['rad/s'])}`);
  assert.ok(Math.abs(s['m/s'].zeroPx - s['rad/s'].zeroPx) < 0.5,
    `zero of m/s at ${s['m/s'].zeroPx} px, of rad/s at ${s['rad/s'].zeroPx} px`);
  // A y zoom and a pan keep them together.
  await page.click('.plot[data-signal="x_c_dot"] button[data-scope="zoom-in"]');
  await page.click('.plot[data-signal="x_c_dot"] button[data-scope="pan-up"]');
  const z = await scalesOf(page, 'x_c_dot');
  assert.ok(relClose(z['m/s'].max - z['m/s'].min, (s['m/s'].max - s['m/s'].min) / 2, 1e-9));
  assert.ok(Math.abs(z['m/s'].zeroPx - z['rad/s'].zeroPx) < 0.5, `zoomed: ${z['m/s'].zeroPx} vs ${z['rad/s'].zeroPx}`);
  assert.deepEqual(problems, []);
});

test('y zoom, pan, wheel, keys and autoscale on a plot', async () => {
  const { page, problems } = await probedPage();
  await designSeesawLqr1(page);
  const { id } = await runShort(page, 'zoom');
  const csv = await csvOf(id);
  const plot = '.plot[data-signal="theta"]';
  const y = async () => (await scalesOf(page, 'theta')).rad;
  const auto = await y();
  const all = [...csv.theta, ...csv.theta_hat].filter(Number.isFinite);
  assert.ok(auto.min <= Math.min(...all) && auto.max >= Math.max(...all), `autoscaled ${JSON.stringify(auto)} holds theta`);
  assert.ok(auto.min <= -1.6 * 0.05 && auto.max >= 1.6 * 0.05, 'and the balance band');
  const span = auto.max - auto.min;
  const mid = (auto.max + auto.min) / 2;

  await page.click(`${plot} button[data-scope="zoom-in"]`);
  let r = await y();
  assert.ok(relClose(r.max - r.min, span / 2, 1e-9), `zoom in halves the span: ${r.max - r.min} vs ${span}`);
  assert.ok(Math.abs((r.max + r.min) / 2 - mid) < 1e-9 * span, 'about the middle');
  await page.click(`${plot} button[data-scope="pan-up"]`);
  const p = await y();
  assert.ok(Math.abs(p.min - (r.min + 0.1 * (span / 2))) < 1e-9 * span && Math.abs(p.max - (r.max + 0.1 * (span / 2))) < 1e-9 * span, 'pan up: a tenth of the view');
  await page.click(`${plot} button[data-scope="pan-down"]`);
  await page.click(`${plot} button[data-scope="zoom-out"]`);
  r = await y();
  assert.ok(relClose(r.max - r.min, span, 1e-9), 'zoom out doubles it back');

  // Over a plot without focus the wheel leaves it alone (the panel scrolls as anywhere).
  const over = page.locator(`${plot} .u-over`);
  await over.scrollIntoViewIfNeeded();
  let box = await over.boundingBox();
  await page.evaluate(() => document.activeElement && document.activeElement.blur());
  const unfocused = await y();
  await page.mouse.move(box.x + box.width / 2, box.y + box.height / 2);
  await page.mouse.wheel(0, -100);
  await page.waitForTimeout(100);
  assert.deepEqual(await y(), unfocused, 'no zoom on a plot without focus');
  // On the focused plot the wheel zooms about the pointer: the value under it stays put.
  await over.scrollIntoViewIfNeeded();
  await over.focus();
  box = await over.boundingBox();
  // Chromium's mouse events are at whole pixels: a pointer at one.
  const py = Math.round(box.y + box.height * 0.25) - box.y;
  const before = await y();
  const valueAt = (sc) => sc.max - (py / box.height) * (sc.max - sc.min);
  await page.mouse.move(box.x + box.width / 2, box.y + py);
  await page.mouse.wheel(0, -100);
  await page.waitForTimeout(100);
  const after = await y();
  assert.ok(relClose(after.max - after.min, (before.max - before.min) / 1.25, 1e-6), `wheel: ${before.max - before.min} -> ${after.max - after.min}`);
  assert.ok(Math.abs(valueAt(after) - valueAt(before)) < 1e-6 * span, `the value under the pointer: ${valueAt(before)} -> ${valueAt(after)}`);

  // Shift+drag pans: the value under the pointer moves with it (30 px down).
  const dragFrom = await y();
  const x0 = Math.round(box.x + box.width * 0.6);
  const y0 = Math.round(box.y + box.height * 0.4);
  await page.mouse.move(x0, y0);
  await page.keyboard.down('Shift');
  await page.mouse.down();
  await page.mouse.move(x0, y0 + 15);
  await page.mouse.move(x0, y0 + 30);
  await page.mouse.up();
  await page.keyboard.up('Shift');
  const dragged = await y();
  const spanNow = dragFrom.max - dragFrom.min;
  const grabbed = dragFrom.max - ((y0 - box.y) / box.height) * spanNow;
  const underAfter = dragged.max - ((y0 + 30 - box.y) / box.height) * spanNow;
  assert.ok(relClose(dragged.max - dragged.min, spanNow, 1e-9), 'a pan keeps the span');
  assert.ok(Math.abs(underAfter - grabbed) < 1e-9 * span, `the grabbed value ${grabbed} is under the pointer after the drag: ${underAfter}`);
  assert.equal(await page.getAttribute('#cursor-a-t', 'data-value'), '', 'a Shift+drag places no cursor');

  // Keys on the focused plot: - zooms out, 0 autoscales.
  await over.focus();
  const pre = await y();
  await page.keyboard.press('-');
  const k = await y();
  assert.ok(relClose(k.max - k.min, 2 * (pre.max - pre.min), 1e-9), 'the - key zooms out');
  await shot(page, 'zoomed');
  await page.click(`${plot} button[data-scope="autoscale"]`);
  r = await y();
  assert.ok(r.min <= Math.min(...all) && r.max >= Math.max(...all), 'autoscaled again: all of theta in view');
  assert.ok(relClose(r.min, auto.min, 1e-12) && relClose(r.max, auto.max, 1e-12), 'the same range as the first autoscale');
  await page.keyboard.press('+');
  await over.focus();
  await page.keyboard.press('0');
  r = await y();
  assert.ok(relClose(r.max - r.min, span, 1e-12), 'the 0 key autoscales');
  assert.deepEqual(problems, []);
});

test('cursors A and B: delta-t and delta-y of each shown signal, in radians and in degrees', async () => {
  const { page, problems } = await probedPage();
  await designSeesawLqr1(page);
  const { id } = await runShort(page, 'cursors');
  const csv = await csvOf(id);
  assert.equal(csv.t.length, 501);
  const plot = '.plot[data-signal="theta"]';
  const over = page.locator(`${plot} .u-over`);
  await over.scrollIntoViewIfNeeded();
  const box = await over.boundingBox();
  // A click near t = 1.5 s (x range 0..5 s across the plotting area) places A at the sample
  // nearest to the time under the pointer (mouse events come at whole pixels: one whose time
  // is within a fifth of a sample step of a sample).
  let cx = Math.round(box.x + (1.5 / 5) * box.width);
  const tAt = (x) => ((x - box.x) / box.width) * 5;
  while (Math.abs(tAt(cx) - csv.t[nearest(csv.t, tAt(cx))]) > 0.002) cx += 1;
  await page.mouse.click(cx, Math.round(box.y + box.height / 2));
  const iA = nearest(csv.t, tAt(cx));
  const tA = Number(await page.getAttribute('#cursor-a-t', 'data-value'));
  assert.ok(Math.abs(tA - csv.t[iA]) < 1e-9, `A at ${tA}, sample ${iA} at ${csv.t[iA]}`);
  // B from the keyboard: b places it mid-window (2.5 s), three steps right, then ten.
  await over.focus();
  await page.keyboard.press('b');
  for (let i = 0; i < 3; i += 1) await page.keyboard.press('ArrowRight');
  await page.keyboard.press('Shift+ArrowRight');
  const iB = nearest(csv.t, 2.5) + 13;
  const tB = Number(await page.getAttribute('#cursor-b-t', 'data-value'));
  assert.ok(Math.abs(tB - csv.t[iB]) < 1e-9, `B at ${tB}, sample ${iB} at ${csv.t[iB]}`);
  const dt = Number(await page.getAttribute('#cursor-dt', 'data-value'));
  assert.ok(Math.abs(dt - (csv.t[iB] - csv.t[iA])) < 1e-9, `delta-t ${dt}`);
  assert.ok(relClose(Number(await page.getAttribute('#cursor-f', 'data-value')), 1 / (csv.t[iB] - csv.t[iA]), 1e-9), '1/delta-t');
  await shot(page, 'cursors');

  const readout = (signal, series) => page.$eval(`.plot[data-signal="${signal}"] .scope-readout tr[data-series="${series}"]`,
    (tr) => Object.fromEntries([...tr.querySelectorAll('td[data-col]')].map((td) => [td.dataset.col, Number(td.dataset.value)])));
  const expect = async (signal, series, factor) => {
    const r = await readout(signal, series);
    const a = csv[series][iA] * factor;
    const b = csv[series][iB] * factor;
    const tol = (v) => 1e-9 * Math.max(1, Math.abs(v));
    assert.ok(Math.abs(r.a - a) < tol(a), `${series} at A: ${r.a} vs ${a}`);
    assert.ok(Math.abs(r.b - b) < tol(b), `${series} at B: ${r.b} vs ${b}`);
    assert.ok(Math.abs(r.dy - (b - a)) < tol(b - a), `${series} delta-y: ${r.dy} vs ${b - a}`);
  };
  await expect('theta', 'theta', 1);
  await expect('x_c_dot', 'x_c_dot', 1);
  await expect('x_c_dot', 'theta_dot', 1);
  await expect('x_c', 'x_c', 1);
  await expect('u', 'u', 1);
  // A run's cursors are the same on every plot: the readouts name one time for all.
  const rows = await page.$$eval('.scope-readout tr[data-series]', (trs) => trs.length);
  assert.ok(rows >= 5, `${rows} readout rows`);

  // Degrees: the angle signals' readouts are the radian values times 180/pi; x_c stays in m.
  await page.selectOption('#angle-unit', 'deg');
  await page.waitForFunction(() => /\(deg\)/.test(document.querySelector('#plots .plot[data-signal="theta"]').getAttribute('aria-label')));
  await expect('theta', 'theta', DEG);
  await expect('x_c_dot', 'theta_dot', DEG);
  await expect('x_c_dot', 'x_c_dot', 1);
  await expect('x_c', 'x_c', 1);
  const th = await scalesOf(page, 'theta');
  assert.deepEqual(Object.keys(th), ['deg'], 'the theta axis is in degrees');
  const csvMax = Math.max(...csv.theta) * DEG;
  assert.ok(th.deg.max >= csvMax && th.deg.max < csvMax * 1.5, `theta axis up to ${th.deg.max} deg, theta at most ${csvMax} deg`);
  await shot(page, 'cursors-degrees');
  // Delete clears them.
  await over.focus();
  await page.keyboard.press('Delete');
  assert.equal(await page.getAttribute('#cursor-a-t', 'data-value'), '');
  assert.equal(await page.locator(`${plot} .scope-readout`).isHidden(), true);
  await page.selectOption('#angle-unit', 'rad');
  assert.deepEqual(problems, []);
});

test('the start state in degrees; the run still gets radians', async () => {
  const { page, problems } = await probedPage();
  await designSeesawLqr1(page);
  await page.selectOption('#angle-unit', 'deg');
  await page.click('#x0-preset-seed');
  const x0 = seeds.seesaw.initial_state;
  assert.match(await page.textContent('label[for="x0-input-1"]'), /theta \(deg\)/);
  assert.match(await page.textContent('label[for="x0-input-0"]'), /x_c \(m\)/);
  assert.ok(relClose(Number(await page.inputValue('#x0-input-1')), x0[1] * DEG, 1e-11), 'theta shown in degrees (to 12 digits)');
  assert.equal(Number(await page.inputValue('#x0-input-0')), x0[0], 'x_c in metres, as it was');
  // The preset as it is: the API gets its exact radians.
  let { spec } = await runShort(page, 'preset in degrees');
  assert.deepEqual(spec.x0, x0);
  // 10 degrees typed: 10 pi / 180 rad sent.
  await page.fill('#x0-input-1', '10');
  await page.fill('#x0-input-3', '-20');
  ({ spec } = await runShort(page, 'ten degrees', { preset: null }));
  assert.ok(relClose(spec.x0[1], 10 / DEG, 1e-12), `x0[1] = ${spec.x0[1]} rad`);
  assert.ok(relClose(spec.x0[3], -20 / DEG, 1e-12), `x0[3] = ${spec.x0[3]} rad/s`);
  assert.equal(spec.x0[0], x0[0]);
  // Back in radians the inputs show radians.
  await page.selectOption('#angle-unit', 'rad');
  assert.ok(relClose(Number(await page.inputValue('#x0-input-1')), 10 / DEG, 1e-12));
  assert.match(await page.textContent('label[for="x0-input-1"]'), /theta \(rad\)/);
  assert.deepEqual(problems, []);
});

test('a signal hidden and shown again (checkbox and legend), and PNG and SVG export', async () => {
  const { page, problems } = await probedPage();
  await designSeesawLqr1(page);
  const { id } = await runShort(page, 'export');
  const csv = await csvOf(id);
  const vel = '.plot[data-signal="x_c_dot"]';
  await page.locator(vel).scrollIntoViewIfNeeded();
  // x_c_dot and its estimate are red (#b3261e), theta_dot's blue.
  const red = '#b3261e';
  assert.ok(await colourCount(page, 'x_c_dot', red) > 50, 'x_c_dot drawn');
  await page.uncheck(`${vel} input[data-toggle="x_c_dot"]`);
  await page.uncheck(`${vel} input[data-toggle="x_c_dot_hat"]`);
  await page.waitForTimeout(100);
  assert.equal(await colourCount(page, 'x_c_dot', red), 0, 'x_c_dot and its estimate hidden: no red left');
  assert.ok(await colourCount(page, 'x_c_dot', '#0b57d0') > 50, 'theta_dot still drawn');
  const shownSvg = async (signal) => {
    const download = page.waitForEvent('download');
    await page.click(`.plot[data-signal="${signal}"] button[data-scope="svg"]`);
    const d = await download;
    return { name: d.suggestedFilename(), text: readFileSync(await d.path(), 'utf8') };
  };
  const hiddenSvg = await shownSvg('x_c_dot');
  const inSvg = (text) => page.evaluate((t) => {
    const doc = new DOMParser().parseFromString(t, 'image/svg+xml');
    return [...doc.querySelectorAll('g[data-series]')].map((g) => g.getAttribute('data-series'));
  }, text);
  assert.deepEqual(await inSvg(hiddenSvg.text), ['theta_dot', 'theta_dot_hat'], 'the SVG has the shown series only');
  await shot(page, 'hidden');
  // uPlot's own legend shows it again; the checkbox follows.
  await page.click(`${vel} .u-legend .u-series:has-text("x_c_dot") >> nth=0`);
  await page.waitForTimeout(100);
  assert.equal(await page.isChecked(`${vel} input[data-toggle="x_c_dot"]`), true, 'the legend and the checkbox agree');
  assert.ok(await colourCount(page, 'x_c_dot', red) > 50, 'x_c_dot drawn again');

  // PNG: the canvas as it is, its size in the file's header.
  const canvas = await page.$eval('.plot[data-signal="theta"] canvas', (c) => ({ w: c.width, h: c.height }));
  const download = page.waitForEvent('download');
  await page.click('.plot[data-signal="theta"] button[data-scope="png"]');
  const png = await download;
  assert.match(png.suggestedFilename(), new RegExp(`run-${id}-theta\\.png$`));
  const bytes = readFileSync(await png.path());
  assert.deepEqual([...bytes.subarray(0, 8)], [137, 80, 78, 71, 13, 10, 26, 10], 'a PNG signature');
  assert.equal(bytes.subarray(12, 16).toString('latin1'), 'IHDR');
  assert.deepEqual([bytes.readUInt32BE(16), bytes.readUInt32BE(20)], [canvas.w, canvas.h], 'the PNG has the canvas size');
  const decoded = await page.evaluate(async (b64) => {
    const img = new Image();
    img.src = `data:image/png;base64,${b64}`;
    await img.decode();
    return [img.naturalWidth, img.naturalHeight];
  }, bytes.toString('base64'));
  assert.deepEqual(decoded, [canvas.w, canvas.h], 'and decodes at that size');

  // SVG of theta: vectors from the data (no bitmap), one point per sample, at t and theta.
  const svg = await shownSvg('theta');
  assert.match(svg.name, new RegExp(`run-${id}-theta\\.svg$`));
  assert.ok(!/<image\b/.test(svg.text) && !/data:image/.test(svg.text), 'no embedded bitmap');
  const parsed = await page.evaluate((t) => {
    const doc = new DOMParser().parseFromString(t, 'image/svg+xml');
    const root = doc.documentElement;
    const pts = (name) => [...doc.querySelectorAll(`g[data-series="${name}"] polyline`)]
      .flatMap((pl) => pl.getAttribute('points').trim().split(/\s+/).map((p) => p.split(',').map(Number)));
    return {
      root: root.nodeName, error: doc.querySelector('parsererror') !== null,
      area: ['left', 'top', 'width', 'height'].map((k) => Number(root.getAttribute(`data-plot-${k}`))),
      theta: pts('theta'), texts: [...doc.querySelectorAll('text')].map((e) => e.textContent),
      ticksX: doc.querySelectorAll('text.tick-x').length, ticksY: doc.querySelectorAll('text.tick-y0').length,
    };
  }, svg.text);
  assert.equal(parsed.root, 'svg');
  assert.equal(parsed.error, false);
  assert.equal(parsed.theta.length, csv.t.length, `${parsed.theta.length} points for ${csv.t.length} samples`);
  assert.ok(parsed.texts.includes('t (s)') && parsed.texts.includes('theta (rad)'), `axis labels in ${parsed.texts.join('|')}`);
  assert.ok(parsed.texts.some((t) => /theta — balanced signal/.test(t)), 'the title');
  assert.ok(parsed.ticksX >= 3 && parsed.ticksY >= 3, `ticks: ${parsed.ticksX} x, ${parsed.ticksY} y`);
  // x = left + t / 5 s * width (the time window is 0..5 s); y affine in theta.
  const [left, , width] = parsed.area;
  const n = csv.t.length - 1;
  const k0 = csv.theta.indexOf(Math.max(...csv.theta));
  const k1 = csv.theta.indexOf(Math.min(...csv.theta));
  for (const k of [0, 50, 137, 250, 400, n]) {
    assert.ok(Math.abs(parsed.theta[k][0] - (left + (csv.t[k] / 5) * width)) < 0.011, `point ${k}: x ${parsed.theta[k][0]} for t ${csv.t[k]}`);
    const yk = parsed.theta[k0][1] + ((csv.theta[k] - csv.theta[k0]) / (csv.theta[k1] - csv.theta[k0])) * (parsed.theta[k1][1] - parsed.theta[k0][1]);
    assert.ok(Math.abs(parsed.theta[k][1] - yk) < 0.02, `point ${k}: y ${parsed.theta[k][1]}, theta ${csv.theta[k]} maps to ${yk}`);
  }
  // In degrees the SVG's axis says so, and its y ticks are degrees: the axis spans the
  // radian data times 180/pi.
  await page.selectOption('#angle-unit', 'deg');
  const deg = await shownSvg('theta');
  const degTexts = await page.evaluate((t) => {
    const doc = new DOMParser().parseFromString(t, 'image/svg+xml');
    return { labels: [...doc.querySelectorAll('text.axis-label')].map((e) => e.textContent),
      ticks: [...doc.querySelectorAll('text.tick-y0')].map((e) => Number(e.textContent)),
      n: [...doc.querySelectorAll('g[data-series="theta"] polyline')].reduce((a, pl) => a + pl.getAttribute('points').trim().split(/\s+/).length, 0) };
  }, deg.text);
  assert.ok(degTexts.labels.includes('theta (deg)'), `labels ${degTexts.labels}`);
  assert.equal(degTexts.n, csv.t.length);
  assert.ok(Math.max(...degTexts.ticks) >= 0.5 * Math.max(...csv.theta) * DEG, `degree ticks up to ${Math.max(...degTexts.ticks)}, theta up to ${Math.max(...csv.theta) * DEG} deg`);
  await page.selectOption('#angle-unit', 'rad');
  assert.deepEqual(problems, []);
});

test('the scope on a live run: a y zoom holds while samples stream in, a cursor reads the stored samples', async () => {
  const { page, problems } = await probedPage();
  await designSeesawLqr1(page);
  if (!(await page.isChecked('#realtime-checkbox'))) await page.check('#realtime-checkbox');
  await page.fill('#duration-input', '4');
  await page.fill('#dt-input', '0.002');
  await page.click('#x0-preset-seed');
  await page.fill('#run-name', 'live scope');
  const created = page.waitForResponse((r) => r.url().endsWith('/api/runs') && r.request().method() === 'POST');
  await page.click('#run-button');
  const { id } = await (await created).json();
  const points = () => page.$eval('#plots .plot[data-signal="theta"]', (e) => Number(e.dataset.points));
  await page.waitForFunction(() => Number(document.querySelector('#plots .plot[data-signal="theta"]').dataset.points) > 200);
  await page.click('.plot[data-signal="theta"] button[data-scope="zoom-in"]');
  const held = (await scalesOf(page, 'theta')).rad;
  const n0 = await points();
  // The cursor A at the window's middle (2 s of 0..4 s), placed while the run goes.
  const over = page.locator('.plot[data-signal="theta"] .u-over');
  await over.focus();
  await page.keyboard.press('a');
  await page.waitForTimeout(800);
  const n1 = await points();
  assert.ok(n1 > n0 + 100, `still streaming: ${n0} -> ${n1} samples`);
  assert.equal(await page.getAttribute('#run-status', 'data-status'), 'running');
  assert.deepEqual((await scalesOf(page, 'theta')).rad, held, 'the zoomed y range holds while samples arrive');
  await shot(page, 'live-zoomed');
  await page.waitForSelector('#run-status[data-status="completed"]', { timeout: 30000 });
  await page.waitForFunction(() => Number(document.querySelector('#plots .plot[data-signal="theta"]').dataset.points) === 2001);
  const csv = await csvOf(id);
  const tA = Number(await page.getAttribute('#cursor-a-t', 'data-value'));
  const iA = nearest(csv.t, tA);
  assert.ok(Math.abs(csv.t[iA] - tA) < 1e-9, `A at a stored sample time: ${tA}`);
  assert.ok(tA <= 2 + 1e-9, `A at the middle of the window or the last sample then: ${tA}`);
  const a = Number(await page.getAttribute('.plot[data-signal="theta"] .scope-readout tr[data-series="theta"] td[data-col="a"]', 'data-value'));
  assert.ok(Math.abs(a - csv.theta[iA]) < 1e-12 + 1e-9 * Math.abs(csv.theta[iA]), `theta at A: ${a} vs ${csv.theta[iA]}`);
  assert.deepEqual(problems, []);
});
