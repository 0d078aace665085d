// Usage: node skin_reference.mjs FILE.glb|FILE.gltf ANIMATION TIME...
// Loads FILE with three.js's GLTFLoader, sets an AnimationMixer playing
// animation ANIMATION to each TIME (seconds) and prints one JSON object:
//   {"meshes": [{"name", "skinned", "vertices"}], "times": [...],
//    "frames": [[x0, y0, z0, x1, ...], ...]}
// with every mesh's world-space vertex positions (morph targets and skinning
// applied by three's own Mesh.getVertexPosition / SkinnedMesh.applyBoneTransform),
// meshes in scene traversal order. The dtx test suite compares this with
// dtx::sample_animations. Textures are dropped: Node has no image decoder.
import fs from 'node:fs';
import path from 'node:path';
import * as THREE from 'three';
import { GLTFLoader } from 'three/examples/jsm/loaders/GLTFLoader.js';
import { stripImages } from './gltf_node.mjs';

const [file, animArg, ...timeArgs] = process.argv.slice(2);
if (!file || animArg === undefined || timeArgs.length === 0) {
  console.error('usage: node skin_reference.mjs FILE.glb|FILE.gltf ANIMATION TIME...');
  process.exit(2);
}


// .gltf: external buffers inlined as data: URIs (Node's fetch has no file: URLs).
function gltfText(bytes) {
  const json = JSON.parse(new TextDecoder().decode(bytes));
  stripImages(json);
  for (const b of json.buffers ?? []) {
    if (b.uri && !b.uri.startsWith('data:')) {
      const data = fs.readFileSync(path.resolve(path.dirname(file), decodeURIComponent(b.uri)));
      b.uri = 'data:application/octet-stream;base64,' + data.toString('base64');
    }
  }
  return JSON.stringify(json);
}

// .glb: the JSON chunk rewritten, the binary chunk kept.
function glbBuffer(bytes) {
  const dv = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
  const jsonLength = dv.getUint32(12, true);
  const json = JSON.parse(new TextDecoder().decode(bytes.subarray(20, 20 + jsonLength)));
  stripImages(json);
  let text = JSON.stringify(json);
  while (text.length % 4) text += ' ';
  const jsonBytes = new TextEncoder().encode(text);
  const rest = bytes.subarray(20 + jsonLength);
  const out = new Uint8Array(20 + jsonBytes.length + rest.length);
  const odv = new DataView(out.buffer);
  odv.setUint32(0, 0x46546c67, true);
  odv.setUint32(4, 2, true);
  odv.setUint32(8, out.length, true);
  odv.setUint32(12, jsonBytes.length, true);
  odv.setUint32(16, 0x4e4f534a, true);
  out.set(jsonBytes, 20);
  out.set(rest, 20 + jsonBytes.length);
  return out.buffer;
}

// FileLoader (used for data: URI buffers) reports progress with a DOM event class.
globalThis.ProgressEvent ??= class ProgressEvent extends Event {
  constructor(type, init = {}) { super(type); Object.assign(this, init); }
};
const bytes = new Uint8Array(fs.readFileSync(file));
const isGlb = bytes.length >= 12 && new DataView(bytes.buffer, bytes.byteOffset).getUint32(0, true) === 0x46546c67;
const data = isGlb ? glbBuffer(bytes) : gltfText(bytes);
const gltf = await new Promise((resolve, reject) => new GLTFLoader().parse(data, '', resolve, reject));

const animation = Number(animArg);
const clip = gltf.animations[animation];
if (!clip) throw new Error(`${file}: no animation ${animation} (${gltf.animations.length} found)`);
const mixer = new THREE.AnimationMixer(gltf.scene);
const action = mixer.clipAction(clip);
action.setLoop(THREE.LoopOnce, 1);
action.clampWhenFinished = true;

const meshes = [];
gltf.scene.traverse((o) => { if (o.isMesh) meshes.push(o); });

const times = timeArgs.map(Number);
const frames = [];
const v = new THREE.Vector3();
for (const t of times) {
  action.reset();
  action.play();
  mixer.setTime(t);
  gltf.scene.updateMatrixWorld(true);
  const flat = [];
  for (const mesh of meshes) {
    const n = mesh.geometry.attributes.position.count;
    for (let i = 0; i < n; ++i) {
      mesh.getVertexPosition(i, v);  // morphs, then bones (SkinnedMesh); bind space
      v.applyMatrix4(mesh.matrixWorld);
      flat.push(v.x, v.y, v.z);
    }
  }
  frames.push(flat);
}
console.log(JSON.stringify({
  meshes: meshes.map((m) => ({ name: m.name, skinned: !!m.isSkinnedMesh, vertices: m.geometry.attributes.position.count })),
  times,
  frames,
}));
