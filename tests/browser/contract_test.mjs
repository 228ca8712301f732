// Maps, Find and Jobs against the API *as the mapping, query and jobs issues specify it*, before
// the server has it: the real server (real scans, real WebSocket, real 501 for alignment) with only the
// not-yet-existing /api/v1/maps* answers stubbed in the browser (playwright's page.route) in the
// documented shapes, and the build's live progress published through the real event hub
// (server.debug_routes). Checks: build from a scan, live progress (phase, frames, ETA) and
// cancel, occupancy picture with pan/zoom, alignment by two clicks (the server's 501 explained),
// the 3-D view (or its WebGL notice); a query's candidates with "not this one" and confirm, a
// job with the confirmed object pinned, its live timeline from jobs/<id> events, cancel, and the
// failure reason in words. When the real routes land, the stubs still pin the shapes
// the page relies on; tests/browser/app_test.mjs covers the real thing. No console errors.
import { mkdirSync } from 'node:fs';
import { join } from 'node:path';
import { SCREENSHOTS, Stack, check, launch, png, readFileSync, requirements, uniqueDomain, watchConsole } from './lib.mjs';

const playwright = await requirements();
const TOKEN = 'maps-contract-token';
const stack = new Stack({ token: TOKEN, domain: uniqueDomain(9) });
let browser;
let passed = 0;
const step = async (name, fn) => { await fn(); passed++; console.log(`ok ${passed} - contract: ${name}`); };

const MAP_ROUTES = ['GET /api/v1/maps', 'POST /api/v1/maps', 'GET /api/v1/maps/{id}', 'DELETE /api/v1/maps/{id}',
  'POST /api/v1/maps/{id}/cancel', 'GET /api/v1/maps/{id}/occupancy.png', 'GET /api/v1/maps/{id}/grid',
  'GET /api/v1/maps/{id}/points', 'POST /api/v1/maps/{id}/query'];

try {
  mkdirSync(SCREENSHOTS, { recursive: true });
  const scanPath = stack.synth('home_seed2.r3d', 30, 2);
  await stack.startServer({ link: 'none', overrides: ['server.debug_routes=true'] });
  const up = await stack.api('/api/v1/scans?name=home_seed2.r3d', { method: 'POST', raw: readFileSync(scanPath) });
  check(up.status === 201, 'scan uploaded: ' + JSON.stringify(up));
  const scanId = up.json.id;
  for (let i = 0; i < 100 && (await stack.api('/api/v1/scans/' + scanId)).json.state === 'indexing'; i++) {
    await new Promise((r) => setTimeout(r, 200));
  }

  // The map as the spec describes it (issue 11 / api/openapi.yaml once it lands).
  let map = null;
  const grid = { resolution: 0.1, origin: { x: -2, y: -1.5 }, width: 40, height: 30 };
  const cells = new Uint8Array(grid.width * grid.height).map((_, k) => {
    const i = k % grid.width, j = Math.floor(k / grid.width);
    return i === 0 || j === 0 || i === grid.width - 1 || j === grid.height - 1 ? 1 : i > 30 ? 2 : 0;
  });
  grid.cells = Buffer.from(cells).toString('base64');
  const picture = png(grid.width * 4, grid.height * 4, (x, y) => {
    const c = cells[(grid.height - 1 - Math.floor(y / 4)) * grid.width + Math.floor(x / 4)];
    return c === 1 ? [40, 40, 48] : c === 2 ? [176, 180, 190] : [250, 250, 250];
  });
  // The server's OKPT layout (api/openapi.yaml MapPoints): 32-byte header, xyz block, rgb block.
  const npts = 500, xyz = 32, rgb = 32 + npts * 12;
  const points = Buffer.alloc(rgb + npts * 3);
  points.write('OKPT', 0, 'latin1');
  points.writeUInt32LE(1, 4); points.writeUInt32LE(npts, 8); points.writeUInt32LE(npts, 12);
  points.writeFloatLE(0.05, 16); points.writeUInt32LE(xyz, 20); points.writeUInt32LE(rgb, 24);
  for (let k = 0; k < npts; k++) {
    points.writeFloatLE(Math.cos(k) * 2, xyz + k * 12); points.writeFloatLE(Math.sin(k) * 1.5, xyz + k * 12 + 4);
    points.writeFloatLE((k % 10) / 10, xyz + k * 12 + 8); points.set([200, 100, k % 255], rgb + k * 3);
  }
  const requests = [];

  browser = await launch(playwright);
  const context = await browser.newContext({ viewport: { width: 1280, height: 900 } });
  await context.addInitScript((t) => localStorage.setItem('okrobot.token', t), TOKEN);
  const page = await context.newPage();
  page.setDefaultTimeout(20000);
  const consoleWatch = watchConsole(page);
  await page.route('**/api/v1', async (route) => {
    const real = await route.fetch();
    const body = await real.json();
    body.routes.push(...MAP_ROUTES);
    await route.fulfill({ response: real, json: body });
  });
  await page.route('**/api/v1/maps**', async (route) => {
    const req = route.request();
    const path = new URL(req.url()).pathname;
    requests.push(req.method() + ' ' + path);
    const json = (body, status = 200) => route.fulfill({ status, json: body });
    if (req.method() === 'POST' && path === '/api/v1/maps') {
      const body = req.postDataJSON();
      map = { id: 'map_contract', scan_id: body.scan_id, state: 'building', progress: 0, created: Date.now() / 1000 };
      return json(map, 202);
    }
    if (path === '/api/v1/maps') return json({ maps: map ? [map] : [] });
    if (path === '/api/v1/maps/map_contract') return json(map);
    if (path === '/api/v1/maps/map_contract/cancel') return json(map);
    if (path.endsWith('/occupancy.png')) return route.fulfill({ status: 200, contentType: 'image/png', body: picture });
    if (path.endsWith('/grid')) return json(grid);
    if (path.endsWith('/points')) return route.fulfill({ status: 200, contentType: 'application/octet-stream', body: points });
    return json({ type: 'about:blank', title: 'Not Found', status: 404, detail: 'no route', code: 'not_found', field: 'path' }, 404);
  });

  await step('build a map from the ready scan', async () => {
    await page.goto(stack.url + '/#/maps');
    await page.waitForSelector('body[data-ready="1"]');
    await page.waitForFunction(() => document.getElementById('st-live').textContent === 'live');
    check(await page.isHidden('#maps-unavailable'), 'no "not available" note when the routes exist');
    await page.waitForSelector(`#map-scan option[value="${scanId}"]`, { state: 'attached' });
    await page.click('#map-build button[type=submit]');
    await page.waitForFunction(() => /Building map map_contract/.test(document.getElementById('map-build-result').textContent));
    check(requests.includes('POST /api/v1/maps'), 'POST /api/v1/maps sent');
  });

  await step('live progress from maps/<id> events, and cancel', async () => {
    await page.waitForSelector('#map-progress progress');
    const r = await stack.api('/api/v1/debug/publish', { method: 'POST', body: { topic: 'maps/map_contract',
      data: { event: 'progress', map_id: 'map_contract', state: 'building', phase: 'fusion', frames_done: 12, frames_total: 30,
        progress: 0.4, eta_s: 9 } } });
    check(r.status === 200, 'published');
    await page.waitForFunction(() => /fusion · 12 of 30 frames · 40% · ETA 9\.0 s/.test(document.getElementById('map-progress').textContent));
    await page.screenshot({ path: join(SCREENSHOTS, 'contract-maps-building.png') });
    await page.click('#map-progress button:has-text("Cancel build")');
    await page.waitForFunction(() => true);
    for (let i = 0; i < 50 && !requests.includes('POST /api/v1/maps/map_contract/cancel'); i++) await page.waitForTimeout(100);
    check(requests.includes('POST /api/v1/maps/map_contract/cancel'), 'cancel sent');
  });

  await step('ready: occupancy picture with pan and zoom', async () => {
    map = { ...map, state: 'ready', progress: 1 };
    await stack.api('/api/v1/debug/publish', { method: 'POST', body: { topic: 'maps/map_contract',
      data: { event: 'ready', map_id: 'map_contract', state: 'ready', progress: 1 } } });
    await page.waitForFunction(() => /ready/.test(document.getElementById('map-progress').textContent));
    for (let i = 0; i < 50 && !requests.some((q) => q.endsWith('/grid')); i++) await page.waitForTimeout(100);
    await page.waitForTimeout(300);
    const before = await page.evaluate(() => document.getElementById('map-canvas').toDataURL());
    await page.click('#map-zoom-in');
    await page.focus('#map-canvas');
    await page.keyboard.press('ArrowLeft');
    const after = await page.evaluate(() => document.getElementById('map-canvas').toDataURL());
    check(before !== after, 'zoom and pan redraw the map');
    await page.click('#map-fit');
  });

  await step('alignment by two clicks: the server\'s 501 is explained', async () => {
    consoleWatch.expect([501]);
    await page.click('#map-align');
    const box = await page.locator('#map-canvas').boundingBox();
    await page.mouse.click(box.x + box.width * 0.4, box.y + box.height * 0.5);
    await page.waitForFunction(() => /now click a point it faces/.test(document.getElementById('map-align-result').textContent));
    await page.mouse.click(box.x + box.width * 0.6, box.y + box.height * 0.5);
    await page.waitForFunction(() => /not available on this server yet/.test(document.getElementById('map-align-result').textContent));
    await page.screenshot({ path: join(SCREENSHOTS, 'contract-maps-ready.png'), fullPage: true });
    consoleWatch.expect([]);
  });

  await step('3-D points (or a WebGL notice)', async () => {
    await page.waitForFunction(() => document.getElementById('points-result').textContent.length > 0);
    const text = await page.textContent('#points-result');
    check(/500 points|needs WebGL/.test(text), '3-D view: ' + text);
  });

  // ---- Find (issue 12 shapes) and Jobs (issue 13 shapes)
  let job = null;
  const jobRequests = [];
  await page.route('**/api/v1/jobs**', async (route) => {
    const req = route.request();
    const path = new URL(req.url()).pathname;
    jobRequests.push({ what: req.method() + ' ' + path, body: req.postDataJSON?.() ?? null, key: req.headers()['idempotency-key'] });
    if (req.method() === 'POST' && path === '/api/v1/jobs') {
      job = { id: 'job_contract', ...req.postDataJSON(), state: 'queued', phase: '', progress: 0, attempts: 0, created: Date.now() / 1000 };
      return route.fulfill({ status: 202, json: job });
    }
    if (path === '/api/v1/jobs') return route.fulfill({ json: { jobs: job ? [job] : [], next_page_token: '' } });
    if (path === '/api/v1/jobs/job_contract/cancel') return route.fulfill({ json: { ...job, state: 'canceling' } });
    return route.fulfill({ json: job });
  });
  const thumb = png(8, 6, () => [30, 60, 200]);
  await page.route('**/api/v1/maps/map_contract/candidates/*', (route) => route.fulfill({ contentType: 'image/png', body: thumb }));

  await step('find: candidates with scores, "not this one", confirm', async () => {
    await page.unroute('**/api/v1/maps**');
    await page.route('**/api/v1/maps**', async (route) => {
      const req = route.request();
      const path = new URL(req.url()).pathname;
      if (path.endsWith('/query')) {
        check(req.postDataJSON().text === 'blue mug', 'query text sent');
        return route.fulfill({ json: { status: 'ambiguous', candidates: [
          { n: 0, score: 0.31, center: { x: 1.2, y: 0.4, z: 0.8 }, thumbnail_url: '/api/v1/maps/map_contract/candidates/0.jpg' },
          { n: 1, score: 0.30, center: { x: -0.5, y: 1.1, z: 0.9 }, thumbnail_url: '/api/v1/maps/map_contract/candidates/1.jpg' }] } });
      }
      if (path === '/api/v1/maps') return route.fulfill({ json: { maps: [map] } });
      if (path.endsWith('/occupancy.png')) return route.fulfill({ status: 200, contentType: 'image/png', body: picture });
      if (path.endsWith('/grid')) return route.fulfill({ json: grid });
      if (path.includes('/candidates/')) return route.fulfill({ contentType: 'image/png', body: thumb });
      return route.fulfill({ json: map });
    });
    await page.goto(stack.url + '/#/find');
    await page.waitForSelector('body[data-ready="1"]');
    check(await page.isHidden('#find-unavailable'), 'no "not available" note');
    await page.waitForSelector('#find-map option[value="map_contract"]', { state: 'attached' });
    await page.fill('#find-text', 'blue mug');
    await page.press('#find-text', 'Enter');
    await page.waitForFunction(() => /Several different objects match/.test(document.getElementById('find-result').textContent));
    await page.waitForSelector('[data-candidate="0"] img[src^="blob:"]');
    check(/score 0\.31/.test(await page.textContent('[data-candidate="0"]')), 'score shown');
    await page.click('button:has-text("Not this one")');
    await page.waitForSelector('[data-candidate="1"]');
    await page.click('button:has-text("This one")');
    await page.waitForFunction(() => /Confirmed candidate 2/.test(document.getElementById('find-result').textContent));
    await page.screenshot({ path: join(SCREENSHOTS, 'contract-find.png') });
  });

  await step('jobs: submit with the confirmed object, live timeline, cancel, failure in words', async () => {
    await page.click('#nav a[data-section="jobs"]');
    await page.waitForSelector('#job-map option[value="map_contract"]', { state: 'attached' });
    check(await page.inputValue('#job-pick') === 'blue mug', 'pick prefilled from Find');
    await page.fill('#job-place', 'kitchen sink');
    await page.click('#job-form button[type=submit]');
    await page.waitForFunction(() => /Job job_contract queued/.test(document.getElementById('job-result').textContent));
    const post = jobRequests.find((r) => r.what === 'POST /api/v1/jobs');
    check(post.body.confirm && post.body.confirm.n === 1 && post.body.map_id === 'map_contract', 'confirm pinned: ' + JSON.stringify(post.body));
    check(post.key && post.key.length >= 16, 'Idempotency-Key sent');
    for (const data of [{ state: 'executing', phase: 'navigating_to_object', progress: 0.2, attempts: 1, distance_remaining: 2.5 },
      { state: 'executing', phase: 'grasping', progress: 0.5, attempts: 1 }]) {
      await stack.api('/api/v1/debug/publish', { method: 'POST', body: { topic: 'jobs/job_contract', data: { event: 'progress', ...data } } });
    }
    await page.waitForFunction(() => document.querySelectorAll('#job-live .timeline li').length >= 2);
    await page.waitForSelector('#job-live canvas.map-canvas');
    await page.waitForTimeout(300);
    const plain = await page.evaluate(() => document.querySelector('#job-live canvas').toDataURL());
    await stack.api('/api/v1/debug/publish', { method: 'POST', body: { topic: 'jobs/job_contract', data: { event: 'progress',
      state: 'executing', phase: 'grasping', progress: 0.55, attempts: 1,
      plan: { path: [{ x: -1, y: -1 }, { x: 0, y: 0 }, { x: 1.2, y: 0.4 }] }, pose_map: { x: 0, y: 0, yaw: 0.7 } } } });
    await page.waitForFunction((p) => document.querySelector('#job-live canvas').toDataURL() !== p, plain);
    check(/2\.5 m to go/.test(await page.textContent('#job-live .timeline')), 'distance remaining shown');
    check(!/null|undefined|NaN/.test(await page.textContent('#job-live')), 'no null/undefined/NaN in the job view');
    await page.screenshot({ path: join(SCREENSHOTS, 'contract-job-running.png') });
    await page.click('#job-live button:has-text("Cancel job")');
    for (let i = 0; i < 50 && !jobRequests.some((r) => r.what === 'POST /api/v1/jobs/job_contract/cancel'); i++) await page.waitForTimeout(100);
    check(jobRequests.some((r) => r.what === 'POST /api/v1/jobs/job_contract/cancel'), 'cancel sent');
    job = { ...job, state: 'failed', error_code: 'grasp_failed', error_msg: '3 attempts' };
    await stack.api('/api/v1/debug/publish', { method: 'POST', body: { topic: 'jobs/job_contract',
      data: { event: 'failed', state: 'failed', error_code: 'grasp_failed', error_msg: '3 attempts' } } });
    await page.waitForFunction(() => /gripper did not hold the object/.test(document.getElementById('job-live').textContent));
  });

  check(consoleWatch.errors.length === 0, 'console errors:\n' + consoleWatch.errors.join('\n'));
  console.log(`${passed} passed, 0 failed (maps, find, jobs contract)`);
} catch (err) {
  console.error('not ok - contract: ' + (err.stack || err));
  if (stack.serverLog) console.error('--- server log (tail)\n' + stack.serverLog.slice(-3000));
  console.log(`${passed} passed, 1 failed`);
  process.exitCode = 1;
} finally {
  await browser?.close().catch(() => {});
  await stack.stop();
}
