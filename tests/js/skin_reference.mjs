// Usage: node skin_reference.mjs FILE.glb ANIMATION TIME...
// Loads FILE with three.js's GLTFLoader, sets an AnimationMixer playing
// animation ANIMATION to each TIME (seconds) and prints one JSON object:
//   {"meshes": [{"name", "skinned", "vertices"}], "times": [...],
//    "frames": [[x0, y0, z0, x1, ...], ...]}
// with every mesh's world-space vertex positions (morph targets and skinning
// applied by three's own Mesh.getVertexPosition / SkinnedMesh.applyBoneTransform),
// meshes in scene traversal order. The dtx test suite compares this with
// dtx::sample_animations. Textures are dropped: Node has no image decoder.
import fs from 'node:fs';
import * as THREE from 'three';
import { GLTFLoader } from 'three/examples/jsm/loaders/GLTFLoader.js';

const [file, animArg, ...timeArgs] = process.argv.slice(2);
if (!file || animArg === undefined || timeArgs.length === 0) {
  console.error('usage: node skin_reference.mjs FILE.glb ANIMATION TIME...');
  process.exit(2);
}

// Strip images/textures from the JSON chunk so the loader never needs a DOM.
function withoutImages(bytes) {
  const dv = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
  if (dv.getUint32(0, true) !== 0x46546c67) throw new Error(`${file}: not a GLB file`);
  const jsonLength = dv.getUint32(12, true);
  const json = JSON.parse(new TextDecoder().decode(bytes.subarray(20, 20 + jsonLength)));
  delete json.images;
  delete json.textures;
  delete json.samplers;
  for (const m of json.materials ?? []) {
    for (const key of ['normalTexture', 'occlusionTexture', 'emissiveTexture']) delete m[key];
    if (m.pbrMetallicRoughness) {
      delete m.pbrMetallicRoughness.baseColorTexture;
      delete m.pbrMetallicRoughness.metallicRoughnessTexture;
    }
    delete m.extensions;
  }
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

const data = withoutImages(new Uint8Array(fs.readFileSync(file)));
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
