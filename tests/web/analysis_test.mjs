// The design's analysis (issue 13, "Before running" and "Analysis"), against GNU Octave and
// in the page.
//  1. The API's numbers against Octave's control package (octave-cli, Debian's `octave` and
//     `octave-control`, test-only): for seed 000's LQR1 and SFC2 on the seesaw (A, B from
//     tests/data/seed-values.json, K from the server), margin() (gain margin in dB, phase
//     margin, both crossovers), damp() (w_n, zeta per pole), eig(A - k B K) at three scales
//     of the locus, and the linear closed loop from the seed start by lsim on t = 0:1 ms:5 s
//     (states at three times, peak |u|, t_b as the first |theta| <= 0.05, the overshoot);
//     the same margins for an lqrd design on Octave's own c2d of the plant (50 ms), and at 10 ms
//     (where Octave's margin misses the gain crossover) the server's crossings on Octave's freqresp; SFC2's peak input
//     against the 264 V.
//  2. The page: SFC2 designed in the dashboard, the Analysis section opened with the keyboard:
//     the peak-input sentence ("needs 264 V; the rig clips at 6 V"), the margins, the locus (the
//     k = 1 poles marked, the slider's poles at its end), the damping table and t_b's marker
//     equal the API's; the page at 1366x768 still does not scroll; axe finds nothing serious.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { spawnSync } from 'node:child_process';
import path from 'node:path';
import { useLab, openDashboard, screenshots, seeds, relClose, pressDesign, repo } from './support.mjs';

const lab = useLab();
const shot = screenshots('analysis');
const S = seeds.seesaw;
const LQR1 = { plant: 'seesaw', operating_point: 'upright', method: 'lqr', Q_diag: S.lqr[0].Q_diag, R: S.lqr_R };
const SFC2 = { plant: 'seesaw', operating_point: 'upright', method: 'place', poles: S.place[1].poles };
const X0 = S.initial_state;

async function design(spec) {
  const r = await fetch(`${lab.server.url}/api/design`, { method: 'POST', headers: { 'Content-Type': 'application/json' }, body: JSON.stringify(spec) });
  const body = await r.json();
  assert.equal(r.status, 200, JSON.stringify(body));
  return body;
}

const mat = (M) => `[${M.map((row) => row.map((v) => v.toPrecision(17)).join(' ')).join('; ')}]`;

// Runs `script` in octave-cli with the control package; resolves the lines "KEY v1 v2 ..." it
// prints into {KEY: [numbers]}. Missing octave-cli fails the suite, saying so.
function octave(script) {
  const which = spawnSync('sh', ['-c', 'command -v octave-cli'], { encoding: 'utf8' });
  assert.equal(which.status, 0, 'octave-cli is missing: scripts/install-deps.sh installs Debian\'s octave and octave-control');
  const r = spawnSync('octave-cli', ['--no-gui', '-q', '--eval', `pkg load control;\n${script}`], { encoding: 'utf8', timeout: 120000 });
  const out = {};
  for (const line of (r.stdout || '').split('\n')) {
    const m = /^OUT (\w+)(.*)$/.exec(line.trim());
    if (m) out[m[1]] = m[2].trim().split(/\s+/).filter(Boolean).map((v) => (v === 'Inf' ? Infinity : v === 'NaN' ? NaN : Number(v)));
  }
  assert.ok(Object.keys(out).length, `Octave printed nothing (status ${r.status}):\n${r.stdout}\n${r.stderr}`);
  return out;
}

// The Octave text for one loop: margins, damping, the locus at k = 0.5, 2, 5, the preview.
function octaveLoop(K, { Ts = 0 } = {}) {
  const sys = Ts ? `c2d(ss(A, B, eye(4), 0), ${Ts})` : 'ss(A, B, eye(4), 0)';
  return `A = ${mat(S.A)}; B = ${mat(S.B)}; K = ${mat(K)};
P = ${sys}; [Ad, Bd] = ssdata(P);
if ${Ts} > 0, L = ss(Ad, Bd, K, 0, ${Ts}); else L = ss(Ad, Bd, K, 0); end
[gm, pm, wpc, wgc] = margin(L);
printf('OUT margins %.17g %.17g %.17g %.17g\\n', 20 * log10(gm), pm, wpc, wgc);
if ${Ts} > 0, CL = ss(Ad - Bd * K, Bd, eye(4), 0, ${Ts}); else CL = ss(Ad - Bd * K, Bd, eye(4), 0); end
[wn, zeta, p] = damp(CL);
printf('OUT damp_re %s\\n', sprintf('%.17g ', real(p))); printf('OUT damp_im %s\\n', sprintf('%.17g ', imag(p)));
printf('OUT damp_wn %s\\n', sprintf('%.17g ', wn)); printf('OUT damp_zeta %s\\n', sprintf('%.17g ', zeta));
for k = [0.5 2 5]
  e = eig(Ad - k * Bd * K);
  printf('OUT locus_%d_re %s\\n', round(10 * k), sprintf('%.17g ', real(e))); printf('OUT locus_%d_im %s\\n', round(10 * k), sprintf('%.17g ', imag(e)));
end
if ${Ts} == 0
  t = (0:5000)' * 1e-3;
  [y, tt, x] = lsim(CL, zeros(numel(t), 1), t, ${mat([X0]).replace(/ /g, '; ')});
  u = -(x * K');
  i = find(abs(x(:, 2)) <= 0.05, 1);
  printf('OUT peak %.17g\\n', max(abs(u)));
  printf('OUT tb %.17g\\n', t(i));
  printf('OUT overshoot %.17g\\n', 100 * max(0, max(-sign(x(1, 2)) * x(:, 2))) / abs(x(1, 2)));
  for j = [501 1001 2001]
    printf('OUT x_%d %s\\n', j - 1, sprintf('%.17g ', x(j, :)));
  end
end
`;
}

// Pole sets without order: every pole of a has a partner in b within tol (relative to max |b|).
function samePoles(a, b, tol, what) {
  assert.equal(a.length, b.length, `${what}: ${a.length} poles against ${b.length}`);
  const scale = Math.max(...b.map((p) => Math.hypot(p[0], p[1])));
  const used = new Set();
  for (const p of a) {
    let best = -1, d = Infinity;
    b.forEach((q, j) => { const e = Math.hypot(p[0] - q[0], p[1] - q[1]); if (!used.has(j) && e < d) { d = e; best = j; } });
    used.add(best);
    assert.ok(d <= tol * scale, `${what}: pole ${p} is ${d} from the nearest of ${JSON.stringify(b)}`);
  }
}

function checkAgainstOctave(an, K, o, what, { preview = true } = {}) {
  const m = an.margins;
  const [gmDb, pm, wpc, wgc] = o.margins;
  if (Number.isFinite(gmDb)) {
    assert.ok(relClose(m.gain_margin_db, gmDb, 1e-6), `${what}: gain margin ${m.gain_margin_db} dB, Octave ${gmDb} dB`);
    assert.ok(relClose(m.phase_crossover_rad_s, wpc, 1e-6), `${what}: phase crossover ${m.phase_crossover_rad_s}, Octave ${wpc}`);
  } else {
    assert.equal(m.gain_margin_db, null, `${what}: Octave has no phase crossover, the server ${m.gain_margin_db} dB`);
    assert.equal(m.phase_crossover_rad_s, null);
  }
  assert.ok(relClose(m.phase_margin_deg, pm, 1e-6), `${what}: phase margin ${m.phase_margin_deg} deg, Octave ${pm} deg`);
  assert.ok(relClose(m.gain_crossover_rad_s, wgc, 1e-6), `${what}: gain crossover ${m.gain_crossover_rad_s}, Octave ${wgc}`);
  // damp: each pole's w_n and zeta, matched by the pole.
  const oct = o.damp_re.map((re, i) => ({ p: [re, o.damp_im[i]], wn: o.damp_wn[i], zeta: o.damp_zeta[i] }));
  for (const d of an.damping) {
    const q = oct.reduce((a, b) => (Math.hypot(b.p[0] - d.pole[0], b.p[1] - d.pole[1]) < Math.hypot(a.p[0] - d.pole[0], a.p[1] - d.pole[1]) ? b : a));
    assert.ok(relClose(d.natural_frequency_rad_s, q.wn, 1e-7), `${what}: w_n ${d.natural_frequency_rad_s}, Octave ${q.wn}`);
    assert.ok(Math.abs(d.damping_ratio - q.zeta) <= 1e-7, `${what}: zeta ${d.damping_ratio}, Octave ${q.zeta}`);
  }
  // The locus at k = 0.5, 2, 5 (grid points of the default k_max 10).
  const rl = an.root_locus;
  for (const k of [0.5, 2, 5]) {
    const i = rl.k.findIndex((v) => Math.abs(v - k) < 1e-12);
    assert.ok(i >= 0, `${what}: k = ${k} is on the locus grid`);
    const tag = Math.round(10 * k);
    samePoles(rl.branches.map((b) => b[i]), o[`locus_${tag}_re`].map((re, j) => [re, o[`locus_${tag}_im`][j]]), 1e-7, `${what} locus k = ${k}`);
  }
  samePoles(rl.design_poles, an.damping.map((d) => d.pole), 1e-12, `${what}: locus at k = 1`);
  if (!preview) return;
  const p = an.preview;
  assert.ok(relClose(p.peak_abs_u_v, o.peak[0], 1e-7), `${what}: peak |u| ${p.peak_abs_u_v} V, Octave ${o.peak[0]} V`);
  assert.ok(Math.abs(p.balance_time_s - o.tb[0]) <= 1.5e-3, `${what}: t_b ${p.balance_time_s} s, Octave ${o.tb[0]} s`);
  assert.ok(Math.abs(p.overshoot_percent - o.overshoot[0]) <= 1e-4 * Math.max(1, o.overshoot[0]), `${what}: overshoot ${p.overshoot_percent} %, Octave ${o.overshoot[0]} %`);
  for (const j of [500, 1000, 2000]) {
    const i = p.t.findIndex((t) => Math.abs(t - j * 1e-3) < 1e-9);
    assert.ok(i >= 0, `${what}: t = ${j} ms among the preview's points`);
    S.states.forEach((s, c) => {
      const want = o[`x_${j}`][c];
      assert.ok(Math.abs(p.x[s][i] - want) <= 1e-6 * Math.max(1, Math.abs(want)), `${what}: ${s}(${j} ms) = ${p.x[s][i]}, Octave ${want}`);
    });
  }
}

test('the API\'s margins, damping, locus and preview equal Octave\'s margin, damp, eig and lsim (LQR1, SFC2, lqrd)', async () => {
  const results = {};
  for (const [name, spec] of [['LQR1', LQR1], ['SFC2', SFC2]]) {
    const r = await design({ ...spec, analysis: { x0: X0, saturation_v: 6 } });
    const o = octave(octaveLoop(r.K));
    checkAgainstOctave(r.analysis, r.K, o, name);
    results[name] = { margins: r.analysis.margins, octave: o.margins, peak: r.analysis.preview.peak_abs_u_v, octavePeak: o.peak[0] };
  }
  // The example: SFC2 from the seed start needs about 264 V in the linear loop.
  assert.ok(Math.abs(results.SFC2.peak - 264) < 0.5, `SFC2 peak ${results.SFC2.peak} V`);
  const sfc2 = await design({ ...SFC2, analysis: { x0: X0, saturation_v: 6 } });
  assert.equal(sfc2.analysis.preview.exceeds_saturation, true);
  // A discrete design: lqrd at 50 ms, against Octave's own c2d of the seed plant.
  const lqrd = await design({ ...LQR1, method: 'lqrd', Ts: 0.05, analysis: { x0: X0 } });
  assert.equal(lqrd.analysis.domain, 'discrete');
  checkAgainstOctave(lqrd.analysis, lqrd.K, octave(octaveLoop(lqrd.K, { Ts: 0.05 })), 'lqrd LQR1 50 ms', { preview: false });
  results.lqrd_50ms = { margins: lqrd.analysis.margins };
  // At 10 ms (and 20 ms) Octave's margin finds no gain crossover (its unit-circle roots bunch near z = 1
  // and miss its tolerance): the server's crossings are checked on Octave's own frequency
  // response there instead: |L| = 1 at w_gc with the phase margin's phase, L real at w_pc.
  const fast = await design({ ...LQR1, method: 'lqrd', Ts: 0.01, analysis: {} });
  const fm = fast.analysis.margins;
  assert.ok(fm.gain_crossover_rad_s > 5 && fm.gain_crossover_rad_s < 12, `10 ms: gain crossover ${fm.gain_crossover_rad_s} rad/s (20 ms and continuous: about 8.2)`);
  const fr = octave(`A = ${mat(S.A)}; B = ${mat(S.B)}; K = ${mat(fast.K)};
[Ad, Bd] = ssdata(c2d(ss(A, B, eye(4), 0), 0.01)); L = ss(Ad, Bd, K, 0, 0.01);
h = freqresp(L, [${fm.gain_crossover_rad_s}, ${fm.phase_crossover_rad_s}]);
printf('OUT gc %.17g %.17g\\n', abs(h(1)), 180 + angle(h(1)) * 180 / pi);
printf('OUT pc %.17g %.17g\\n', real(h(2)), imag(h(2)));`);
  assert.ok(Math.abs(fr.gc[0] - 1) <= 1e-8, `10 ms: Octave's |L(w_gc)| = ${fr.gc[0]}`);
  assert.ok(Math.abs(fr.gc[1] - fm.phase_margin_deg) <= 1e-6, `10 ms: Octave's 180 + arg L(w_gc) = ${fr.gc[1]}, the server's PM ${fm.phase_margin_deg}`);
  assert.ok(Math.abs(fr.pc[1]) <= 1e-9 * Math.abs(fr.pc[0]) && fr.pc[0] < 0, `10 ms: Octave's L(w_pc) = ${fr.pc}`);
  assert.ok(relClose(20 * Math.log10(-1 / fr.pc[0]), fm.gain_margin_db, 1e-8), `10 ms: gain margin ${fm.gain_margin_db} dB, Octave's L(w_pc) gives ${20 * Math.log10(-1 / fr.pc[0])}`);
  results.lqrd_10ms = { margins: fm };
  console.log(`measured: ${JSON.stringify(results)}`);
});

test('the page shows SFC2\'s analysis: the 264 V sentence, margins, locus, damping equal to the API\'s', async () => {
  const { page, problems } = await openDashboard(lab.browser.context, lab.server.url);
  await page.setViewportSize({ width: 1366, height: 768 });
  await page.selectOption('#plant-select', 'seesaw');
  await page.waitForSelector('#matrix-A td');
  await page.click('#x0-preset-seed');
  await page.fill('#saturation-input', '6');
  await page.selectOption('#method-select', 'place');
  await page.selectOption('#domain-select', 'continuous');
  for (let k = 0; k < SFC2.poles.length; k += 1) {
    await page.fill(`input[data-pole-re="${k}"]`, String(SFC2.poles[k][0]));
    await page.fill(`input[data-pole-im="${k}"]`, String(SFC2.poles[k][1]));
  }
  // The page's own analysis request: what it shows must be that answer, exactly.
  const answered = page.waitForResponse((r) => r.url().endsWith('/api/design') && (r.request().postData() || '').includes('"analysis"'));
  await pressDesign(page);
  assert.equal(await page.textContent('#design-error'), '');
  const pageRequest = JSON.parse((await answered).request().postData());
  const api = (await (await answered).json()).analysis;
  // It previews from the Run panel's start and limit.
  assert.equal(pageRequest.analysis.saturation_v, 6);
  pageRequest.analysis.x0.forEach((v, i) => assert.ok(Math.abs(v - X0[i]) <= 1e-9, `x0[${i}] = ${v}, the seed's ${X0[i]}`));
  // The same numbers as the API gives for the seed's SFC2 spec (to rounding: the page's pole
  // list may differ from the seed's in order).
  const direct = (await design({ ...SFC2, analysis: { x0: X0, saturation_v: 6 } })).analysis;
  assert.ok(relClose(api.preview.peak_abs_u_v, direct.preview.peak_abs_u_v, 1e-9));
  assert.ok(relClose(api.margins.gain_margin_db, direct.margins.gain_margin_db, 1e-9));
  assert.ok(relClose(api.margins.phase_margin_deg, direct.margins.phase_margin_deg, 1e-9));
  // The section is reached and opened with the keyboard.
  await page.focus('#dp-analysis > summary');
  await page.keyboard.press('Enter');
  assert.equal(await page.evaluate(() => document.getElementById('dp-analysis').open), true);
  await page.waitForFunction(() => !document.getElementById('analysis-body').hidden && document.getElementById('analysis-peak').dataset.peakV);
  await page.locator('#analysis-peak').scrollIntoViewIfNeeded();
  await shot(page, 'preview');

  // Preview: the sentence and its numbers.
  const sentence = (await page.textContent('#analysis-peak')).trim();
  assert.equal(sentence, 'The linear loop needs 264 V; the rig clips at 6 V.');
  assert.equal(Number(await page.getAttribute('#analysis-peak', 'data-peak-v')), api.preview.peak_abs_u_v);
  assert.equal(Number(await page.getAttribute('#analysis-preview-plot', 'data-tb')), api.preview.balance_time_s);
  assert.equal(Number(await page.getAttribute('#analysis-tb', 'data-value')), api.preview.balance_time_s);
  assert.ok(await page.$('#analysis-preview-plot line.vline.tb'), 'the t_b marker is drawn');
  assert.equal((await page.$$('#analysis-preview-u line.hline.sat')).length, 2, 'the +-6 V lines are drawn');
  assert.match(await page.textContent('#analysis-step'), /x_c reference/);
  // Margins.
  const md = await page.$eval('#analysis-margins-text', (e) => ({ ...e.dataset, text: e.textContent }));
  assert.equal(Number(md.gmDb), api.margins.gain_margin_db);
  assert.equal(Number(md.pmDeg), api.margins.phase_margin_deg);
  assert.equal(Number(md.wpc), api.margins.phase_crossover_rad_s);
  assert.equal(Number(md.wgc), api.margins.gain_crossover_rad_s);
  assert.ok(md.text.includes(`Gain margin ${Number(api.margins.gain_margin_db.toPrecision(4))} dB`), md.text);
  assert.ok(md.text.includes(`phase margin ${Number(api.margins.phase_margin_deg.toPrecision(4))}°`), md.text);
  assert.equal(Number(await page.getAttribute('#bode-mag polyline.series', 'data-points')), api.bode.w_rad_s.length);
  assert.equal((await page.$$('#bode-phase line.vline.wgc, #bode-phase line.vline.wpc')).length, 2, 'both crossovers marked');
  // Locus: the design's poles marked, the slider moved to its end with the keyboard.
  const marked = await page.$$eval('#locus-plot circle.locus-design', (els) => els.map((e) => [Number(e.dataset.re), Number(e.dataset.im)]));
  assert.deepEqual(marked, api.root_locus.design_poles);
  await page.locator('#analysis-locus').scrollIntoViewIfNeeded();
  await page.focus('#locus-k');
  await page.keyboard.press('End');
  const last = api.root_locus.k.length - 1;
  assert.equal(Number(await page.getAttribute('#locus-k-value', 'data-value')), api.root_locus.k[last]);
  const atEnd = await page.$$eval('#locus-k-poles li', (els) => els.map((e) => [Number(e.dataset.re), Number(e.dataset.im)]));
  assert.deepEqual(atEnd, api.root_locus.branches.map((b) => b[last]));
  await shot(page, 'locus');
  // Damping table.
  const rows = await page.$$eval('#analysis-damping tbody tr', (trs) => trs.map((tr) => ({
    pole: [Number(tr.dataset.re), Number(tr.dataset.im)],
    zeta: Number(tr.querySelector('[data-col="zeta"]').dataset.value),
    wn: Number(tr.querySelector('[data-col="wn"]').dataset.value),
  })));
  assert.deepEqual(rows, api.damping.map((d) => ({ pole: d.pole, zeta: d.damping_ratio, wn: d.natural_frequency_rad_s })));
  await page.locator('#analysis-damping').scrollIntoViewIfNeeded();
  await shot(page, 'damping');
  // The page still fits: no page scroll at 1366x768 with the section open.
  const fit = await page.evaluate(() => ({ h: document.documentElement.scrollHeight, ih: innerHeight, y: scrollY }));
  assert.ok(fit.h <= fit.ih, `the page is ${fit.h} px tall in ${fit.ih} px`);
  assert.equal(fit.y, 0);
  // axe on the section: no serious or critical finding.
  await page.addScriptTag({ path: path.join(repo, 'node_modules', 'axe-core', 'axe.min.js') });
  const found = await page.evaluate(async () => {
    const r = await window.axe.run(document.getElementById('dp-analysis'), { resultTypes: ['violations'] });
    return r.violations.filter((x) => x.impact === 'serious' || x.impact === 'critical').map((x) => `${x.id}: ${x.help} ${x.nodes.map((n) => n.target.join(' ')).join(', ')}`);
  });
  assert.deepEqual(found, []);
  assert.deepEqual(problems, []);
});

test('a changed start in the Run panel is previewed on Update', async () => {
  const { page } = await openDashboard(lab.browser.context, lab.server.url);
  await page.selectOption('#plant-select', 'seesaw');
  await page.waitForSelector('#matrix-A td');
  await page.click('#x0-preset-seed');
  await page.selectOption('#method-select', 'place');
  for (let k = 0; k < SFC2.poles.length; k += 1) {
    await page.fill(`input[data-pole-re="${k}"]`, String(SFC2.poles[k][0]));
    await page.fill(`input[data-pole-im="${k}"]`, String(SFC2.poles[k][1]));
  }
  await pressDesign(page);
  await page.evaluate(() => { document.getElementById('dp-analysis').open = true; });
  await page.waitForFunction(() => document.getElementById('analysis-peak').dataset.peakV);
  const before = Number(await page.getAttribute('#analysis-peak', 'data-peak-v'));
  // The cart at 0 and a limit of 12 V in the Run panel, then Update.
  await page.fill('#x0-input-0', '0');
  await page.fill('#saturation-input', '12');
  const answered = page.waitForResponse((r) => r.url().endsWith('/api/design') && (r.request().postData() || '').includes('"analysis"'));
  await page.click('#analysis-refresh');
  const sent = JSON.parse((await answered).request().postData()).analysis;
  assert.equal(sent.x0[0], 0);
  assert.equal(sent.saturation_v, 12);
  const api = (await (await answered).json()).analysis;
  await page.waitForFunction((b) => Number(document.getElementById('analysis-peak').dataset.peakV) !== b, before);
  const after = Number(await page.getAttribute('#analysis-peak', 'data-peak-v'));
  assert.equal(after, api.preview.peak_abs_u_v);
  assert.equal(await page.getAttribute('#analysis-peak', 'data-saturation-v'), '12');
  // At least |u(0)| = |K_theta theta_0| (the cart at 0, at rest), and less than from the seed start.
  const K = (await design(SFC2)).K[0];
  assert.ok(after >= Math.abs(K[1] * sent.x0[1]) * (1 - 1e-12), `peak ${after} V below |K_theta theta0| = ${Math.abs(K[1] * sent.x0[1])} V`);
  assert.ok(after < before, `peak ${after} V from the cart at 0, ${before} V from the seed start`);
});
