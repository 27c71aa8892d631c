// The design panel's input handling in real headless Chromium against a real server: pole
// lists written as the panel displays them (spaces around the sign, ±), strict decimal
// numbers, blank K entries, state.paramsReady() for the Run panel, a design answer that
// arrives after the editor changed, and a plant that fails to load. Screenshots in
// build/web-artifacts/design-input/.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { useLab, openDashboard, screenshots } from './support.mjs';

const lab = useLab();
let shot;

// openDashboard fails a test on console errors; the 500 this file provokes on purpose logs one.
const INJECTED_500 = 'console: Failed to load resource: the server responded with a status of 500 (Internal Server Error)';

async function open() {
  if (!shot) shot = screenshots('design-input');
  const { page, problems } = await openDashboard(lab.browser.context, lab.server.url);
  await page.waitForSelector('#matrix-A td');
  return { page, problems };
}

// state.controllerSpec() in the page: {ok, spec} or {ok: false, field, message}.
function controllerSpec(page) {
  return page.evaluate(async () => {
    const { state } = await import('/js/state.js');
    try {
      return { ok: true, spec: state.controllerSpec() };
    } catch (e) {
      return { ok: false, field: e.field, message: e.message };
    }
  });
}

function paramsReady(page) {
  return page.evaluate(async () => (await import('/js/state.js')).state.paramsReady());
}

async function design(page) {
  await page.click('#design-button');
  await page.waitForFunction(() => !document.getElementById('design-button').disabled);
  return (await page.textContent('#design-error')).trim();
}

test('pole lists as the panel shows them: spaces around the sign, ± for a pair', async () => {
  const { page, problems } = await open();
  await page.selectOption('#plant-select', 'seesaw');
  await page.selectOption('#estimator-select', 'luenberger');

  const expected = [[-30, 5], [-30, -5], -50, -60];
  for (const text of ['-30 + 5j, -30 - 5j, -50, -60', '-30 ± 5j, -50; -60', '-30+5j, -30-5j, -50, -60', '-30 ±5j -50 -60']) {
    await page.fill('#est-poles', text);
    const r = await controllerSpec(page);
    assert.equal(r.ok, true, `${text}: ${r.message}`);
    assert.deepEqual(r.spec.estimator, { type: 'luenberger', poles: expected }, text);
  }

  // The open-loop poles exactly as the model summary lists them (formatPole: "-1.702 - 1.153j").
  const shown = await page.$$eval('#open-loop-poles li', (els) => els.map((e) => e.textContent.trim()));
  assert.ok(shown.some((t) => /\d [+-] \d.*j$/.test(t)), `a complex pole is shown: ${shown}`);
  await page.fill('#est-poles', shown.join(', '));
  const r = await controllerSpec(page);
  assert.equal(r.ok, true, r.message);
  const data = await page.$$eval('#open-loop-poles li', (els) => els.map((e) => [Number(e.dataset.re), Number(e.dataset.im)]));
  assert.equal(r.spec.estimator.poles.length, data.length);
  r.spec.estimator.poles.forEach((p, k) => {
    const [re, im] = Array.isArray(p) ? p : [p, 0];
    assert.ok(Math.abs(re - data[k][0]) <= 1e-3 * Math.abs(data[k][0]) + 1e-9, `pole ${k}: ${p} vs ${data[k]}`);
    assert.ok(Math.abs(im - data[k][1]) <= 1e-3 * Math.abs(data[k][1]) + 1e-9, `pole ${k}: ${p} vs ${data[k]}`);
  });

  // Not a pole: a clear message naming the field, the input marked.
  for (const bad of ['-30 + 5k, -50, -60, -70', '-30 +, -50, -60, -70', '0x10, -50, -60, -70']) {
    await page.fill('#est-poles', bad);
    const e = await controllerSpec(page);
    assert.equal(e.ok, false, bad);
    assert.equal(e.field, 'controller.estimator.poles', bad);
    assert.match(e.message, /is not a number/, bad);
    assert.equal(await page.getAttribute('#est-poles', 'aria-invalid'), 'true');
  }
  await shot(page, 'bad-observer-poles');

  // The Kalman lists are real: separators as above, a complex entry refused.
  await page.selectOption('#estimator-select', 'kalman');
  await page.fill('#est-qn', '1e-6 1e-6, 1e-4; 1e-4');
  await page.fill('#est-rn', '');
  let k = await controllerSpec(page);
  assert.equal(k.ok, true, k.message);
  assert.deepEqual(k.spec.estimator, { type: 'kalman', Qn_diag: [1e-6, 1e-6, 1e-4, 1e-4] });
  await page.fill('#est-qn', '1 + 2j, 1, 1, 1');
  k = await controllerSpec(page);
  assert.equal(k.ok, false);
  assert.equal(k.field, 'controller.estimator.Qn_diag');

  await page.fill('#est-qn', '');
  await page.selectOption('#estimator-select', 'high_pass');
  assert.deepEqual(problems, []);
});

test('strict decimal numbers: a decimal comma, hex, binary and Infinity are refused; blank K is 0', async () => {
  const { page, problems } = await open();
  await page.selectOption('#plant-select', 'seesaw');
  await page.selectOption('#method-select', 'lqr');
  await page.selectOption('#domain-select', 'continuous');

  await page.fill('input[data-q="0,0"]', '1,5');
  let err = await design(page);
  assert.match(err, /Q at row 1, column 1/);
  assert.match(err, /use "\." as the decimal point/);
  assert.equal(await page.getAttribute('input[data-q="0,0"]', 'aria-invalid'), 'true');
  await shot(page, 'decimal-comma');

  for (const bad of ['0x10', '0b1', 'Infinity', '1e400', '1 000']) {
    await page.fill('input[data-q="0,0"]', bad);
    err = await design(page);
    assert.match(err, /Q at row 1, column 1.*(is not a number|is out of range)/, bad);
    assert.equal(await page.isVisible('#design-result'), false, `${bad}: no result shown`);
  }
  await page.fill('input[data-q="0,0"]', '1.5e1');
  err = await design(page);
  assert.equal(err, '');
  assert.ok(await page.isVisible('#k-result [data-k="0,0"]'));

  // A decimal comma in a parameter: the same message, inline under the table.
  await page.fill('input[data-param="m_c"]', '0,5');
  err = await design(page);
  assert.match(await page.textContent('#params-error'), /the parameter m_c \(kg\).*use "\." as the decimal point/i);
  assert.match(err, /the parameter m_c/i);
  await page.click('#params-reset');

  // The discrete design reads the Run panel's dt: an empty dt is reported, not taken as 1 ms.
  await page.selectOption('#domain-select', 'discrete');
  await page.fill('#dt-input', '');
  err = await design(page);
  assert.match(err, /dt/);
  assert.equal(await page.getAttribute('#dt-input', 'aria-invalid'), 'true');
  await page.fill('#dt-input', '0.001');
  assert.equal(await design(page), '');
  await page.selectOption('#domain-select', 'continuous');

  // K entered directly: blank entries are the 0 their placeholders show.
  await page.selectOption('#method-select', 'K');
  for (const input of await page.$$('input[data-k]')) await input.fill('');
  await page.fill('input[data-k="0,1"]', '-20');
  err = await design(page);
  assert.equal(err, '');
  const k = await page.$$eval('#k-result [data-k]', (els) => els.map((e) => Number(e.dataset.value)));
  assert.deepEqual(k, [0, -20, 0, 0]);
  await page.fill('input[data-k="0,2"]', '0x10');
  assert.match(await design(page), /K at row 1, column 3.*is not a number/);

  await page.selectOption('#method-select', 'lqr');
  assert.deepEqual(problems, []);
});

test("errors speak the student's words at the field (Q's cell, R, a parameter, the start angle); the API keeps its field path", async () => {
  // Issue 13: Q = 1e308 answered "C(1, 1) is infinite" (a matrix the student never typed, no
  // field marked), R = 1e300 "R must be positive definite: its smallest eigenvalue is
  // 1e+300", a parameter "params.m_c must be > 0, got -1.000000", the start "x0[1]".
  const { page, problems } = await open();
  await page.selectOption('#plant-select', 'seesaw');
  await page.waitForSelector('#matrix-A td');
  await page.selectOption('#method-select', 'lqr');
  await page.selectOption('#domain-select', 'continuous');
  await page.fill('input[data-q="0,0"]', '1e308');
  let err = await design(page);
  assert.match(err, /^Q at row 1, column 1 must be at most 1e15 in magnitude/);
  assert.doesNotMatch(err, /C\(|Q_diag/);
  assert.equal(await page.getAttribute('input[data-q="0,0"]', 'aria-invalid'), 'true');
  assert.equal(await page.getAttribute('#design-error', 'title'), 'API field: Q_diag[0]');
  await shot(page, 'words-q');
  await page.fill('input[data-q="0,0"]', '2000');
  await page.fill('#r-input', '1e300');
  err = await design(page);
  assert.match(err, /^R must be at most 1e15 in magnitude, got 1e\+300/);
  assert.doesNotMatch(err, /positive definite/);
  assert.equal(await page.getAttribute('#r-input', 'aria-invalid'), 'true');
  await page.fill('#r-input', '10');
  await page.fill('input[data-param="m_c"]', '-1');
  err = await design(page);
  assert.match(await page.textContent('#params-error'), /^The parameter m_c \(kg\) must be > 0, got -1$/);
  assert.doesNotMatch(err, /params\.|1\.000000/);
  await page.click('#params-reset');
  assert.equal(await design(page), '');
  // The run panel: the start angle by its name.
  await page.fill('#x0-input-1', '');
  await page.click('#run-button');
  await page.waitForFunction(() => document.getElementById('run-error').textContent.trim() !== '');
  assert.match(await page.textContent('#run-error'), /^The start theta: enter a number/);
  assert.equal(await page.getAttribute('#run-error', 'data-field'), 'x0[1]');
  // The API itself keeps the machine path.
  const res = await fetch(`${lab.server.url}/api/design`, {
    method: 'POST', headers: { 'Content-Type': 'application/json' },
    body: JSON.stringify({ plant: 'seesaw', method: 'lqr', Q_diag: [1e308, 1, 0, 0], R: 1 }),
  });
  assert.equal(res.status, 400);
  assert.equal((await res.json()).field, 'Q_diag[0]');
  assert.deepEqual(problems, []);
});

test('state.paramsReady(): the parameters shown, flushed, or the inline error', async () => {
  const { page, problems } = await open();
  await page.selectOption('#plant-select', 'seesaw');
  await page.waitForSelector('input[data-param="m_c"]');
  assert.deepEqual(await paramsReady(page), { ok: true, params: {} });

  // Not a number: refused at once, without waiting for the debounced model update.
  await page.fill('input[data-param="m_c"]', 'abc');
  let r = await paramsReady(page);
  assert.equal(r.ok, false);
  assert.equal(r.field, 'params.m_c');
  assert.match(r.message, /is not a number/);
  // The page says it in words (field_words.js); state.paramsReady() keeps the field path.
  assert.match(r.message, /params\.m_c/);
  assert.match((await page.textContent('#params-error')).trim(), /^The parameter m_c \(kg\): is not a number/);
  assert.equal(await page.getAttribute('input[data-param="m_c"]', 'aria-invalid'), 'true');
  await shot(page, 'param-invalid');

  // Fixed: the override, straight after typing (the pending update is flushed and awaited).
  await page.fill('input[data-param="m_c"]', '0.9');
  r = await paramsReady(page);
  assert.deepEqual(r, { ok: true, params: { m_c: 0.9 } });
  assert.deepEqual(await page.evaluate(async () => (await import('/js/state.js')).state.params), { m_c: 0.9 });
  assert.equal((await page.textContent('#params-error')).trim(), '');

  // A number the server refuses (400, shown inline).
  await page.fill('input[data-param="m_c"]', '-1');
  r = await paramsReady(page);
  assert.equal(r.ok, false);
  assert.equal(r.field, 'params.m_c');
  assert.match(r.message, /m_c/);
  assert.equal((await page.textContent('#params-error')).trim(), 'The parameter m_c (kg) must be > 0, got -1');

  await page.click('#params-reset');
  assert.deepEqual(await paramsReady(page), { ok: true, params: {} });

  // A plant load under way: paramsReady() answers for the plant it ends on.
  await page.route('**/api/plants/furuta', async (route) => {
    await new Promise((res) => setTimeout(res, 500));
    await route.continue();
  });
  await page.selectOption('#plant-select', 'furuta');
  r = await paramsReady(page);
  assert.deepEqual(r, { ok: true, params: {} });
  assert.equal(await page.evaluate(async () => (await import('/js/state.js')).state.plant.id), 'furuta');
  await page.unroute('**/api/plants/furuta');
  await page.selectOption('#plant-select', 'seesaw');
  await page.waitForFunction(async () => (await import('/js/state.js')).state.plant.id === 'seesaw');
  assert.deepEqual(problems, []);
});

test('a design answer that arrives after the editor changed is not shown as current', async () => {
  const { page, problems } = await open();
  await page.selectOption('#plant-select', 'seesaw');
  await page.waitForSelector('input[data-param="m_c"]');
  await page.selectOption('#method-select', 'lqr');
  let answered;
  const slow = new Promise((res) => { answered = res; });
  await page.route('**/api/design', async (route) => {
    await new Promise((res) => setTimeout(res, 800));
    await route.continue();
    answered();
  });
  await page.click('#design-button');
  await page.fill('input[data-q="0,0"]', '7');
  await slow;
  await page.waitForFunction(() => /changed while designing/.test(document.getElementById('design-status').textContent),
    null, { timeout: 5000 });
  assert.equal(await page.isVisible('#design-result'), false);
  assert.equal(await page.evaluate(async () => (await import('/js/state.js')).state.design), null);
  await shot(page, 'outdated-answer-dropped');
  await page.unroute('**/api/design');

  // Designing again shows the answer for what the editor holds.
  assert.equal(await design(page), '');
  const q0 = await page.evaluate(async () => (await import('/js/state.js')).state.design.request.Q_diag[0]);
  assert.equal(q0, 7);
  assert.deepEqual(problems, []);
});

test('an unexpected answer shows in #design-error, not only in the console', async () => {
  const { page, problems } = await open();
  await page.selectOption('#plant-select', 'seesaw');
  await page.waitForSelector('input[data-param="m_c"]');
  await page.selectOption('#method-select', 'lqr');
  await page.route('**/api/design', (route) => route.fulfill({ status: 200, contentType: 'application/json', body: '{"K": null}' }));
  const err = await design(page);
  assert.match(err, /Unexpected error.*no K/);
  assert.equal(await page.isDisabled('#design-button'), false);
  assert.equal(await page.evaluate(async () => (await import('/js/state.js')).state.design), null);
  await page.unroute('**/api/design');
  assert.equal(await design(page), '');
  // reportUnexpected keeps the stack in the console.
  assert.deepEqual(problems.filter((p) => !/no K or closed_loop_poles/.test(p)), []);
});

test('a plant that fails to load leaves the previous one in place', async () => {
  const { page, problems } = await open();
  await page.selectOption('#plant-select', 'seesaw');
  await page.waitForSelector('input[data-param="m_c"]');
  const matrixBefore = await page.innerHTML('#matrix-A');
  await page.route('**/api/plants/qube', (route) => route.fulfill({
    status: 500, contentType: 'application/json', body: JSON.stringify({ error: 'injected failure' }),
  }));
  await page.selectOption('#plant-select', 'qube');
  await page.waitForFunction(() => document.getElementById('plant-error').textContent.trim() !== '');
  assert.equal(await page.getAttribute('#plant-error', 'role'), 'alert');
  assert.match(await page.textContent('#plant-error'), /injected failure/);
  assert.equal(await page.inputValue('#plant-select'), 'seesaw');
  const st = await page.evaluate(async () => {
    const { state } = await import('/js/state.js');
    return { id: state.plant.id, ready: await state.paramsReady() };
  });
  assert.deepEqual(st, { id: 'seesaw', ready: { ok: true, params: {} } });
  assert.equal(await page.innerHTML('#matrix-A'), matrixBefore);
  assert.ok(await page.isVisible('input[data-param="m_c"]'), 'the seesaw parameters stay');
  await page.locator('#dp-plant').scrollIntoViewIfNeeded();
  await shot(page, 'plant-load-failed');
  // The seesaw still designs.
  assert.equal(await design(page), '');

  // Once the server answers again, the switch works and the error goes.
  await page.unroute('**/api/plants/qube');
  await page.selectOption('#plant-select', 'qube');
  await page.waitForFunction(async () => (await import('/js/state.js')).state.plant.id === 'qube');
  assert.equal((await page.textContent('#plant-error')).trim(), '');
  assert.equal(await page.inputValue('#plant-select'), 'qube');

  const injected = problems.filter((p) => p === INJECTED_500);
  assert.equal(injected.length, 1, `the injected 500 is logged once: ${problems}`);
  assert.deepEqual(problems.filter((p) => p !== INJECTED_500), []);
  await page.selectOption('#plant-select', 'seesaw');
});
