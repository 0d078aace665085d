// The browser test of `dtx markers edit` (ctest "editor: dtx markers edit in
// headless chromium"): starts the editor on horse -> camel with the 107
// markers of tests/data/sumner, drives Debian's chromium through
// puppeteer-core, deletes three pairs and makes them again by clicking their
// vertices, moves a pair's end, undoes, mirrors, fits, saves and says done; checks the saved file, the exit code
// and that the page logged no error; keeps a screenshot.
//
//   node tests/js/markers_editor.mjs --dtx build/dtx --data tests/data --out build/tests/artifacts

import { spawn } from 'node:child_process';
import fs from 'node:fs';
import path from 'node:path';

const need = (what) => { console.error(`${what} is needed for this test: scripts/deps.sh installs it (Debian's chromium, npm install in tests/js)`); process.exit(1); };
const puppeteer = (await import('puppeteer-core').catch(() => need('npm puppeteer-core (tests/js/package.json)'))).default;

const arg = (name) => {
  const i = process.argv.indexOf(name);
  if (i < 0 || i + 1 >= process.argv.length) throw new Error(`usage: markers_editor.mjs --dtx EXE --data DIR --out DIR (${name} missing)`);
  return process.argv[i + 1];
};
const dtx = arg('--dtx'), data = arg('--data'), out = arg('--out');
const chromium = process.env.CHROMIUM || '/usr/bin/chromium';
if (!fs.existsSync(chromium)) need(chromium);
fs.mkdirSync(out, { recursive: true });
const saved = path.join(out, 'markers-editor.json');
fs.rmSync(saved, { force: true });

function check(cond, what) {
  if (!cond) throw new Error('check failed: ' + what);
  console.log('ok: ' + what);
}

// The editor process and the URL it prints.
function startEditor() {
  const sumner = path.join(data, 'sumner');
  const child = spawn(dtx, ['markers', 'edit', path.join(sumner, 'horse-reference.obj'), path.join(sumner, 'camel-reference.obj'),
    '--markers', path.join(sumner, 'horse-camel.cons'), '-o', saved], { stdio: ['ignore', 'pipe', 'pipe'] });
  let stdout = '', stderr = '';
  child.stderr.on('data', (d) => { stderr += d; });
  const exited = new Promise((resolve) => child.on('exit', (code, signal) => resolve({ code, signal, stdout, stderr })));
  const url = new Promise((resolve, reject) => {
    child.stdout.on('data', (d) => {
      stdout += d;
      const m = stdout.match(/open (http:\/\/127\.0\.0\.1:\d+\/\?token=[0-9a-f]{32})/);
      if (m) resolve(m[1]);
    });
    exited.then((r) => reject(new Error(`dtx markers edit exited (${r.code}) before printing its URL: ${r.stderr}`)));
  });
  return { child, url, exited };
}

const editor = startEditor();
let browser;
const problems = [];
try {
  const url = await editor.url;
  browser = await puppeteer.launch({
    executablePath: chromium,
    headless: true,
    args: ['--no-sandbox', '--use-angle=swiftshader', '--enable-unsafe-swiftshader', '--window-size=1400,800'],
    defaultViewport: { width: 1400, height: 800 },
  });
  const page = await browser.newPage();
  page.on('console', (m) => { if (m.type() === 'error') problems.push('console: ' + m.text()); });
  page.on('pageerror', (e) => problems.push('page error: ' + e.message));
  page.on('requestfailed', (r) => problems.push('request failed: ' + r.url()));
  page.on('response', (r) => { if (r.status() >= 400) problems.push(`HTTP ${r.status()}: ${r.url()}`); });

  await page.goto(url);
  await page.waitForFunction(() => window.dtxEditor && window.dtxEditor.ready, { timeout: 60000 });
  const pairs = () => page.evaluate(() => window.dtxEditor.pairs());
  let p = await pairs();
  check(p.length === 107, `the 107 horse-camel markers preloaded (${p.length})`);

  // Three of the preloaded pairs whose two vertices a click can reach: deleted
  // (a row click and the Delete key; a marker click and the Delete button),
  // then made again by clicking their vertices.
  const picks = await page.evaluate(() => window.dtxEditor.clickablePairs(3));
  check(picks.length === 3, `three preloaded pairs with both vertices in view (${JSON.stringify(picks.map((c) => c.index))})`);
  await page.click(`#pairs tbody tr[data-index="${picks[0].index}"]`);
  check(await page.evaluate(() => window.dtxEditor.selected()) === picks[0].index, 'a row click selects its pair');
  await page.keyboard.press('Delete');
  for (const c of picks.slice(1)) {
    const i = (await pairs()).findIndex((q) => q.source === c.source && q.target === c.target);
    const at = await page.evaluate((v) => window.dtxEditor.project('source', v), c.source);
    await page.mouse.click(at.x, at.y);
    const now = await page.evaluate(() => [window.dtxEditor.selected(), document.querySelector('#status').textContent]);
    check(now[0] === i, `a click on pair ${i}'s marker selects it (${now})`);
    await page.click('#delete');
  }
  p = await pairs();
  check(p.length === 104 && picks.every((c) => !p.some((q) => q.source === c.source && q.target === c.target)),
    'the three pairs are deleted');
  await page.keyboard.press('Escape');
  const src = [], tgt = [];
  for (const c of picks) {
    src.push({ vertex: c.source, ...(await page.evaluate((v) => window.dtxEditor.project('source', v), c.source)) });
    tgt.push({ vertex: c.target, ...(await page.evaluate((v) => window.dtxEditor.project('target', v), c.target)) });
  }
  // move: with pair 0 selected, a click on a (now free) source vertex moves
  // its source end there; Ctrl+Z moves it back
  const before = (await pairs())[0];
  await page.click('#pairs tbody tr[data-index="0"]');
  await page.mouse.click(src[0].x, src[0].y);
  let moved = (await pairs())[0];
  check(moved.source === src[0].vertex && moved.target === before.target, `a click moves the selected pair's source end (to ${moved.source})`);
  await page.keyboard.down('Control');
  await page.keyboard.press('z');
  await page.keyboard.up('Control');
  moved = (await pairs())[0];
  check(moved.source === before.source && moved.target === before.target, 'Ctrl+Z moves it back');
  await page.keyboard.press('Escape');

  for (let i = 0; i < 3; ++i) {
    await page.mouse.click(src[i].x, src[i].y);
    await page.mouse.click(tgt[i].x, tgt[i].y);
  }
  p = await pairs();
  check(p.length === 107, `three clicked pairs added (${p.length})`);
  for (let i = 0; i < 3; ++i)
    check(p[104 + i].source === src[i].vertex && p[104 + i].target === tgt[i].vertex,
      `pair ${104 + i} is source vertex ${src[i].vertex}, target vertex ${tgt[i].vertex}`);

  // undo the last pair (Ctrl+Z), then make it again
  await page.keyboard.down('Control');
  await page.keyboard.press('z');
  await page.keyboard.up('Control');
  check((await pairs()).length === 106, 'Ctrl+Z undoes the last pair');
  await page.mouse.click(src[2].x, src[2].y);
  await page.mouse.click(tgt[2].x, tgt[2].y);
  check((await pairs()).length === 107, 'the pair made again');

  // mirror the clicked pair farthest from the source's symmetry plane: its
  // mirror image joins the list
  const session = await page.evaluate(async () => (await fetch('/api/session', { headers: { 'X-Dtx-Token': new URLSearchParams(location.search).get('token') } })).json());
  const off = async (i) => {
    const x = await page.evaluate((v) => window.dtxEditor.position('source', v), p[i].source);
    return Math.abs(x[session.source.symmetry.axis] - session.source.symmetry.offset);
  };
  p = await pairs();
  let far = 104;
  for (const i of [105, 106]) if ((await off(i)) > (await off(far))) far = i;
  await page.click(`#pairs tbody tr[data-index="${far}"]`);
  await page.click('#mirror');
  p = await pairs();
  const mirrored = p.length === 108 ? p[107] : null;
  check(mirrored !== null, 'Mirror adds the mirror image of the selected pair');
  for (const side of ['source', 'target']) {
    const plane = session[side].symmetry;
    const a = await page.evaluate((s, v) => window.dtxEditor.position(s, v), side, p[far][side]);
    const b = await page.evaluate((s, v) => window.dtxEditor.position(s, v), side, mirrored[side]);
    const reflected = a.slice();
    reflected[plane.axis] = 2 * plane.offset - a[plane.axis];
    const d = Math.hypot(...reflected.map((x, k) => x - b[k]));
    check(d < 0.03 * session[side].diagonal, `${side}: the mirrored vertex lies at the reflection (${(d / session[side].diagonal).toFixed(4)} of the diagonal)`);
  }
  await page.keyboard.press('Escape');

  // the fit: figures on the page, the fitted source over the target
  await page.click('#fit');
  await page.waitForFunction(() => window.dtxEditor.lastFit !== null && document.querySelector('#status').className !== '', { timeout: 120000 });
  const fit = await page.evaluate(() => window.dtxEditor.lastFit);
  check(fit.ok === true, 'the fit ran: ' + (fit.error || ''));
  check(fit.fit.mean_distance < 0.01, `fit mean distance ${fit.fit.mean_distance.toFixed(5)} of the target diagonal`);
  check(fit.check.entries.length === 108, 'the markers check covered every pair');
  const figures = await page.$eval('#figures', (e) => e.textContent);
  check(figures.includes('mean distance') && figures.includes('flipped triangles'), 'the figures are shown');
  check(await page.$eval('#show-fit', (e) => e.checked), 'the fitted source is shown over the target');
  await page.$eval('#panel', (e) => { e.scrollTop = 0; });  // the figures in the screenshot
  await page.screenshot({ path: path.join(out, 'markers-editor.png') });

  // save: position markers at the clicked vertices
  await page.click('#save');
  await page.waitForFunction(() => document.querySelector('#status').textContent.startsWith('saved'), { timeout: 30000 });
  const file = JSON.parse(fs.readFileSync(saved, 'utf8'));
  check(file.format === 'dtx-markers' && file.markers.length === 108, `saved ${file.markers.length} markers`);
  const close = (a, b) => Math.hypot(a[0] - b[0], a[1] - b[1], a[2] - b[2]) < 1e-5;
  for (let i = 0; i < 3; ++i) {
    const m = file.markers[104 + i];
    check(Array.isArray(m.source) && Array.isArray(m.target), `marker ${104 + i} holds positions`);
    const s = await page.evaluate((v) => window.dtxEditor.position('source', v), src[i].vertex);
    const t = await page.evaluate((v) => window.dtxEditor.position('target', v), tgt[i].vertex);
    check(close(m.source, s) && close(m.target, t), `marker ${104 + i} at the clicked vertices`);
  }
  check(fs.readdirSync(out).every((n) => !n.includes('.tmp-')), 'no temporary left beside the file');

  // done: the page stops the server, dtx exits 0
  await page.click('#done');
  const r = await editor.exited;
  check(r.code === 0, `dtx markers edit exited ${r.code} after Done (${r.stderr.trim()})`);
  check(r.stdout.includes('markers saved to'), 'it says the markers were saved');
  check(problems.length === 0, 'no console errors, page errors or failed requests' + (problems.length ? ':\n  ' + problems.join('\n  ') : ''));
  console.log('screenshot: ' + path.join(out, 'markers-editor.png'));
} catch (e) {
  console.error(String(e.stack || e));
  if (problems.length) console.error(problems.join('\n'));
  process.exitCode = 1;
} finally {
  if (browser) await browser.close();
  if (editor.child.exitCode === null) editor.child.kill('SIGTERM');
}
