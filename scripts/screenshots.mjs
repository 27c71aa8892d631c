#!/usr/bin/env node
// Writes the console's screenshots at the sizes issue 13 names into docs/screenshots/:
//   console-1366x768.png        a laptop: the whole console in one screen, no page scroll
//   console-800x900.png         800 px wide: one column, scrolled to the run
//   console-1366x768-150pct.png 1366x768 at 150 % zoom (a 910x512 CSS viewport at scale 1.5),
//                               scrolled to the metrics
// each after the seesaw designed with seed 000's LQR1 and a fast 20 s run. Uses the test
// support's server start (FULCRUM_CLI, FULCRUM_WEB as for the browser tests: build/fulcrum and
// build/web by default) and Debian's Chromium. Run from anywhere: node scripts/screenshots.mjs
import path from 'node:path';
import { mkdirSync, statSync, writeFileSync } from 'node:fs';
import { startServer, launchBrowser, openDashboard, designSeesawLqr1, runFast, repo } from '../tests/web/support.mjs';

const out = path.join(repo, 'docs', 'screenshots');
mkdirSync(out, { recursive: true });

const server = await startServer();
const browser = await launchBrowser();
try {
  const { page, problems } = await openDashboard(browser.context, server.url);
  await page.emulateMedia({ colorScheme: 'light' });
  await designSeesawLqr1(page);
  await runFast(page, 'LQR1');
  await page.waitForSelector('#metrics-panel [data-metric="spread.theta.rms6"]');
  const settle = () => page.waitForTimeout(500);
  const save = async (name) => {
    const file = path.join(out, name);
    await page.screenshot({ path: file, fullPage: false });
    console.log(`${path.relative(repo, file)}: ${statSync(file).size} bytes`);
  };

  await page.setViewportSize({ width: 1366, height: 768 });
  await settle();
  await save('console-1366x768.png');

  await page.setViewportSize({ width: 800, height: 900 });
  await settle();
  await page.evaluate(() => document.getElementById('run-panel').scrollIntoView({ block: 'start' }));
  await settle();
  await save('console-800x900.png');

  // 150 %: the device metrics set and the picture taken through the DevTools protocol (a
  // 1365x768-pixel image of the 910x512 CSS viewport, as the zoomed browser shows it).
  await page.setViewportSize({ width: 910, height: 512 });
  const cdp = await page.context().newCDPSession(page);
  await cdp.send('Emulation.setDeviceMetricsOverride', { width: 910, height: 512, deviceScaleFactor: 1.5, mobile: false });
  await page.waitForFunction(() => innerWidth === 910 && innerHeight === 512 && devicePixelRatio === 1.5);
  await page.evaluate(() => document.getElementById('metrics-panel').scrollIntoView({ block: 'start' }));
  await settle();
  const shot = await cdp.send('Page.captureScreenshot', { format: 'png' });
  const file = path.join(out, 'console-1366x768-150pct.png');
  writeFileSync(file, Buffer.from(shot.data, 'base64'));
  console.log(`${path.relative(repo, file)}: ${statSync(file).size} bytes`);
  if (problems.length) throw new Error(`the page reported:\n${problems.join('\n')}`);
} finally {
  await browser.close();
  await server.stop();
}
