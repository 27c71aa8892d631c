// The page fits the screen (issue 13): at 1366x768 the page itself never scrolls, the
// header stays, the panels scroll inside and Design, K and the pole map are in view together;
// at 800x900 and at 150 % zoom (1366x768 at a device scale of 1.5: a 910x512 CSS viewport)
// nothing is cut off sideways: the spreads table's rms6 column is in view, the history opens
// at its left edge. Every figure is measured in the page (getBoundingClientRect,
// scrollWidth against clientWidth, elementFromPoint).
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { useLab, openDashboard, screenshots, designSeesawLqr1, runFast, pressDesign } from './support.mjs';

const lab = useLab();
const shot = screenshots('layout');
let page;
let problems;

// Sets the CSS viewport; a device scale (1.5 = 150 % zoom: what the browser's zoom changes)
// through the DevTools protocol, for the last tests (it stays).
async function emulate(width, height, scale = 1) {
  await setUp();
  if (scale === 1) {
    await page.setViewportSize({ width, height });
  } else {
    const cdp = await page.context().newCDPSession(page);
    await cdp.send('Emulation.setDeviceMetricsOverride', { width, height, deviceScaleFactor: scale, mobile: false });
  }
  await page.waitForFunction(([w, h, dpr]) => innerWidth === w && innerHeight === h && devicePixelRatio === dpr, [width, height, scale]);
  // Let the container queries, the plots' resize and the layout observer settle.
  await page.waitForTimeout(400);
}

// Whether each selector's element is wholly inside the viewport and inside every box of its
// ancestors that clips (overflow not visible), and is the element hit at its centre (not
// covered by another one, such as a sticky section). Returns {selector: {rect, visible, why}}.
function inView(selectors) {
  return page.evaluate((sels) => {
    const out = {};
    for (const s of sels) {
      const e = document.querySelector(s);
      if (!e) { out[s] = { visible: false, why: 'missing' }; continue; }
      const r = e.getBoundingClientRect();
      const rect = { top: Math.round(r.top), bottom: Math.round(r.bottom), left: Math.round(r.left), right: Math.round(r.right) };
      let why = '';
      if (r.width === 0 || r.height === 0) why = 'no size';
      else if (r.top < -0.5 || r.left < -0.5 || r.bottom > innerHeight + 0.5 || r.right > innerWidth + 0.5) why = `outside the ${innerWidth}x${innerHeight} viewport`;
      for (let a = e.parentElement; !why && a && a !== document.documentElement; a = a.parentElement) {
        const cs = getComputedStyle(a);
        if (cs.overflowX === 'visible' && cs.overflowY === 'visible') continue;
        const b = a.getBoundingClientRect();
        if (r.top < b.top - 0.5 || r.bottom > b.bottom + 0.5 || r.left < b.left - 0.5 || r.right > b.right + 0.5)
          why = `clipped by ${a.tagName.toLowerCase()}${a.id ? `#${a.id}` : ''}.${a.className} (${Math.round(b.top)}..${Math.round(b.bottom)} x ${Math.round(b.left)}..${Math.round(b.right)})`;
      }
      if (!why) {
        const hit = document.elementFromPoint((r.left + r.right) / 2, (r.top + r.bottom) / 2);
        if (!hit || !(hit === e || e.contains(hit))) why = `covered by ${hit ? `${hit.tagName.toLowerCase()}${hit.id ? `#${hit.id}` : ''}.${hit.className}` : 'nothing'}`;
      }
      out[s] = { rect, visible: !why, why };
    }
    return out;
  }, selectors);
}

// Every element whose content is wider than its box where the box clips it (overflow not
// visible) or is a form field (its text scrolls inside), screen-reader-only text aside; and
// the page's own width against the viewport.
function clippedContent() {
  return page.evaluate(() => {
    const found = [];
    for (const e of document.body.querySelectorAll('*')) {
      if (e.closest('.sr-only') || e.closest('[hidden]')) continue;
      if (e.clientWidth === 0) continue;
      const cs = getComputedStyle(e);
      const field = e.matches('input:not([type=checkbox]):not([type=radio]), select, textarea');
      if (!field && (cs.overflowX === 'visible' || cs.display === 'contents')) continue;
      if (e.scrollWidth > e.clientWidth + 1)
        found.push(`${e.tagName.toLowerCase()}${e.id ? `#${e.id}` : ''}${typeof e.className === 'string' && e.className ? `.${e.className.trim().replace(/\s+/g, '.')}` : ''}: content ${e.scrollWidth} px in ${e.clientWidth} px`);
    }
    const doc = document.documentElement;
    return { found, pageWidth: doc.scrollWidth, viewport: innerWidth };
  });
}

// Once, in the first test: the seesaw designed (LQR1) and a fast run, so the metrics, the
// spreads and a history row are on the page.
let ready = null;
function setUp() {
  ready ||= (async () => {
    ({ page, problems } = await openDashboard(lab.browser.context, lab.server.url));
    await designSeesawLqr1(page);
    await runFast(page, 'layout run');
    await page.waitForSelector('[data-metric="spread.theta.rms6"]');
    await page.waitForSelector('#history-table tr[data-run-id] button.open-run');
  })();
  return ready;
}

test('1366x768: the page does not scroll and the header stays in view', async () => {
  await emulate(1366, 768);
  const m = await page.evaluate(() => {
    const first = { scrollHeight: document.documentElement.scrollHeight, innerHeight };
    // What a student does: the wheel over the page, then Tab into the history's last button.
    window.scrollTo(0, 100000);
    const afterScroll = window.scrollY;
    const last = [...document.querySelectorAll('#history-table button')].pop();
    last.focus();
    const header = document.querySelector('.topbar').getBoundingClientRect();
    return { ...first, afterScroll, afterFocus: window.scrollY, headerTop: header.top, headerBottom: header.bottom };
  });
  await shot(page, '1366x768');
  assert.ok(m.scrollHeight <= m.innerHeight, `the page is ${m.scrollHeight} px tall in a ${m.innerHeight} px window`);
  assert.equal(m.afterScroll, 0, `the page scrolled by ${m.afterScroll} px`);
  assert.equal(m.afterFocus, 0, `focusing the history scrolled the page by ${m.afterFocus} px`);
  assert.ok(m.headerTop >= 0 && m.headerBottom > 0 && m.headerBottom <= 80, `the header is at ${m.headerTop}..${m.headerBottom} px`);
});

test('1366x768: after Design, the Design button, K and the pole map are in view together', async () => {
  await emulate(1366, 768);
  await pressDesign(page);
  const v = await inView(['#design-button', '#k-result', '#pole-plot']);
  await shot(page, 'designed-1366x768');
  for (const [s, r] of Object.entries(v)) assert.ok(r.visible, `${s} at ${JSON.stringify(r.rect)}: ${r.why}`);
  assert.equal(await page.evaluate(() => window.scrollY), 0);
});

test('1366x768: a Q cell reached with the keyboard is not hidden under the pinned result', async () => {
  await emulate(1366, 768);
  const cells = ['input[data-q="0,0"]', 'input[data-q="3,3"]', '#r-input'];
  for (const c of cells) {
    await page.focus(c);
    const v = await inView([c]);
    assert.ok(v[c].visible, `${c} focused at ${JSON.stringify(v[c].rect)}: ${v[c].why}`);
  }
});

for (const size of [{ w: 1366, h: 768, scale: 1, name: '1366x768' }, { w: 800, h: 900, scale: 1, name: '800x900' }, { w: 910, h: 512, scale: 1.5, name: '1366x768 at 150 %' }]) {
  test(`${size.name}: no content is cut off sideways`, async () => {
    await emulate(size.w, size.h, size.scale);
    const clip = await clippedContent();
    await shot(page, `page-${size.w}x${size.h}`);
    assert.ok(clip.pageWidth <= clip.viewport, `the page is ${clip.pageWidth} px wide in a ${clip.viewport} px window`);
    assert.deepEqual(clip.found, [], `content cut off at ${size.name}:\n${clip.found.join('\n')}`);
  });

  test(`${size.name}: the spreads table's rms6 column is in view`, async () => {
    await emulate(size.w, size.h, size.scale);
    // Scrolled to the way a reader does: vertically only.
    await page.evaluate(() => document.querySelector('[data-metric="spread.theta.rms6"]').scrollIntoView({ block: 'center', inline: 'nearest' }));
    const spread = await inView(['#metrics-panel .spread-table th:last-child', '[data-metric="spread.theta.rms6"]', '[data-metric="spread.u.rms6"]']);
    await shot(page, `spreads-${size.w}x${size.h}`);
    for (const [s, r] of Object.entries(spread)) assert.ok(r.visible, `${s} at ${JSON.stringify(r.rect)}: ${r.why}`);
  });

  test(`${size.name}: the history opens a run at its left edge, the whole row in its box`, async () => {
    await emulate(size.w, size.h, size.scale);
    const open = page.locator('#history-table tr[data-run-id] button.open-run').first();
    await open.scrollIntoViewIfNeeded();
    await open.click();
    await page.waitForSelector('#run-status[data-status="completed"]');
    const h = await page.evaluate(() => {
      const box = document.querySelector('#history-panel .history-scroll');
      const b = box.getBoundingClientRect();
      const cells = {};
      for (const s of ['td.col-id', 'td.col-name', 'button.delete-run']) {
        const r = box.querySelector(`tr[data-run-id] ${s}`).getBoundingClientRect();
        cells[s] = { left: Math.round(r.left - b.left), right: Math.round(r.right - b.left), inside: r.left >= b.left - 0.5 && r.right <= b.right + 0.5 };
      }
      return { scrollLeft: box.scrollLeft, scrollWidth: box.scrollWidth, clientWidth: box.clientWidth, width: Math.round(b.width), cells };
    });
    await shot(page, `history-${size.w}x${size.h}`);
    assert.equal(h.scrollLeft, 0, `the history is scrolled ${h.scrollLeft} px to the right`);
    assert.ok(h.scrollWidth <= h.clientWidth + 1, `the history table is ${h.scrollWidth} px wide in a ${h.clientWidth} px box`);
    for (const [s, c] of Object.entries(h.cells)) assert.ok(c.inside, `${s} spans ${c.left}..${c.right} px of the ${h.width} px history box`);
  });
}

test('no console errors', async () => {
  await setUp();
  assert.deepEqual(problems, []);
});
