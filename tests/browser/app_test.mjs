// The web app in Debian's chromium against the real server + `okrobot sim` with a synthetic
// home: connect (missing and wrong token explained), upload a scan through the page with tus and
// resume it after a forced reload, see it ready with its thumbnail and frames, the robot panel
// shows the simulated robot and Stop works, an unknown map and a missing map are explained, the event stream
// reconnects, keyboard focus is visible. Any console error fails. Usage: node app_test.mjs
// phone|desktop. Screenshots: build/screenshots/<size>-*.png.
import { mkdirSync, statSync } from 'node:fs';
import { join } from 'node:path';
import { SCREENSHOTS, Stack, check, launch, requirements, uniqueDomain, watchConsole } from './lib.mjs';

const size = process.argv[2] || 'desktop';
const SIZES = {
  desktop: { viewport: { width: 1280, height: 860 } },
  phone: { viewport: { width: 390, height: 844 }, isMobile: true, hasTouch: true, deviceScaleFactor: 2 },
};
if (!SIZES[size]) { console.error('size must be phone or desktop'); process.exit(2); }

const playwright = await requirements();
const TOKEN = 'browser-test-token';
const stack = new Stack({ token: TOKEN, domain: uniqueDomain(size === 'phone' ? 3 : 5) });
let browser;
let passed = 0;
const t0 = Date.now();
const step = async (name, fn) => {
  const start = Date.now();
  await fn();
  passed++;
  console.log(`ok ${passed} - ${size}: ${name} (${Date.now() - start} ms)`);
};

try {
  mkdirSync(SCREENSHOTS, { recursive: true });
  const scanPath = stack.synth('home_seed3.r3d', 60, 3);
  const scanBytes = statSync(scanPath).size;
  await stack.startSim();
  await stack.startServer();
  browser = await launch(playwright);
  const context = await browser.newContext(SIZES[size]);
  const page = await context.newPage();
  page.setDefaultTimeout(20000);
  const consoleWatch = watchConsole(page);
  const shot = (name) => page.screenshot({ path: join(SCREENSHOTS, `${size}-${name}.png`), fullPage: false });

  await step('no token: the Connect page says the server needs one', async () => {
    consoleWatch.expect([401]);
    await page.goto(stack.url + '/');
    await page.waitForSelector('body[data-ready="1"]');
    check(await page.isVisible('#sec-connect'), 'Connect section shown first');
    await page.waitForFunction(() => /needs a token/.test(document.getElementById('connect-result').textContent));
  });

  await step('wrong token: a clear error', async () => {
    await page.fill('#token', 'not-the-token');
    await page.click('#connect-form button[type=submit]');
    await page.waitForFunction(() => /Wrong token/.test(document.getElementById('connect-result').textContent));
    await shot('connect-wrong-token');
  });

  await step('right token: connected, live events, token kept', async () => {
    await page.fill('#token', TOKEN);
    await page.click('#connect-form button[type=submit]');
    await page.waitForFunction(() => /Connected/.test(document.getElementById('connect-result').textContent));
    consoleWatch.expect([]);
    await page.waitForFunction(() => document.getElementById('st-live').textContent === 'live');
    check(await page.evaluate(() => localStorage.getItem('okrobot.token')) === 'browser-test-token', 'token in localStorage');
  });

  // Uploads: small chunks and a slow server so the reload lands mid-upload.
  const patchOffsets = [];
  await step('upload through the page, reload mid-upload, resume from the server offset', async () => {
    await page.evaluate(() => localStorage.setItem('okrobot.chunkBytes', String(256 * 1024)));
    await page.route('**/api/v1/uploads/*', async (route) => {
      if (route.request().method() === 'PATCH') {
        patchOffsets.push(Number(route.request().headers()['upload-offset']));
        await new Promise((r) => setTimeout(r, 100));
      }
      await route.continue();
    });
    await page.goto(stack.url + '/#/scans');
    await page.waitForSelector('body[data-ready="1"]');
    await page.setInputFiles('#scan-file', scanPath);
    await page.waitForFunction(() => {
      const row = document.querySelector('[data-upload]');
      return row && Number(row.dataset.offset || 0) > 0;
    });
    await page.waitForSelector('[data-upload] progress');
    await shot('scans-uploading');
    // Forced reload: the File object is gone, the upload URL stays in localStorage.
    const before = patchOffsets.length;
    await page.reload();
    await page.waitForSelector('body[data-ready="1"]');
    await page.waitForSelector('[data-remembered]');
    const text = await page.textContent('[data-remembered]');
    check(/are on the server/.test(text), 'the unfinished upload says how much is on the server: ' + text);
    await page.setInputFiles('[data-remembered] input[type=file]', scanPath);
    await page.waitForSelector('[data-upload][data-resumed="1"]');
    await page.waitForSelector('[data-upload][data-done="1"]', { timeout: 120000 });
    const after = patchOffsets.slice(before);
    check(after.length > 0 && after[0] > 0, 'first PATCH after the reload resumed at offset > 0: ' + after.join(','));
    check(patchOffsets.length > 2, 'the upload spanned several PATCHes');
    await page.unroute('**/api/v1/uploads/*');
  });

  await step('scan ready in the list with thumbnail, frames, duration; frame strip', async () => {
    await page.waitForSelector('[data-scan][data-state="ready"] img.thumb', { timeout: 60000 });
    await page.waitForFunction(() => document.querySelector('[data-scan] img.thumb').naturalWidth > 0);
    const card = await page.textContent('[data-scan]');
    check(/60 frames/.test(card), 'frame count shown: ' + card);
    check(/ready/.test(card), 'state shown');
    const scans = (await stack.api('/api/v1/scans')).json.scans;
    check(scans.length === 1 && scans[0].size_bytes === scanBytes, 'server has the whole file once');
    await shot('scans-ready');
    await page.click('[data-scan] button:has-text("Frames")');
    await page.waitForFunction(() => [...document.querySelectorAll('#scan-detail .frame-view img')].every((i) => i.naturalWidth > 0));
    await page.waitForFunction(() => document.querySelectorAll('#scan-detail .strip img').length >= 6);
    await page.fill('#frame-slider', '20');
    await page.waitForFunction(() => /Frame 20 of 60/.test(document.querySelector('#scan-detail label').textContent));
    await shot('scans-frames');
  });

  await step('robot panel shows the simulated robot; Stop works', async () => {
    await page.goto(stack.url + '/#/robot');
    await page.waitForSelector('body[data-ready="1"]');
    await page.waitForFunction(() => document.querySelector('[data-fact="connected"]')?.textContent === 'yes', null, { timeout: 30000 });
    const mode = await page.textContent('[data-fact="mode"]');
    check(mode && mode !== '—', 'mode shown: ' + mode);
    check(/battery/.test(await page.textContent('#st-battery')), 'battery always visible');
    await page.click('#robot-stop');
    await page.waitForFunction(() => /^Stopped/.test(document.getElementById('robot-stop-result').textContent));
    await shot('robot');
  });

  await step('alignment for an unknown map and a job without a map are explained', async () => {
    const has = await page.evaluate(() => ({
      maps: window.okrobot.has('GET /api/v1/maps'),
      query: window.okrobot.has('POST /api/v1/maps/{id}/query'),
    }));
    consoleWatch.expect([404]);
    await page.fill('#align-map', 'map_x');
    await page.click('#robot-align button[type=submit]');
    await page.waitForFunction(() => /no map 'map_x'/i.test(document.getElementById('robot-align-result').textContent));
    consoleWatch.expect([]);
    await page.goto(stack.url + '/#/maps');
    await page.waitForSelector('body[data-ready="1"]');
    if (!has.maps) {
      check(/not available on this server yet/.test(await page.textContent('#maps-unavailable')), 'maps note');
    } else {
      await page.waitForSelector('#map-build');
    }
    await shot('maps');
    await page.goto(stack.url + '/#/find');
    await page.waitForSelector('body[data-ready="1"]');
    if (!has.query) check(/not available on this server yet/.test(await page.textContent('#find-unavailable')), 'find note');
    await page.goto(stack.url + '/#/jobs?pick=blue%20mug&place=kitchen%20sink');
    await page.waitForSelector('body[data-ready="1"]');
    check(await page.inputValue('#job-place') === 'kitchen sink', 'the link fills the job form');
    await page.click('#job-form button[type=submit]');
    await page.waitForFunction(() => document.getElementById('job-result').textContent.length > 0);
    const jobText = await page.textContent('#job-result');
    check(/Choose a ready map first/.test(jobText), 'job without a map explained: ' + jobText);
    await shot('jobs');
  });

  await step('event stream reconnects after a drop and resumes', async () => {
    await page.evaluate(() => window.okrobot.events.drop());
    await page.waitForFunction(() => document.getElementById('st-live').textContent !== 'live');
    await page.waitForFunction(() => document.getElementById('st-live').textContent === 'live', null, { timeout: 20000 });
    const seq = await page.evaluate(() => window.okrobot.events.lastSeq.robot || 0);
    await page.waitForFunction((s) => (window.okrobot.events.lastSeq.robot || 0) > s, seq, { timeout: 10000 });
  });

  await step('keyboard: skip link first, nav reachable by Tab, focus visible', async () => {
    await page.goto(stack.url + '/#/scans');
    await page.reload();  // a fresh document: focus starts at the top
    await page.waitForSelector('body[data-ready="1"]');
    await page.keyboard.press('Tab');
    check((await page.evaluate(() => document.activeElement.className)) === 'skip', 'skip link first');
    await page.keyboard.press('Tab');
    const focused = await page.evaluate(() => ({
      text: document.activeElement.textContent,
      outline: getComputedStyle(document.activeElement).outlineStyle,
    }));
    check(focused.text === 'Connect' && focused.outline !== 'none', 'nav link focused with an outline: ' + JSON.stringify(focused));
    await page.keyboard.press('Tab');
    await page.keyboard.press('Enter');
    await page.waitForFunction(() => location.hash === '#/scans');
    const unlabeled = await page.evaluate(() => [...document.querySelectorAll('input, select')].filter((i) =>
      !i.labels?.length && !i.getAttribute('aria-label')).map((i) => i.id || i.outerHTML.slice(0, 60)));
    check(unlabeled.length === 0, 'every input has a label: ' + unlabeled.join(', '));
  });

  check(consoleWatch.errors.length === 0, 'console errors:\n' + consoleWatch.errors.join('\n'));
  await context.close();
  console.log(`${passed} passed, 0 failed (${size}, ${((Date.now() - t0) / 1000).toFixed(1)} s; screenshots in ${SCREENSHOTS})`);
} catch (err) {
  console.error(`not ok - ${size}: ${err.stack || err}`);
  if (stack.serverLog) console.error('--- server log (tail)\n' + stack.serverLog.slice(-3000));
  console.log(`${passed} passed, 1 failed`);
  process.exitCode = 1;
} finally {
  await browser?.close().catch(() => {});
  await stack.stop();
}
