// Builds web/dist from web/src plus the pinned npm packages. No bundler: the browser loads ES
// modules through an import map (index.html), so this only copies files and checks they exist.
import { cpSync, existsSync, mkdirSync, rmSync, readdirSync, statSync } from 'node:fs';
import { dirname, join } from 'node:path';
import { fileURLToPath } from 'node:url';

const here = dirname(fileURLToPath(import.meta.url));
const dist = join(here, 'dist');
const vendor = {
  'three/three.module.js': 'node_modules/three/build/three.module.js',
  'three/three.core.js': 'node_modules/three/build/three.core.js',
  'three/OrbitControls.js': 'node_modules/three/examples/jsm/controls/OrbitControls.js',
  'tus/tus.min.js': 'node_modules/tus-js-client/dist/tus.min.js',
};

for (const source of Object.values(vendor)) {
  if (!existsSync(join(here, source))) {
    console.error(`web/build.mjs: ${source} is missing: run scripts/deps (npm ci in web/)`);
    process.exit(1);
  }
}
rmSync(dist, { recursive: true, force: true });
mkdirSync(join(dist, 'vendor'), { recursive: true });
cpSync(join(here, 'src'), dist, { recursive: true });
for (const [target, source] of Object.entries(vendor)) {
  mkdirSync(dirname(join(dist, 'vendor', target)), { recursive: true });
  cpSync(join(here, source), join(dist, 'vendor', target));
}
let files = 0, bytes = 0;
const walk = (dir) => {
  for (const name of readdirSync(dir)) {
    const path = join(dir, name);
    const st = statSync(path);
    if (st.isDirectory()) walk(path); else { files++; bytes += st.size; }
  }
};
walk(dist);
console.log(`web/build.mjs: wrote web/dist (${files} files, ${(bytes / 1024).toFixed(0)} KiB)`);
