// An automated accessibility check (issue 13): axe-core (node_modules, a test-only
// devDependency) injected into the console and run on each panel: design (designed), run
// (with a finished run's metrics), history, identification (the import form open) and the
// help, in the light and the dark colour scheme. A finding of impact "serious" or
// "critical" fails, listed with its rule, the elements and axe's summary. And the dark mode
// measured: the page's and the panels' backgrounds dark, every visible text at least 4.5:1 on
// what is behind it, and the plots' axis labels (uPlot's canvas, read back from a screenshot)
// light on a dark card.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import path from 'node:path';
import { useLab, openDashboard, screenshots, designSeesawLqr1, runFast, repo } from './support.mjs';

const lab = useLab();
const shot = screenshots('a11y');
const AXE = path.join(repo, 'node_modules', 'axe-core', 'axe.min.js');

let page;
let problems;
let ready = null;
// Once: the seesaw designed (LQR1) and a fast run, so every panel has its content. The
// window is tall enough that nothing is scrolled out of view (axe judges the contrast of
// what it can see).
function setUp() {
  ready ||= (async () => {
    ({ page, problems } = await openDashboard(lab.browser.context, lab.server.url));
    await page.setViewportSize({ width: 1366, height: 2600 });
    await designSeesawLqr1(page);
    await runFast(page, 'a11y run');
    await page.waitForSelector('#metrics-panel [data-metric="spread.theta.rms6"]');
    await page.waitForSelector('#history-table tr[data-run-id]');
    await page.evaluate(() => { const d = document.getElementById('import-box'); if (d) d.open = true; });
    await page.addScriptTag({ path: AXE });
  })();
  return ready;
}

// axe on the element `selector`: its serious and critical violations, one line each.
async function findings(selector) {
  const v = await page.evaluate(async (sel) => {
    const root = document.querySelector(sel);
    if (!root) return [`${sel}: not on the page`];
    const r = await window.axe.run(root, { resultTypes: ['violations'] });
    return r.violations.filter((x) => x.impact === 'serious' || x.impact === 'critical').map((x) =>
      `${x.id} (${x.impact}): ${x.help}\n${x.nodes.slice(0, 8).map((n) => `    ${n.target.join(' ')}: ${(n.failureSummary || '').replace(/\s+/g, ' ')}`).join('\n')}${x.nodes.length > 8 ? `\n    ... and ${x.nodes.length - 8} more` : ''}`);
  }, selector);
  return v;
}

const PANELS = [
  { name: 'design', selector: '#design-panel' },
  { name: 'run', selector: '#run-panel' },
  { name: 'history', selector: '#history-panel' },
  { name: 'identification', selector: '#identify-panel' },
  { name: 'help', selector: '#help-panel', open: true },
];

for (const scheme of ['light', 'dark']) {
  for (const p of PANELS) {
    test(`axe: the ${p.name} panel, ${scheme} mode: no serious or critical findings`, async () => {
      await setUp();
      await page.emulateMedia({ colorScheme: scheme });
      assert.equal(await page.evaluate(() => matchMedia('(prefers-color-scheme: dark)').matches), scheme === 'dark');
      if (p.open) {
        await page.click('#help-open');
        await page.waitForSelector('#help-panel[open]');
      }
      try {
        const f = await findings(p.selector);
        if (f.length) await shot(page, `${p.name}-${scheme}`);
        assert.deepEqual(f, [], `axe on the ${p.name} panel (${scheme}):\n${f.join('\n')}`);
      } finally {
        if (p.open) {
          await page.keyboard.press('Escape');
          await page.waitForFunction(() => !document.getElementById('help-panel').open);
        }
      }
    });
  }
}

// WCAG relative luminance and contrast of CSS colours, in the page.
const COLOUR_MATH = `
  const parse = (c) => { const m = c.match(/rgba?\\(([^)]+)\\)/); if (!m) return null; const p = m[1].split(/[ ,\\/]+/).filter(Boolean).map(Number); return { r: p[0], g: p[1], b: p[2], a: p.length > 3 ? p[3] : 1 }; };
  const lin = (v) => { v /= 255; return v <= 0.03928 ? v / 12.92 : ((v + 0.055) / 1.055) ** 2.4; };
  const lum = (c) => 0.2126 * lin(c.r) + 0.7152 * lin(c.g) + 0.0722 * lin(c.b);
  const contrast = (a, b) => { const x = lum(a), y = lum(b); return (Math.max(x, y) + 0.05) / (Math.min(x, y) + 0.05); };
  const over = (top, under) => ({ r: top.r * top.a + under.r * (1 - top.a), g: top.g * top.a + under.g * (1 - top.a), b: top.b * top.a + under.b * (1 - top.a), a: 1 });
`;

// The backgrounds and every visible text's contrast on the background behind it (the
// ancestors' background colours composed; texts over an image or a canvas are left to axe).
function measureScheme() {
  return page.evaluate((math) => {
    const f = new Function(`${math}; return { parse, lum, contrast, over };`)();
    const bgOf = (e) => {
      const layers = [];
      for (let a = e; a; a = a.parentElement) {
        const cs = getComputedStyle(a);
        if (cs.backgroundImage !== 'none' || a.tagName === 'CANVAS') return null;
        const c = f.parse(cs.backgroundColor);
        if (c && c.a > 0) { layers.push(c); if (c.a >= 1) break; }
      }
      let bg = { r: 255, g: 255, b: 255, a: 1 };
      for (const c of layers.reverse()) bg = f.over(c, bg);
      return bg;
    };
    const low = [];
    let texts = 0;
    for (const e of document.querySelectorAll('body *')) {
      if (!e.checkVisibility || !e.checkVisibility({ checkOpacity: true, checkVisibilityCSS: true })) continue;
      if (e.closest('.sr-only, svg, [disabled], :disabled, [aria-disabled="true"], dialog:not([open])')) continue;
      const own = [...e.childNodes].some((n) => n.nodeType === 3 && n.textContent.trim());
      if (!own) continue;
      const r = e.getBoundingClientRect();
      if (r.width === 0 || r.height === 0) continue;
      const bg = bgOf(e);
      if (!bg) continue;
      const cs = getComputedStyle(e);
      const fg = f.over(f.parse(cs.color), bg);
      const ratio = f.contrast(fg, bg);
      texts += 1;
      if (ratio < 4.5) low.push(`${e.tagName.toLowerCase()}${e.id ? `#${e.id}` : ''}.${e.className} "${e.textContent.trim().slice(0, 30)}": ${ratio.toFixed(2)}:1 (${cs.color} on rgb(${Math.round(bg.r)}, ${Math.round(bg.g)}, ${Math.round(bg.b)}))`);
    }
    const L = (e) => f.lum(f.parse(getComputedStyle(e).backgroundColor));
    return { page: L(document.documentElement), panels: [...document.querySelectorAll('.panel')].map(L), texts, low };
  }, COLOUR_MATH);
}

// A plot's canvas as drawn on screen (a screenshot, decoded in the page): the luminance of its
// background (the commonest colour) and the best contrast on it in the y-axis labels' strip
// (the left 12 %) and the x-axis labels' strip (the bottom 20 %).
async function plotPixels(selector) {
  const png = await page.locator(selector).screenshot();
  return page.evaluate(async ([b64, math]) => {
    const f = new Function(`${math}; return { lum, contrast };`)();
    const img = new Image();
    img.src = `data:image/png;base64,${b64}`;
    await img.decode();
    const c = document.createElement('canvas');
    c.width = img.naturalWidth; c.height = img.naturalHeight;
    const ctx = c.getContext('2d');
    ctx.drawImage(img, 0, 0);
    const { data, width, height } = ctx.getImageData(0, 0, c.width, c.height);
    const px = (x, y) => { const i = 4 * (y * width + x); return { r: data[i], g: data[i + 1], b: data[i + 2] }; };
    const counts = new Map();
    for (let i = 0; i < data.length; i += 4) { const k = `${data[i]},${data[i + 1]},${data[i + 2]}`; counts.set(k, (counts.get(k) || 0) + 1); }
    const [bgKey] = [...counts.entries()].sort((a, b) => b[1] - a[1])[0];
    const [r, g, b] = bgKey.split(',').map(Number);
    const bg = { r, g, b };
    const best = (x0, x1, y0, y1) => { let m = 1; for (let y = y0; y < y1; y += 1) for (let x = x0; x < x1; x += 1) m = Math.max(m, f.contrast(px(x, y), bg)); return m; };
    return { background: f.lum(bg), yAxis: best(0, Math.round(width * 0.12), 0, height), xAxis: best(0, width, Math.round(height * 0.8), height), width, height };
  }, [png.toString('base64'), COLOUR_MATH]);
}

for (const scheme of ['dark', 'light']) {
  test(`${scheme} mode: the backgrounds are ${scheme} and every text keeps 4.5:1 on its background`, async () => {
    await setUp();
    await page.emulateMedia({ colorScheme: scheme });
    const m = await measureScheme();
    await shot(page, `scheme-${scheme}`);
    const dark = scheme === 'dark';
    assert.ok(dark ? m.page < 0.03 : m.page > 0.8, `the page's background has luminance ${m.page.toFixed(3)}`);
    for (const l of m.panels) assert.ok(dark ? l < 0.03 : l > 0.8, `a panel's background has luminance ${l.toFixed(3)}`);
    assert.ok(m.texts > 200, `only ${m.texts} texts measured`);
    assert.deepEqual(m.low, [], `texts under 4.5:1 in ${scheme} mode:\n${m.low.join('\n')}`);
  });

  test(`${scheme} mode: the plots' axes (uPlot's canvas) read on the plot's background`, async () => {
    await setUp();
    await page.emulateMedia({ colorScheme: scheme });
    await page.waitForTimeout(200);
    for (const sel of ['.plot[data-signal="theta"] canvas', '#plots .plot:last-child canvas']) {
      const p = await plotPixels(sel);
      const dark = scheme === 'dark';
      assert.ok(dark ? p.background < 0.05 : p.background > 0.8, `${sel}: background luminance ${p.background.toFixed(3)} in ${scheme} mode`);
      assert.ok(p.yAxis >= 4.5, `${sel}: the y-axis labels reach ${p.yAxis.toFixed(2)}:1 on the background`);
      assert.ok(p.xAxis >= 4.5, `${sel}: the x-axis labels reach ${p.xAxis.toFixed(2)}:1 on the background`);
    }
  });
}

test('no console errors', async () => {
  await setUp();
  assert.deepEqual(problems, []);
});
