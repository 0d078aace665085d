// dtx markers edit: the page's logic (docs/markers.md, "The editor").
// Two views, one per rest mesh in its own world frame; the meshes arrive as
// binary (Float32 positions, Uint32 triangles) into BufferGeometry. Picking
// raycasts only on a click (never per mouse move), so a 44K-triangle mesh
// costs one triangle scan per click; views render on demand.

import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';

const TOKEN = new URLSearchParams(location.search).get('token') || '';
const SIDES = ['source', 'target'];
const COLORS = { pair: 0x3fb950, selected: 0xf0c000, pending: 0xff7b00, flagged: 0xff4040 };
const UNDO_LIMIT = 500;
const CLICK_SLOP = 4;  // pixels a press may move and still count as a click

const state = {
  session: null,
  pairs: [],          // {source, target, name}
  pending: null,      // {side, vertex}: the first end of a pair being made
  selected: -1,
  undo: [],
  dirty: false,
  check: null,        // the last fit's markers check, valid while !stale
  stale: true,
};
const views = {};
const stats = { scriptMs: performance.now(), loadMs: 0, meshBytes: 0, renderer: '' };

// The WebGL implementation's name, from a throw-away context.
function glRenderer() {
  const gl = document.createElement('canvas').getContext('webgl2');
  if (!gl) return '';
  const info = gl.getExtension('WEBGL_debug_renderer_info');
  const name = String(gl.getParameter(info ? info.UNMASKED_RENDERER_WEBGL : gl.RENDERER));
  const lose = gl.getExtension('WEBGL_lose_context');
  if (lose) lose.loseContext();
  return name;
}
stats.renderer = glRenderer();
const SOFTWARE_GL = /swiftshader|llvmpipe|softpipe|software/i.test(stats.renderer);

function api(path, options = {}) {
  return fetch(path, { ...options, headers: { 'X-Dtx-Token': TOKEN, ...(options.headers || {}) } });
}

function setStatus(text, kind = '') {
  const el = document.getElementById('status');
  el.textContent = text;
  el.className = kind;
}

// ---- views ----

class View {
  constructor(side, info, positions, index) {
    this.side = side;
    this.info = info;
    this.positions = positions;
    this.el = document.getElementById('view-' + side);
    this.el.querySelector('.path').textContent = `${info.path} (${info.vertices} vertices, ${info.triangles} triangles)`;
    // A software rasterizer (SwiftShader, llvmpipe: headless chromium, remote
    // desktops) pays 2.3x for MSAA and 4x for a hi-DPI canvas (measured,
    // docs/benchmarks.md): there without either.
    this.renderer = new THREE.WebGLRenderer({ antialias: !SOFTWARE_GL });
    this.renderer.setPixelRatio(SOFTWARE_GL ? 1 : window.devicePixelRatio);
    this.el.appendChild(this.renderer.domElement);
    this.scene = new THREE.Scene();
    this.scene.background = new THREE.Color(0x1e1f22);
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x404040, 1.6));

    const geometry = new THREE.BufferGeometry();
    geometry.setAttribute('position', new THREE.BufferAttribute(positions, 3));
    geometry.setIndex(new THREE.BufferAttribute(index, 1));
    geometry.computeVertexNormals();
    geometry.computeBoundingSphere();
    this.geometry = geometry;
    // Lambert, not Standard: half the fragment cost (software GL), enough to see the shape
    this.material = new THREE.MeshLambertMaterial({ color: 0xb8b0a8, side: THREE.DoubleSide });
    this.mesh = new THREE.Mesh(geometry, this.material);
    this.scene.add(this.mesh);

    const sphere = geometry.boundingSphere;
    this.radius = sphere.radius;
    this.camera = new THREE.PerspectiveCamera(35, 1, sphere.radius * 0.01, sphere.radius * 100);
    // a three-quarter view from +z (front for Y-up assets), a little above
    this.camera.position.copy(sphere.center).add(new THREE.Vector3(0.45, 0.25, 1).normalize().multiplyScalar(sphere.radius * 3.2));
    this.light = new THREE.DirectionalLight(0xffffff, 1.6);
    this.camera.add(this.light);
    this.scene.add(this.camera);
    this.controls = new OrbitControls(this.camera, this.renderer.domElement);
    this.controls.target.copy(sphere.center);
    this.controls.update();
    this.controls.addEventListener('change', () => this.requestRender());

    this.markers = new THREE.Group();
    this.scene.add(this.markers);
    this.markerGeometry = new THREE.SphereGeometry(this.radius * 0.012, 12, 8);
    this.fitted = null;
    this.raycaster = new THREE.Raycaster();
    this.pendingRender = false;

    const canvas = this.renderer.domElement;
    canvas.addEventListener('pointerdown', (e) => { this.down = { x: e.clientX, y: e.clientY, button: e.button }; });
    canvas.addEventListener('pointerup', (e) => {
      const d = this.down;
      this.down = null;
      if (!d || d.button !== 0 || Math.hypot(e.clientX - d.x, e.clientY - d.y) > CLICK_SLOP) return;
      onClick(this, e.clientX, e.clientY);
    });
    new ResizeObserver(() => this.resize()).observe(this.el);
    this.resize();
  }

  resize() {
    const w = Math.max(1, this.el.clientWidth), h = Math.max(1, this.el.clientHeight);
    this.renderer.setSize(w, h, false);
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
    this.requestRender();
  }

  requestRender() {
    if (this.pendingRender) return;
    this.pendingRender = true;
    requestAnimationFrame(() => {
      this.pendingRender = false;
      this.renderer.render(this.scene, this.camera);
    });
  }

  vertex(v) {
    const p = this.positions;
    return new THREE.Vector3(p[3 * v], p[3 * v + 1], p[3 * v + 2]);
  }

  nearestVertex(point) {
    const p = this.positions;
    let best = -1, bestD = Infinity;
    for (let v = 0, n = p.length / 3; v < n; ++v) {
      const dx = p[3 * v] - point.x, dy = p[3 * v + 1] - point.y, dz = p[3 * v + 2] - point.z;
      const d = dx * dx + dy * dy + dz * dz;
      if (d < bestD) { bestD = d; best = v; }
    }
    return best;
  }

  ndc(clientX, clientY) {
    const r = this.renderer.domElement.getBoundingClientRect();
    return new THREE.Vector2(((clientX - r.left) / r.width) * 2 - 1, -((clientY - r.top) / r.height) * 2 + 1);
  }

  // What a click at (clientX, clientY) hits: a marker (pair index) first,
  // else the mesh's vertex nearest to the hit point among the hit triangle's.
  // `except`: a pair whose markers count as gone (the test hook).
  pick(clientX, clientY, except = -1) {
    this.raycaster.setFromCamera(this.ndc(clientX, clientY), this.camera);
    const markers = this.markers.children.filter((m) => m.userData.pair !== except);
    const hitMarker = this.raycaster.intersectObjects(markers, false)[0];
    if (hitMarker && hitMarker.object.userData.pair !== undefined) return { pair: hitMarker.object.userData.pair };
    const hit = this.raycaster.intersectObject(this.mesh, false)[0];
    if (!hit) return {};
    let best = -1, bestD = Infinity;
    for (const v of [hit.face.a, hit.face.b, hit.face.c]) {
      const d = this.vertex(v).distanceToSquared(hit.point);
      if (d < bestD) { bestD = d; best = v; }
    }
    return { vertex: best };
  }

  // Client coordinates of a vertex (for the test hook).
  project(v) {
    const p = this.vertex(v).project(this.camera);
    const r = this.renderer.domElement.getBoundingClientRect();
    return { x: r.left + (p.x + 1) / 2 * r.width, y: r.top + (1 - p.y) / 2 * r.height, inside: Math.abs(p.x) < 1 && Math.abs(p.y) < 1 && p.z < 1 };
  }

  mirror(v) {
    const s = this.info.symmetry;
    const p = this.vertex(v);
    p.setComponent(s.axis, 2 * s.offset - p.getComponent(s.axis));
    return this.nearestVertex(p);
  }

  updateMarkers() {
    for (const m of this.markers.children) m.material.dispose();
    this.markers.clear();
    const add = (v, color, pair) => {
      const m = new THREE.Mesh(this.markerGeometry, new THREE.MeshBasicMaterial({ color, depthTest: true }));
      m.position.copy(this.vertex(v));
      m.userData.pair = pair;
      this.markers.add(m);
    };
    state.pairs.forEach((p, i) => {
      const flagged = !state.stale && state.check && state.check.entries[i] && state.check.entries[i].flagged;
      add(p[this.side], i === state.selected ? COLORS.selected : flagged ? COLORS.flagged : COLORS.pair, i);
    });
    if (state.pending && state.pending.side === this.side) add(state.pending.vertex, COLORS.pending, undefined);
    this.markers.updateMatrixWorld(true);  // picking may come before the next render
    this.requestRender();
  }

  // The fitted source over the target, coloured by distance to the target.
  showFit(fittedPositions, distances, sourceIndex) {
    if (this.fitted) { this.scene.remove(this.fitted); this.fitted.geometry.dispose(); this.fitted.material.dispose(); }
    const geometry = new THREE.BufferGeometry();
    geometry.setAttribute('position', new THREE.BufferAttribute(fittedPositions, 3));
    const colors = new Float32Array(distances.length * 3);
    const c = new THREE.Color();
    for (let i = 0; i < distances.length; ++i) {
      // 0 (blue) .. 1 % of the target's diagonal or more (red)
      const t = Math.min(1, distances[i] / 0.01);
      c.setHSL((1 - t) * 0.66, 0.9, 0.5);
      colors[3 * i] = c.r; colors[3 * i + 1] = c.g; colors[3 * i + 2] = c.b;
    }
    geometry.setAttribute('color', new THREE.BufferAttribute(colors, 3));
    geometry.setIndex(new THREE.BufferAttribute(sourceIndex, 1));
    geometry.computeVertexNormals();
    this.fitted = new THREE.Mesh(geometry, new THREE.MeshLambertMaterial({ vertexColors: true, side: THREE.DoubleSide }));
    this.scene.add(this.fitted);
    this.setFitVisible(true);
  }

  setFitVisible(on) {
    if (!this.fitted) return;
    this.fitted.visible = on;
    this.material.transparent = on;
    this.material.opacity = on ? 0.25 : 1;
    this.material.depthWrite = !on;
    this.material.needsUpdate = true;
    this.requestRender();
  }
}

// ---- editing ----

function change(mutate) {
  state.undo.push(JSON.stringify({ pairs: state.pairs, selected: state.selected }));
  if (state.undo.length > UNDO_LIMIT) state.undo.shift();
  mutate();
  state.dirty = true;
  state.stale = true;
  refresh();
}

function undo() {
  const last = state.undo.pop();
  if (!last) return setStatus('nothing to undo');
  const s = JSON.parse(last);
  state.pairs = s.pairs;
  state.selected = s.selected < state.pairs.length ? s.selected : -1;
  state.pending = null;
  state.dirty = true;
  state.stale = true;
  refresh();
}

function select(i) {
  state.selected = i;
  state.pending = null;
  refresh();
}

function onClick(view, x, y) {
  const hit = view.pick(x, y);
  if (hit.pair !== undefined) return select(hit.pair);
  if (hit.vertex === undefined) {  // the background: deselect
    state.pending = null;
    return select(-1);
  }
  const side = view.side, v = hit.vertex;
  if (state.selected >= 0) {  // move that end of the selected pair
    const i = state.selected;
    if (state.pairs[i][side] !== v) change(() => { state.pairs[i] = { ...state.pairs[i], [side]: v }; });
    return;
  }
  if (!state.pending || state.pending.side === side) {
    state.pending = { side, vertex: v };
    setStatus(`${side} vertex ${v}: now click its match on the ${side === 'source' ? 'target' : 'source'}`);
    return refresh();
  }
  const pair = { source: 0, target: 0, name: '' };
  pair[state.pending.side] = state.pending.vertex;
  pair[side] = v;
  state.pending = null;
  change(() => state.pairs.push(pair));
  setStatus(`pair ${state.pairs.length - 1}: source ${pair.source}, target ${pair.target}`);
}

function deleteSelected() {
  if (state.selected < 0) return setStatus('select a pair first');
  const i = state.selected;
  change(() => { state.pairs.splice(i, 1); state.selected = -1; });
}

// "arm.L" -> "arm.R", "LeftHand" -> "RightHand"; other names get " mirror".
const SWAP = { left: 'right', right: 'left', Left: 'Right', Right: 'Left', LEFT: 'RIGHT', RIGHT: 'LEFT', l: 'r', r: 'l', L: 'R', R: 'L' };
function mirrorName(name) {
  if (!name) return '';
  const swapped = name.replace(/left|right|(?<![a-zA-Z])[lLrR](?![a-zA-Z])/gi, (m) => SWAP[m] || m);
  return swapped !== name ? swapped : name + ' mirror';
}

// Adds the mirror image of the selected pair (or of every pair) across each
// mesh's symmetry plane; pairs with an end that mirrors onto itself (on the
// plane) and mirror images already present are skipped.
function mirror() {
  const which = state.selected >= 0 ? [state.selected] : state.pairs.map((_, i) => i);
  const have = new Set(state.pairs.map((p) => p.source + ':' + p.target));
  const added = [];
  for (const i of which) {
    const p = state.pairs[i];
    const m = { source: views.source.mirror(p.source), target: views.target.mirror(p.target), name: mirrorName(p.name || '') };
    const key = m.source + ':' + m.target;
    if (m.source === p.source || m.target === p.target || have.has(key)) continue;  // on a plane, or there already
    have.add(key);
    added.push(m);
  }
  if (!added.length) return setStatus('mirror: nothing new (pairs on the plane or already mirrored)');
  change(() => { state.pairs.push(...added); state.selected = -1; });
  setStatus(`mirror: ${added.length} pair(s) added`);
}

function pairsBody() {
  return JSON.stringify({ pairs: state.pairs.map((p) => (p.name ? p : { source: p.source, target: p.target })) });
}

async function post(path) {
  const res = await api(path, { method: 'POST', headers: { 'Content-Type': 'application/json' }, body: pairsBody() });
  return res.json();
}

const pct = (x) => (100 * x).toFixed(3) + ' %';

async function fit() {
  setStatus(`fitting with ${state.pairs.length} pairs…`);
  const t0 = performance.now();
  const r = await post('/api/fit');
  window.dtxEditor.lastFit = r;
  if (!r.ok) return setStatus('fit failed: ' + r.error, 'error');
  const buf = new Float32Array(await (await api('/api/fit/result')).arrayBuffer());
  const n = state.session.source.vertices;
  views.target.showFit(buf.slice(0, 3 * n), buf.slice(3 * n, 4 * n), views.source.geometry.index.array);
  document.getElementById('show-fit').disabled = false;
  document.getElementById('show-fit').checked = true;
  state.check = r.check;
  state.stale = false;
  const f = r.fit, c = r.check;
  document.getElementById('figures').innerHTML = `<table>
    <tr><td>mean distance</td><td>${pct(f.mean_distance)}</td></tr>
    <tr><td>max distance</td><td>${pct(f.max_distance)}</td></tr>
    <tr><td>flipped triangles</td><td class="${f.flipped_triangles ? 'bad' : ''}">${f.flipped_triangles}</td></tr>
    <tr><td>triangle pairs</td><td>${f.pairs}</td></tr>
    <tr><td>source unmatched</td><td>${f.source_unmatched}</td></tr>
    <tr><td>markers (distinct)</td><td>${state.pairs.length} (${c.distinct})</td></tr>
    <tr><td>residual median / max</td><td>${pct(c.median_residual)} / ${pct(c.max_residual)}</td></tr>
    <tr><td>flagged</td><td class="${c.flagged ? 'bad' : ''}">${c.flagged} (${c.outliers} outliers, ${c.duplicates} duplicates,
      ${c.conflicts} conflicts, ${c.shared_targets} shared targets, ${c.near_duplicates} near-duplicates)</td></tr>
    </table><div>distances in target bounding-box diagonals; colour: blue 0 to red ≥ 1 %</div>`;
  setStatus(`fit: mean ${pct(f.mean_distance)}, ${f.flipped_triangles} flipped, ${c.flagged} flagged (${((performance.now() - t0) / 1000).toFixed(1)} s)`, 'ok');
  refresh();
}

async function save() {
  const r = await post('/api/save');
  if (!r.ok) return setStatus('not saved: ' + r.error, 'error');
  state.dirty = false;
  setStatus(`saved ${r.markers} markers to ${r.path}`, 'ok');
}

async function done() {
  if (state.dirty && !confirm('The markers have changes that are not saved. Stop the editor anyway?')) return;
  await api('/api/done', { method: 'POST' });
  document.body.innerHTML = '<p style="padding:20px">dtx markers edit has stopped; this tab can be closed.</p>';
  window.dtxEditor.stopped = true;
}

function flagsText(i) {
  if (state.stale || !state.check || !state.check.entries[i]) return '';
  const e = state.check.entries[i], out = [];
  if (e.outlier) out.push('outlier');
  if (e.duplicate_of !== null) out.push('dup ' + e.duplicate_of);
  if (e.conflict_with !== null) out.push('conflict ' + e.conflict_with);
  if (e.shares_target_with !== null) out.push('shared target ' + e.shares_target_with);
  if (e.near_duplicate_of !== null) out.push('near ' + e.near_duplicate_of);
  return out.join(', ');
}

function refresh() {
  const body = document.querySelector('#pairs tbody');
  const rows = state.pairs.map((p, i) => `<tr data-index="${i}" class="${i === state.selected ? 'selected' : ''}">
    <td>${i}</td><td>${(p.name || '').replace(/[<&]/g, (ch) => (ch === '<' ? '&lt;' : '&amp;'))}</td><td>${p.source}</td><td>${p.target}</td><td class="flags">${flagsText(i)}</td></tr>`);
  body.innerHTML = rows.join('');
  for (const side of SIDES) views[side].updateMarkers();
}

// ---- start ----

async function loadMesh(side) {
  const buf = await (await api('/api/mesh/' + side)).arrayBuffer();
  stats.meshBytes += buf.byteLength;
  const head = new Uint32Array(buf, 0, 2);
  const nv = head[0], nf = head[1];
  return { positions: new Float32Array(buf, 8, 3 * nv), index: new Uint32Array(buf, 8 + 12 * nv, 3 * nf) };
}

function bindUi() {
  document.getElementById('fit').onclick = () => fit().catch((e) => setStatus('fit failed: ' + e, 'error'));
  document.getElementById('save').onclick = () => save().catch((e) => setStatus('not saved: ' + e, 'error'));
  document.getElementById('done').onclick = () => done().catch((e) => setStatus('done failed: ' + e, 'error'));
  document.getElementById('undo').onclick = undo;
  document.getElementById('delete').onclick = deleteSelected;
  document.getElementById('mirror').onclick = mirror;
  document.getElementById('show-fit').onchange = (e) => views.target.setFitVisible(e.target.checked);
  document.querySelector('#pairs tbody').addEventListener('click', (e) => {
    const row = e.target.closest('tr');
    if (row) select(Number(row.dataset.index));
  });
  window.addEventListener('keydown', (e) => {
    if (e.key === 'Escape') { state.pending = null; select(-1); }
    else if (e.key === 'Delete' || e.key === 'Backspace') deleteSelected();
    else if ((e.ctrlKey || e.metaKey) && e.key === 'z') { e.preventDefault(); undo(); }
    else if ((e.ctrlKey || e.metaKey) && e.key === 's') { e.preventDefault(); save(); }
    else if (e.key === 'm' || e.key === 'M') mirror();
    else if (e.key === 'f' || e.key === 'F') fit();
  });
  window.addEventListener('beforeunload', (e) => { if (state.dirty && !window.dtxEditor.stopped) e.preventDefault(); });
}

// The test hook (tests/js/markers_editor.mjs, bench/markers_editor.mjs):
// client coordinates of vertices, what a click would pick, frame timing.
function testHook() {
  return {
    ready: false,
    stopped: false,
    stats,
    lastFit: null,
    pairs: () => state.pairs.map((p) => ({ ...p })),
    selected: () => state.selected,
    position: (side, v) => views[side].vertex(v).toArray(),
    project: (side, v) => views[side].project(v),
    pickAt: (side, x, y) => views[side].pick(x, y),
    // Up to `count` pairs, spread through the list, whose markers a click
    // selects (no other marker in front) and whose two vertices a click would
    // pick once the markers are gone.
    clickablePairs(count) {
      const all = [];
      const reach = (side, v, i) => {
        const p = views[side].project(v);
        return p.inside && views[side].pick(p.x, p.y).pair === i && views[side].pick(p.x, p.y, i).vertex === v;
      };
      state.pairs.forEach((p, i) => {
        if (reach('source', p.source, i) && reach('target', p.target, i)) all.push({ index: i, source: p.source, target: p.target });
      });
      const out = [];
      for (let k = 0; k < Math.min(count, all.length); ++k) out.push(all[Math.floor((k * all.length) / count)]);
      return out;
    },
    // Orbits `frames` animation frames; the frame intervals and the time of
    // the render call (render + gl.finish, which Chrome does not make wait
    // for its GPU process: the page's own work) in ms. `hide`: without the
    // mesh and its markers (the view's own cost).
    spin(side, frames, hide = false) {
      const view = views[side], gl = view.renderer.getContext();
      view.mesh.visible = view.markers.visible = !hide;
      if (view.fitted) view.fitted.visible = !hide && document.getElementById('show-fit').checked;
      return new Promise((resolve) => {
        const intervals = [], draws = [];
        let last = performance.now();
        const step = () => {
          const now = performance.now();
          intervals.push(now - last);
          last = now;
          view.camera.position.sub(view.controls.target).applyAxisAngle(new THREE.Vector3(0, 1, 0), 0.05).add(view.controls.target);
          view.controls.update();
          const t = performance.now();
          view.renderer.render(view.scene, view.camera);
          gl.finish();
          draws.push(performance.now() - t);
          if (intervals.length <= frames) return requestAnimationFrame(step);
          view.mesh.visible = view.markers.visible = true;
          resolve({ intervals: intervals.slice(1), draws: draws.slice(1) });
        };
        requestAnimationFrame(step);
      });
    },
  };
}

async function main() {
  window.dtxEditor = testHook();
  const t0 = performance.now();
  const session = await (await api('/api/session')).json();
  state.session = session;
  const meshes = await Promise.all(SIDES.map(loadMesh));
  SIDES.forEach((side, i) => { views[side] = new View(side, session[side], meshes[i].positions, meshes[i].index); });
  state.pairs = session.markers.map((m) => ({ source: m.source, target: m.target, name: m.name || '' }));
  bindUi();
  refresh();
  await new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r)));  // first frames drawn
  stats.loadMs = performance.now() - t0;
  setStatus(`${state.pairs.length} pairs; saving to ${session.output}`);
  window.dtxEditor.ready = true;
}

main().catch((e) => setStatus('could not start: ' + e, 'error'));
