// Helpers for the browser tests: start the real `okrobot serve` (+ `okrobot sim` on loopback DDS)
// on free ports with a temp data dir, write a synthetic home with `okrobot synth`, and launch
// Debian's chromium through playwright-core. Exit code 77 = skipped (ctest SKIP_RETURN_CODE).
import { spawn, spawnSync } from 'node:child_process';
import { copyFileSync, existsSync, mkdirSync, mkdtempSync, readdirSync, readFileSync, renameSync, rmSync, statSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { dirname, join, resolve } from 'node:path';
import { createInterface } from 'node:readline';
import { fileURLToPath } from 'node:url';
import zlib from 'node:zlib';

const here = dirname(fileURLToPath(import.meta.url));
export const SOURCE_DIR = resolve(process.env.OKROBOT_SOURCE_DIR || join(here, '../..'));
export const BINARY = resolve(process.env.OKROBOT_BINARY || join(SOURCE_DIR, 'build/bin/okrobot'));
export const CHROMIUM = process.env.OKROBOT_CHROMIUM || '/usr/bin/chromium';
export const WEB_DIST = join(SOURCE_DIR, 'web/dist');
export const SCREENSHOTS = resolve(process.env.OKROBOT_SCREENSHOTS || join(SOURCE_DIR, 'build/screenshots'));
const PLAYWRIGHT = join(SOURCE_DIR, 'web/node_modules/playwright-core/index.mjs');

export const LOOPBACK_DDS =
  '<CycloneDDS><Domain Id="any"><General><Interfaces><NetworkInterface name="lo"/></Interfaces>' +
  '<AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto</ParticipantIndex>' +
  '<MaxAutoParticipantIndex>40</MaxAutoParticipantIndex><Peers><Peer address="127.0.0.1"/></Peers>' +
  '</Discovery></Domain></CycloneDDS>';

export function skip(why) {
  console.log('SKIP: ' + why);
  process.exit(77);
}

/** Skip (exit 77) with a clear message unless chromium, node_modules, web/dist and the binary are there. */
export async function requirements() {
  if (!existsSync(CHROMIUM)) skip(`${CHROMIUM} not found: install Debian's chromium (scripts/deps)`);
  if (!existsSync(PLAYWRIGHT)) skip('web/node_modules/playwright-core missing: run scripts/deps (npm ci in web/)');
  if (!existsSync(join(WEB_DIST, 'index.html'))) skip('web/dist not built: run scripts/build (node web/build.mjs)');
  if (!existsSync(BINARY)) skip(`okrobot binary not built at ${BINARY}`);
  return import(PLAYWRIGHT);
}

function readyLine(proc, prefix, timeout_ms, what) {
  return new Promise((resolvePromise, reject) => {
    const lines = createInterface({ input: proc.stdout });
    const timer = setTimeout(() => reject(new Error(`${what} did not print "${prefix}" in ${timeout_ms} ms`)), timeout_ms);
    lines.on('line', (line) => {
      if (line.startsWith(prefix)) { clearTimeout(timer); resolvePromise(line); }
    });
    proc.on('exit', (code) => { clearTimeout(timer); reject(new Error(`${what} exited with ${code}`)); });
  });
}

export class Stack {
  constructor({ token, domain }) {
    this.token = token;
    this.domain = domain;
    this.dir = mkdtempSync(join(tmpdir(), 'okrobot-browser-'));
    this.procs = [];
    this.env = { ...process.env, CYCLONEDDS_URI: LOOPBACK_DDS };
  }

  /**
   * Write a synthetic home with `okrobot synth`. With `cache` (a folder) the file is kept there,
   * named by seed, frames and the binary's mtime, and reused by later runs.
   */
  synth(name = 'home_seed3.r3d', frames = 30, seed = 3, { cache = '' } = {}) {
    const out = join(this.dir, name);
    let cached = '';
    if (cache) {
      mkdirSync(cache, { recursive: true });
      cached = join(cache, `home_seed${seed}_f${frames}_${Math.round(statSync(BINARY).mtimeMs)}.r3d`);
      if (existsSync(cached)) { copyFileSync(cached, out); return out; }
    }
    const r = spawnSync(BINARY, ['synth', '--seed', String(seed), '--frames', String(frames), '--out', out],
      { encoding: 'utf8', timeout: 300000 });
    if (r.status === 3) skip('okrobot synth is not implemented in this build');
    if (r.status !== 0) throw new Error('synth failed: ' + r.stderr);
    if (cached) {
      // One file per seed and frame count: older binaries' copies go.
      const stem = `home_seed${seed}_f${frames}_`;
      for (const f of readdirSync(cache)) if (f.startsWith(stem)) rmSync(join(cache, f), { force: true });
      copyFileSync(out, cached + '.part');
      renameSync(cached + '.part', cached);
    }
    return out;
  }

  /**
   * Start `okrobot sim` (a generated home, or `scene`: the .r3d the map is built from) on this
   * stack's DDS domain. Returns the robot's start pose in the scene's world frame {x, y, yaw}.
   */
  async startSim({ scene = '', speed = 1, extra = [] } = {}) {
    const args = ['sim', ...(scene ? ['--scene', scene] : ['--seed', '1']), '--domain', String(this.domain),
      '--speed', String(speed), ...extra];
    const proc = spawn(BINARY, args, { env: this.env, stdio: ['ignore', 'pipe', 'pipe'] });
    this.procs.push(proc);
    this.simLog = '';
    proc.stderr.on('data', (d) => { this.simLog = (this.simLog + d).slice(-4000); });
    const line = await readyLine(proc, 'okrobot sim: ready', 30000, 'okrobot sim');
    this.sim = proc;
    const [x, y, yaw] = (line.match(/start=(\S+)/)?.[1] || '0,0,0').split(',').map(Number);
    return { x, y, yaw };
  }

  async startServer({ link = 'dds', overrides = [] } = {}) {
    const data = join(this.dir, 'data');
    mkdirSync(data, { recursive: true });
    const args = ['serve', '--listen', '127.0.0.1:0', '--data', data, '--config', join(SOURCE_DIR, 'config/okrobot.yaml'),
      '--set', `auth.tokens=[${this.token}]`, '--set', `server.web_root=${WEB_DIST}`,
      '--set', `robot.link=${link}`, '--set', `robot.dds_domain=${this.domain}`, ...overrides.flatMap((o) => ['--set', o])];
    const proc = spawn(BINARY, args, { env: this.env, stdio: ['ignore', 'pipe', 'pipe'] });
    this.procs.push(proc);
    this.serverLog = '';
    proc.stderr.on('data', (d) => { this.serverLog = (this.serverLog + d).slice(-8000); });
    const line = await readyLine(proc, 'listening on http://', 30000, 'okrobot serve');
    this.url = line.trim().replace('listening on ', '');
    return this.url;
  }

  async api(path, { method = 'GET', body, raw } = {}) {
    const r = await fetch(this.url + path, {
      method, headers: { Authorization: 'Bearer ' + this.token, ...(body ? { 'Content-Type': 'application/json' } : {}),
        ...(raw ? { 'Content-Type': 'application/octet-stream' } : {}) },
      body: raw || (body ? JSON.stringify(body) : undefined),
    });
    const text = await r.text();
    try { return { status: r.status, json: JSON.parse(text) }; } catch { return { status: r.status, text }; }
  }

  async stop() {
    for (const p of this.procs.reverse()) {
      if (p.exitCode === null) {
        p.kill('SIGTERM');
        await Promise.race([new Promise((r) => p.on('exit', r)), new Promise((r) => setTimeout(r, 8000))]);
        if (p.exitCode === null) p.kill('SIGKILL');
      }
    }
    rmSync(this.dir, { recursive: true, force: true });
  }
}

export async function launch(playwright) {
  return playwright.chromium.launch({
    executablePath: CHROMIUM,
    headless: true,
    args: ['--no-sandbox', '--disable-gpu', '--disable-background-networking', '--disable-component-update',
      '--disable-sync'],
  });
}

/**
 * Collect console errors and page errors. `expect(statuses)` allows the browser's own
 * "Failed to load resource: ... status of N" lines for answers the step provokes on purpose
 * (401 for a wrong token, 501 for what the server cannot do yet); everything else fails.
 */
export function watchConsole(page) {
  const errors = [];
  let allowed = new Set();
  page.on('console', (m) => {
    if (m.type() !== 'error') return;
    const status = (m.text().match(/status of (\d{3})/) || [])[1];
    if (status && allowed.has(Number(status))) return;
    errors.push(m.text() + ' @ ' + (m.location()?.url || ''));
  });
  page.on('pageerror', (e) => errors.push('pageerror: ' + e.message));
  return {
    errors,
    expect(statuses) { allowed = new Set(statuses); },
  };
}

export function check(cond, message) {
  if (!cond) throw new Error('check failed: ' + message);
}

export function uniqueDomain(salt) { return 100 + ((process.pid * 7 + salt) % 130); }

/** A minimal RGB PNG (no filter, one zlib stream) for test images. */
export function png(width, height, pixel) {
  const crcTable = Array.from({ length: 256 }, (_, n) => {
    let c = n;
    for (let k = 0; k < 8; k++) c = c & 1 ? 0xedb88320 ^ (c >>> 1) : c >>> 1;
    return c >>> 0;
  });
  const crc = (buf) => { let c = 0xffffffff; for (const b of buf) c = crcTable[(c ^ b) & 0xff] ^ (c >>> 8); return (c ^ 0xffffffff) >>> 0; };
  const chunk = (type, data) => {
    const out = Buffer.alloc(12 + data.length);
    out.writeUInt32BE(data.length, 0);
    out.write(type, 4, 'ascii');
    data.copy(out, 8);
    out.writeUInt32BE(crc(out.subarray(4, 8 + data.length)), 8 + data.length);
    return out;
  };
  const raw = Buffer.alloc((width * 3 + 1) * height);
  for (let y = 0; y < height; y++) {
    for (let x = 0; x < width; x++) raw.set(pixel(x, y), y * (width * 3 + 1) + 1 + x * 3);
  }
  const header = Buffer.alloc(13);
  header.writeUInt32BE(width, 0); header.writeUInt32BE(height, 4);
  header.set([8, 2, 0, 0, 0], 8);
  return Buffer.concat([Buffer.from([137, 80, 78, 71, 13, 10, 26, 10]), chunk('IHDR', header),
    chunk('IDAT', zlib.deflateSync(raw)), chunk('IEND', Buffer.alloc(0))]);
}

/** One entry of a zip file (a .r3d is one) as a Buffer: stored or deflated, no zip64. */
export function zipEntry(zip, name) {
  let eocd = zip.length - 22;
  while (eocd >= 0 && zip.readUInt32LE(eocd) !== 0x06054b50) eocd--;
  if (eocd < 0) throw new Error('not a zip file');
  const count = zip.readUInt16LE(eocd + 10);
  let p = zip.readUInt32LE(eocd + 16);
  for (let k = 0; k < count; k++) {
    const method = zip.readUInt16LE(p + 10), size = zip.readUInt32LE(p + 20);
    const nameLength = zip.readUInt16LE(p + 28), extra = zip.readUInt16LE(p + 30), comment = zip.readUInt16LE(p + 32);
    const local = zip.readUInt32LE(p + 42);
    if (zip.toString('utf8', p + 46, p + 46 + nameLength) === name) {
      const data = local + 30 + zip.readUInt16LE(local + 26) + zip.readUInt16LE(local + 28);
      const bytes = zip.subarray(data, data + size);
      return method === 0 ? Buffer.from(bytes) : zlib.inflateRawSync(bytes);
    }
    p += 46 + nameLength + extra + comment;
  }
  throw new Error('no ' + name + ' in the zip');
}

// 4x4 rigid transforms as nested arrays, for the sim's world frame -> the map's frame.
export const matmul = (a, b) => a.map((row) => [0, 1, 2, 3].map((j) => row.reduce((sum, v, k) => sum + v * b[k][j], 0)));
export function inverse(T) {
  const R = [0, 1, 2].map((i) => [0, 1, 2].map((j) => T[j][i]));
  const t = R.map((row) => -row.reduce((sum, v, k) => sum + v * T[k][3], 0));
  return [[...R[0], t[0]], [...R[1], t[1]], [...R[2], t[2]], [0, 0, 0, 1]];
}
/** A {"t": [x, y, z], "q_xyzw": [...]} pose (the synthetic scan's scene.json) as a matrix. */
export function quatPose({ t, q_xyzw: [x, y, z, w] }) {
  return [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w), t[0]],
    [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w), t[1]],
    [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y), t[2]], [0, 0, 0, 1]];
}
export function planarPose(x, y, yaw) {
  const c = Math.cos(yaw), s = Math.sin(yaw);
  return [[c, -s, 0, x], [s, c, 0, y], [0, 0, 1, 0], [0, 0, 0, 1]];
}
export const planar = (T) => ({ x: T[0][3], y: T[1][3], yaw: Math.atan2(T[1][0], T[0][0]) });

export { readFileSync };
