// Benchmark of the marker editor's page (docs/benchmarks.md, "Marker editor"):
// for each mesh pair, starts `dtx markers edit`, opens the page in headless
// chromium (puppeteer-core from tests/js), and prints the load time (session,
// both meshes as binary, first frames drawn), the frame intervals while the
// target view orbits (and the page's own time per frame, the render call), the same with
// the mesh hidden (the view's own cost), and the time of one click's pick
// (raycast + snap) on the target. Prints figures; asserts nothing.
//
//   node bench/markers_editor.mjs build/dtx [FRAMES]
//
// Headless chromium renders WebGL with SwiftShader (on the CPU), so frame
// times here are an upper bound of a desktop GPU's.

import { spawn } from 'node:child_process';
import { createRequire } from 'node:module';
import os from 'node:os';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

const repo = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '..');
const puppeteer = createRequire(path.join(repo, 'tests/js/package.json'))('puppeteer-core');
const dtx = process.argv[2] || path.join(repo, 'build/dtx');
const frames = Number(process.argv[3] || 120);
const sumner = path.join(repo, 'tests/data/sumner');
const cases = [
  ['horse -> camel', 'horse-reference.obj', 'camel-reference.obj'],
  ['camel -> camel', 'camel-reference.obj', 'camel-reference.obj'],
];

const quantile = (xs, q) => { const s = [...xs].sort((a, b) => a - b); return s[Math.min(s.length - 1, Math.floor(q * s.length))]; };

function start(src, tgt) {
  const out = path.join(os.tmpdir(), `dtx-bench-editor-${process.pid}.json`);
  const child = spawn(dtx, ['markers', 'edit', path.join(sumner, src), path.join(sumner, tgt), '-o', out], { stdio: ['ignore', 'pipe', 'inherit'] });
  const url = new Promise((resolve, reject) => {
    let text = '';
    child.stdout.on('data', (d) => { text += d; const m = text.match(/open (http\S+)/); if (m) resolve(m[1]); });
    child.on('exit', (c) => reject(new Error('dtx exited ' + c)));
  });
  return { child, url };
}

const browser = await puppeteer.launch({
  executablePath: process.env.CHROMIUM || '/usr/bin/chromium', headless: true,
  args: ['--no-sandbox', '--use-angle=swiftshader', '--enable-unsafe-swiftshader'], defaultViewport: { width: 1400, height: 800 },
});
console.log(`chromium ${await browser.version()}, viewport 1400x800, ${frames} frames orbiting the target view`);
console.log('case            | target tris | mesh bytes | load ms | frame ms median / p95 | render() ms median | mesh hidden: frame / render() | pick ms (mean of 20)');
try {
  for (const [name, src, tgt] of cases) {
    const e = start(src, tgt);
    const url = await e.url;
    const page = await browser.newPage();
    const t0 = Date.now();
    await page.goto(url);
    await page.waitForFunction(() => window.dtxEditor && window.dtxEditor.ready, { timeout: 120000 });
    const wall = Date.now() - t0;
    const r = await page.evaluate(async (n) => {
      const h = window.dtxEditor;
      const full = await h.spin('target', n);
      const empty = await h.spin('target', n, true);
      const el = document.querySelector('#view-target canvas').getBoundingClientRect();
      const t = performance.now();
      for (let i = 0; i < 20; ++i) h.pickAt('target', el.left + el.width / 2, el.top + el.height / 2 + i);
      return { full, empty, pick: (performance.now() - t) / 20, stats: h.stats };
    }, frames);
    const tris = await page.evaluate(async () => (await (await fetch('/api/session', { headers: { 'X-Dtx-Token': new URLSearchParams(location.search).get('token') } })).json()).target.triangles);
    const q = (xs, p) => quantile(xs, p).toFixed(1);
    console.log(`${name.padEnd(15)} | ${String(tris).padStart(11)} | ${String(r.stats.meshBytes).padStart(10)} | ${r.stats.loadMs.toFixed(0).padStart(7)} | ` +
      `${q(r.full.intervals, 0.5)} / ${q(r.full.intervals, 0.95)} | ${q(r.full.draws, 0.5)} | ${q(r.empty.intervals, 0.5)} / ${q(r.empty.draws, 0.5)} | ` +
      `${r.pick.toFixed(2)}`);
    console.log(`  (${r.stats.renderer}; scripts started ${r.stats.scriptMs.toFixed(0)} ms after navigation, goto to ready ${wall} ms)`);
    await page.close();
    e.child.kill('SIGTERM');
  }
} finally {
  await browser.close();
}
