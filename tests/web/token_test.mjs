// The dashboard against a token-protected server (`fulcrum serve --token`): with the token in
// the address's fragment it boots, takes the token out of the address bar, designs, runs
// (the stream's WebSocket carries ?token=) and downloads the CSV with the Authorization
// header; without it, a small form in the header asks for the token and the page boots once
// it has it. Screenshots in build/web-artifacts/token/.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { spawn } from 'node:child_process';
import { mkdtempSync, readFileSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import path from 'node:path';
import { cli, webRoot, launchBrowser, openDashboard, screenshots, seeds, designSeesawLqr1, runFast } from './support.mjs';

const TOKEN = 's3cret';
// Chromium logs each 401 answer as a console error; before the token is known they are the
// expected answer, not a fault of the page.
const unexpected = (problems) => problems.filter((p) => !/status of 401/.test(p));

const server = { url: '', child: null, dir: '' };

before(async () => {
  server.dir = mkdtempSync(path.join(tmpdir(), 'fulcrum-web-token-'));
  server.child = spawn(cli, ['serve', '--host', '127.0.0.1', '--port', '0', '--db', path.join(server.dir, 'fulcrum.db'),
    '--web', webRoot, '--token', TOKEN], { stdio: ['ignore', 'pipe', 'pipe'] });
  let out = '';
  const port = await new Promise((resolve, reject) => {
    const timer = setTimeout(() => reject(new Error(`fulcrum serve --token did not start within 10 s:\n${out}`)), 10000);
    server.child.stdout.on('data', (chunk) => {
      out += chunk;
      const m = out.match(/listening on http:\/\/127\.0\.0\.1:(\d+)/);
      if (m) {
        clearTimeout(timer);
        resolve(Number(m[1]));
      }
    });
    server.child.stderr.on('data', (c) => { out += c; });
    server.child.once('exit', (code) => {
      clearTimeout(timer);
      reject(new Error(`fulcrum serve --token exited with ${code}:\n${out}`));
    });
  });
  server.url = `http://127.0.0.1:${port}`;
});

after(async () => {
  if (server.child && server.child.exitCode === null) {
    server.child.removeAllListeners('exit');
    const exited = new Promise((r) => server.child.once('exit', r));
    server.child.kill('SIGTERM');
    const t = setTimeout(() => server.child.kill('SIGKILL'), 5000);
    await exited;
    clearTimeout(t);
  }
  if (server.dir) rmSync(server.dir, { recursive: true, force: true });
});


test('the server refuses requests without the token', async () => {
  const bare = await fetch(`${server.url}/api/health`);
  assert.equal(bare.status, 401);
  const ok = await fetch(`${server.url}/api/health`, { headers: { Authorization: `Bearer ${TOKEN}` } });
  assert.equal(ok.status, 200);
});

test('token in the fragment: boot, design, run, CSV', async () => {
  const shot = screenshots('token');
  const browser = await launchBrowser();
  try {
    const { page, problems } = await openDashboard(browser.context, `${server.url}/#token=${TOKEN}`);
    assert.equal(await page.evaluate(() => location.hash), '', 'the token is gone from the address bar');
    assert.doesNotMatch(page.url(), /s3cret/);
    assert.match(await page.textContent('#server-status'), /server ok/);
    await shot(page, 'booted');

    await designSeesawLqr1(page);
    const id = await runFast(page, 'LQR1 behind a token');
    // The samples came over the WebSocket (?token=): every plot drew them all.
    const points = await page.$$eval('#plots .plot[data-signal]', (els) => els.map((e) => Number(e.dataset.points)));
    assert.ok(points.length >= 2 && points.every((p) => p === 20001), `plots: ${points}`);
    await page.locator('#metrics-panel').scrollIntoViewIfNeeded();
    await shot(page, 'ran');

    // The CSV: a plain link cannot send the header, so the page fetches it and saves the Blob.
    const download = page.waitForEvent('download');
    await page.click('#csv-link');
    const dl = await download;
    assert.match(dl.suggestedFilename(), new RegExp(`run-${id}\\.csv$`));
    const lines = readFileSync(await dl.path(), 'utf8').trimEnd().split('\n');
    assert.ok(lines[0].startsWith('t_s,x_c_m,theta_rad'), lines[0]);
    assert.equal(lines.length, 20002);

    // The history loaded through the header too.
    await page.waitForSelector(`#history-table tr[data-run-id="${id}"]`);
    assert.deepEqual(unexpected(problems), []);
  } finally {
    await browser.close();
  }
});

test('no token: the header asks for it, then the page boots', async () => {
  const shot = screenshots('token-form');
  const browser = await launchBrowser();
  try {
    const page = browser.context.pages()[0] || (await browser.context.newPage());
    const problems = [];
    page.on('console', (m) => { if (m.type() === 'error') problems.push(`console: ${m.text()}`); });
    page.on('pageerror', (e) => problems.push(`page error: ${e.message}`));
    await page.goto(server.url);
    await page.waitForSelector('#token-form:not([hidden]) #token-input');
    assert.match(await page.textContent('#server-status'), /this server needs its access token/);
    assert.equal(await page.evaluate(() => document.body.dataset.ready), undefined);
    await shot(page, 'asked');

    // A wrong token: asked again.
    await page.fill('#token-input', 'wrong');
    await page.click('#token-form button[type="submit"]');
    await page.waitForFunction(() => /not accepted/.test(document.getElementById('server-status').textContent));
    await page.waitForSelector('#token-form:not([hidden]) #token-input');

    await page.fill('#token-input', TOKEN);
    await page.press('#token-input', 'Enter');
    await page.waitForSelector('body[data-ready="true"]', { timeout: 15000 });
    assert.equal(await page.isHidden('#token-form'), true);
    assert.match(await page.textContent('#server-status'), /server ok/);
    assert.equal(await page.evaluate(() => sessionStorage.getItem('fulcrum-token')), TOKEN);
    await page.waitForSelector('#plant-select option[value="seesaw"]', { state: 'attached' });
    await shot(page, 'booted');

    // A reload keeps it for the tab's session.
    await page.reload();
    await page.waitForSelector('body[data-ready="true"]', { timeout: 15000 });
    assert.deepEqual(unexpected(problems), []);
  } finally {
    await browser.close();
  }
});
