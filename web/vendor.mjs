// Copies three.js and the two addons the page uses (GLTFLoader, OrbitControls)
// from node_modules into the build's web folder, with every module they
// import by relative path, so the page runs offline with no CDN and no
// bundler. The page's import map points "three" at vendor/three/build/three.module.js.
//   node vendor.mjs NODE_MODULES_DIR OUT_WEB_DIR
import fs from 'node:fs';
import path from 'node:path';

const [nodeModules, outDir] = process.argv.slice(2);
if (!nodeModules || !outDir) {
  console.error('usage: node vendor.mjs NODE_MODULES_DIR OUT_WEB_DIR');
  process.exit(2);
}
const threeRoot = path.join(nodeModules, 'three');
const entries = [
  'build/three.module.js',
  'examples/jsm/loaders/GLTFLoader.js',
  'examples/jsm/controls/OrbitControls.js',
];
// Statements at the start of a line (examples in doc comments start with " * "):
// import ... from '...';  export ... from '...';  import '...';
const importRe = /^(?:import|export)\b(?:[^;'"]*?\bfrom)?\s*['"]([^'"]+)['"]/gm;

const seen = new Set();
const queue = [...entries];
while (queue.length) {
  const rel = queue.shift();
  if (seen.has(rel)) continue;
  seen.add(rel);
  const src = path.join(threeRoot, rel);
  const text = fs.readFileSync(src, 'utf8');
  for (const m of text.matchAll(importRe)) {
    const spec = m[1];
    if (spec === 'three') continue;  // the import map
    if (!spec.startsWith('.')) throw new Error(`${rel}: unexpected bare import '${spec}'`);
    queue.push(path.posix.normalize(path.posix.join(path.posix.dirname(rel), spec)));
  }
  const dst = path.join(outDir, 'vendor', 'three', rel);
  fs.mkdirSync(path.dirname(dst), { recursive: true });
  fs.copyFileSync(src, dst);
}
fs.copyFileSync(path.join(threeRoot, 'LICENSE'), path.join(outDir, 'vendor', 'three', 'LICENSE.txt'));
const version = JSON.parse(fs.readFileSync(path.join(threeRoot, 'package.json'), 'utf8')).version;
fs.writeFileSync(path.join(outDir, 'vendor', 'three', 'VERSION.txt'), `three ${version}\n${[...seen].sort().join('\n')}\n`);
console.log(`vendor.mjs: three ${version}, ${seen.size} modules into ${path.join(outDir, 'vendor', 'three')}`);
