// What the dashboard's end-to-end tests share: a real `fulcrum serve` on an ephemeral port
// with a fresh SQLite file, a real headless Chromium (Debian's, driven by playwright-core),
// and numbered screenshots under build/web-artifacts/<test>/.
import { spawn } from 'node:child_process';
import { mkdtempSync, mkdirSync, readFileSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { before, after } from 'node:test';
import assert from 'node:assert/strict';
import { chromium } from 'playwright-core';

const here = path.dirname(fileURLToPath(import.meta.url));
export const repo = path.resolve(here, '..', '..');
const env = (name, fallback) => process.env[name] || fallback;
export const cli = env('FULCRUM_CLI', path.join(repo, 'build', 'fulcrum'));
export const webRoot = env('FULCRUM_WEB', path.join(repo, 'build', 'web'));
export const artifacts = env('FULCRUM_ARTIFACTS', path.join(repo, 'build', 'web-artifacts'));
export const chromiumPath = env('FULCRUM_CHROMIUM', '/usr/bin/chromium');
export const seeds = JSON.parse(readFileSync(path.join(repo, 'tests', 'data', 'seed-values.json'), 'utf8'));

// Starts the server (`binary serve ...`: FULCRUM_CLI's fulcrum unless another binary with
// the same command line is given, e.g. FULCRUM_TEST_SERVE's), with `args` after the
// common ones (e.g. ['--rig', PORT]); resolves to {url, port, stop()} once it prints its
// address.
export async function startServer({ binary = cli, args = [] } = {}) {
  const dir = mkdtempSync(path.join(tmpdir(), 'fulcrum-web-test-'));
  const child = spawn(binary, ['serve', '--host', '127.0.0.1', '--port', '0', '--db', path.join(dir, 'fulcrum.db'), '--web', webRoot,
    ...args], { stdio: ['ignore', 'pipe', 'pipe'] });
  let out = '';
  const port = await new Promise((resolve, reject) => {
    const timer = setTimeout(() => reject(new Error(`${binary} serve did not start within 10 s:\n${out}`)), 10000);
    const onData = (chunk) => {
      out += chunk;
      const m = out.match(/listening on http:\/\/127\.0\.0\.1:(\d+)/);
      if (m) {
        clearTimeout(timer);
        resolve(Number(m[1]));
      }
    };
    child.stdout.on('data', onData);
    child.stderr.on('data', (c) => { out += c; });
    child.on('exit', (code) => {
      clearTimeout(timer);
      reject(new Error(`${binary} serve exited with ${code}:\n${out}`));
    });
    child.on('error', (e) => {
      clearTimeout(timer);
      reject(new Error(`${binary} serve did not start: ${e.message}`));
    });
  });
  const url = `http://127.0.0.1:${port}`;
  return {
    url,
    port,
    output: () => out,
    async stop() {
      child.removeAllListeners('exit');
      const exited = new Promise((r) => child.once('exit', r));
      child.kill('SIGTERM');
      const t = setTimeout(() => child.kill('SIGKILL'), 5000);
      await exited;
      clearTimeout(t);
      rmSync(dir, { recursive: true, force: true });
    },
  };
}

// Headless Chromium as the machine has it: no download of a browser, no background traffic
// (this machine's network is closed and Chromium otherwise retries its services at start).
export async function launchBrowser() {
  const userDataDir = mkdtempSync(path.join(tmpdir(), 'fulcrum-chromium-'));
  const context = await chromium.launchPersistentContext(userDataDir, {
    executablePath: chromiumPath,
    headless: true,
    viewport: { width: 1366, height: 768 },
    acceptDownloads: true,
    args: ['--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run', '--disable-background-networking',
      '--disable-component-update', '--disable-sync', '--disable-default-apps', '--disable-extensions'],
  });
  return {
    context,
    async close() {
      await context.close();
      rmSync(userDataDir, { recursive: true, force: true });
    },
  };
}

// A page that fails the test on any console error or uncaught exception.
export async function openDashboard(context, url) {
  const page = context.pages()[0] || (await context.newPage());
  const problems = [];
  page.on('console', (m) => {
    // Chromium logs every 4xx response as a console error; a 400 the page shows inline (a
    // bad Q, say) is the expected answer, not a fault of the page.
    if (m.type() === 'error' && !/Failed to load resource: the server responded with a status of 400/.test(m.text()))
      problems.push(`console: ${m.text()}`);
  });
  page.on('pageerror', (e) => problems.push(`page error: ${e.message}`));
  await page.goto(url);
  await page.waitForSelector('body[data-ready="true"]', { timeout: 60000 });
  return { page, problems };
}

// Numbered screenshots: build/web-artifacts/<suite>/01-<name>.png.
export function screenshots(suite) {
  const dir = path.join(artifacts, suite);
  rmSync(dir, { recursive: true, force: true });
  mkdirSync(dir, { recursive: true });
  let n = 0;
  return async (page, name) => {
    n += 1;
    const file = path.join(dir, `${String(n).padStart(2, '0')}-${name}.png`);
    await page.screenshot({ path: file, fullPage: false });
    return file;
  };
}

export function relClose(a, b, tol) {
  return Math.abs(a - b) <= tol * Math.max(Math.abs(a), Math.abs(b));
}

// Registers before/after hooks for a test file: one server and one browser for all its
// tests. Returns {server, browser}, filled in once the hooks have run. options: those of
// startServer ({binary}).
export function useLab(options = {}) {
  const lab = { server: null, browser: null };
  before(async () => {
    lab.server = await startServer(options);
    lab.browser = await launchBrowser();
  });
  after(async () => {
    if (lab.browser) await lab.browser.close();
    if (lab.server) await lab.server.stop();
  });
  return lab;
}

// ---- the dashboard's main path, step by step (ids: web/README.md) ----

// Continuous LQR with a diagonal Q on the plant already picked.
export async function enterLqr(page, qDiag, r) {
  await page.selectOption('#method-select', 'lqr');
  await page.selectOption('#domain-select', 'continuous');
  if (!(await page.isChecked('#q-diagonal-only'))) await page.check('#q-diagonal-only');
  for (let i = 0; i < qDiag.length; i += 1) await page.fill(`input[data-q="${i},${i}"]`, String(qDiag[i]));
  await page.fill('#r-input', String(r));
}

// Presses Design and waits for its answer: the button enabled again (it is disabled while a
// design runs), then K or an inline error. Without the first, an earlier design's K satisfied
// the wait before the new answer (an error) came.
export async function pressDesign(page) {
  await page.click('#design-button');
  await page.waitForFunction(() => {
    if (document.getElementById('design-button').disabled) return false;
    const e = document.getElementById('design-error');
    return (e && e.textContent.trim() !== '') || document.querySelector('#k-result [data-k="0,0"]');
  });
}

// The seesaw with seed 000's LQR1 weights, designed without error.
export async function designSeesawLqr1(page) {
  await page.selectOption('#plant-select', 'seesaw');
  await page.waitForSelector('#matrix-A td');
  await enterLqr(page, seeds.seesaw.lqr[0].Q_diag, seeds.seesaw.lqr_R);
  await pressDesign(page);
  assert.equal(await page.textContent('#design-error'), '');
}

// A fast (not realtime) run of the design on the page under `name`, `duration` s at `dt` s,
// from the start preset `preset` (null: the start fields as they are) or the start `x0` (the
// fields' texts); resolves to {id, spec} (the spec as POSTed) once completed.
export async function runFastWith(page, { name, duration = 20, dt = 0.001, preset = 'seed', x0 = null }) {
  if (await page.isChecked('#realtime-checkbox')) await page.uncheck('#realtime-checkbox');
  await page.fill('#duration-input', String(duration));
  await page.fill('#dt-input', String(dt));
  if (preset) await page.click(`#x0-preset-${preset}`);
  if (x0) for (let i = 0; i < x0.length; i += 1) await page.fill(`#x0-input-${i}`, String(x0[i]));
  await page.fill('#run-name', name);
  const created = page.waitForResponse((r) => r.url().endsWith('/api/runs') && r.request().method() === 'POST');
  await page.click('#run-button');
  const res = await created;
  assert.equal(res.status(), 201, await res.text());
  const { id } = await res.json();
  await page.waitForSelector('#run-status[data-status="completed"]', { timeout: 60000 });
  return { id, spec: JSON.parse(res.request().postData()) };
}

// A fast 20 s run from the seed's start under `name`; resolves to its id once completed.
export async function runFast(page, name) {
  return (await runFastWith(page, { name })).id;
}
