// Usage: node morph_check.mjs FILE.glb|FILE.gltf ANIMATION TIME...
// Loads FILE with three.js's GLTFLoader, plays animation ANIMATION (index)
// with an AnimationMixer at each TIME (seconds) and prints one JSON object:
//   {"meshes": [{"node", "mesh", "primitive", "skinned", "vertices", "targets"}],
//    "times": [...], "weights": [[...per mesh influences], ...],
//    "frames": [[x0, y0, z0, x1, ...], ...]}
// Positions are computed here, not by three's helpers: base + sum of
// morphTargetInfluences[k] * morphAttributes.position[k] per vertex (glTF
// deltas are relative), then skinning (SkinnedMesh.applyBoneTransform) and
// the mesh's world matrix. `node`/`mesh`/`primitive` are glTF indices
// (GLTFLoader's parser associations). Images are dropped: Node cannot decode them.
import fs from 'node:fs';
import path from 'node:path';
import * as THREE from 'three';
import { GLTFLoader } from 'three/examples/jsm/loaders/GLTFLoader.js';
import { stripImages } from './gltf_node.mjs';

const [file, animArg, ...timeArgs] = process.argv.slice(2);
if (!file || animArg === undefined) {
  console.error('usage: node morph_check.mjs FILE ANIMATION TIME...');
  process.exit(2);
}

// {json, bin} of a .glb or a .gltf with one external (or data URI) buffer
function readGltf(f) {
  const bytes = new Uint8Array(fs.readFileSync(f));
  const dv = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
  if (bytes.length >= 12 && dv.getUint32(0, true) === 0x46546c67) {
    const jsonLength = dv.getUint32(12, true);
    const json = JSON.parse(new TextDecoder().decode(bytes.subarray(20, 20 + jsonLength)));
    let bin = new Uint8Array(0);
    const at = 20 + jsonLength;
    if (at + 8 <= bytes.length) {
      const binLength = dv.getUint32(at, true);
      bin = bytes.subarray(at + 8, at + 8 + binLength);
    }
    return { json, bin };
  }
  const json = JSON.parse(new TextDecoder().decode(bytes));
  if ((json.buffers ?? []).length > 1) throw new Error(`${f}: more than one buffer`);
  let bin = new Uint8Array(0);
  const buffer = (json.buffers ?? [])[0];
  if (buffer) {
    if (buffer.uri.startsWith('data:')) {
      bin = new Uint8Array(Buffer.from(buffer.uri.split(',')[1], 'base64'));
    } else {
      bin = new Uint8Array(fs.readFileSync(path.resolve(path.dirname(f), decodeURIComponent(buffer.uri))));
    }
    delete buffer.uri;
  }
  return { json, bin };
}

function toGlb(json, bin) {
  stripImages(json);
  let text = JSON.stringify(json);
  while (text.length % 4) text += ' ';
  const jsonBytes = new TextEncoder().encode(text);
  const binPadded = (bin.length + 3) & ~3;
  const total = 20 + jsonBytes.length + (bin.length ? 8 + binPadded : 0);
  const out = new Uint8Array(total);
  const odv = new DataView(out.buffer);
  odv.setUint32(0, 0x46546c67, true);
  odv.setUint32(4, 2, true);
  odv.setUint32(8, total, true);
  odv.setUint32(12, jsonBytes.length, true);
  odv.setUint32(16, 0x4e4f534a, true);
  out.set(jsonBytes, 20);
  if (bin.length) {
    const at = 20 + jsonBytes.length;
    odv.setUint32(at, binPadded, true);
    odv.setUint32(at + 4, 0x004e4942, true);
    out.set(bin, at + 8);
  }
  return out.buffer;
}

const { json, bin } = readGltf(file);
const gltf = await new Promise((resolve, reject) => new GLTFLoader().parse(toGlb(json, bin), '', resolve, reject));
const animation = Number(animArg);
const clip = gltf.animations[animation];
if (!clip && timeArgs.length) throw new Error(`${file}: no animation ${animation} (${gltf.animations.length} found)`);
const mixer = new THREE.AnimationMixer(gltf.scene);
const action = clip ? mixer.clipAction(clip) : null;
if (action) {
  action.setLoop(THREE.LoopOnce, 1);
  action.clampWhenFinished = true;
}
const assoc = gltf.parser.associations;
const meshes = [];
gltf.scene.traverse((o) => { if (o.isMesh) meshes.push(o); });
const info = meshes.map((m) => {
  const a = assoc.get(m) ?? {};
  let node = a.nodes;
  for (let o = m; node === undefined && o; o = o.parent) node = assoc.get(o)?.nodes;
  return {
    node, mesh: a.meshes, primitive: a.primitives ?? 0, skinned: !!m.isSkinnedMesh,
    vertices: m.geometry.attributes.position.count,
    targets: (m.geometry.morphAttributes.position ?? []).length,
  };
});

const times = timeArgs.map(Number);
const frames = [];
const weights = [];
const v = new THREE.Vector3();
for (const t of times) {
  action.reset();
  action.play();
  mixer.setTime(t);
  gltf.scene.updateMatrixWorld(true);
  const flat = [];
  const w = [];
  for (const mesh of meshes) {
    const g = mesh.geometry;
    const base = g.attributes.position;
    const morphs = g.morphAttributes.position ?? [];
    const influences = mesh.morphTargetInfluences ?? [];
    if (!g.morphTargetsRelative && morphs.length) throw new Error('morph targets are not relative');
    w.push(Array.from(influences));
    for (let i = 0; i < base.count; ++i) {
      let x = base.getX(i), y = base.getY(i), z = base.getZ(i);
      for (let k = 0; k < morphs.length; ++k) {
        const s = influences[k] ?? 0;
        if (s === 0) continue;
        x += s * morphs[k].getX(i);
        y += s * morphs[k].getY(i);
        z += s * morphs[k].getZ(i);
      }
      v.set(x, y, z);
      if (mesh.isSkinnedMesh) mesh.applyBoneTransform(i, v);
      v.applyMatrix4(mesh.matrixWorld);
      flat.push(v.x, v.y, v.z);
    }
  }
  frames.push(flat);
  weights.push(w);
}
console.log(JSON.stringify({ meshes: info, times, weights, frames }));
