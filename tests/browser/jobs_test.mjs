// Maps, Find and Jobs in Debian's chromium against the real stack: `okrobot serve` with
// robot.link=dds, `okrobot sim --speed 10` playing the synthetic home the scan was taken in (loopback
// DDS), nothing faked. Build the map on the page (live progress from maps/<id>), align the robot by
// two clicks on the map where the simulator says it stands (checked in GET /api/v1/robot), find the
// object and confirm it, start a job and watch its live timeline (real phases from jobs/<id>, the
// robot's trail on the map) to its end (succeeded, or the failure reason in words), then start a
// second one and cancel it mid-way (canceled). Desktop and phone (390x844) pages run side by side;
// screenshots of the map and of a running job at both sizes go to build/screenshots/{desktop,phone}-*.png.
// Any console error fails. Usage: node jobs_test.mjs
import { mkdirSync, statSync } from 'node:fs';
import { dirname, join } from 'node:path';
import {
  SCREENSHOTS, Stack, check, inverse, launch, matmul, planar, planarPose, quatPose, readFileSync, requirements,
  uniqueDomain, watchConsole, zipEntry,
} from './lib.mjs';

const SEED = 1;
const FRAMES = 900;       // 30 s of the home: enough of it mapped for its tasks (tests/integration/test_jobs_e2e.py)
const SPEED = 10;         // the sim's clock runs 10x; the server follows rt/clock
const JOB_TIMEOUT_MS = Number(process.env.OKROBOT_BROWSER_JOB_TIMEOUT_S || 240) * 1000;
const TOKEN = 'browser-jobs-token';
const SIZES = {
  desktop: { viewport: { width: 1280, height: 900 } },
  phone: { viewport: { width: 390, height: 844 }, isMobile: true, hasTouch: true, deviceScaleFactor: 2 },
};

const playwright = await requirements();
const stack = new Stack({ token: TOKEN, domain: uniqueDomain(11) });
let browser;
let passed = 0;
const t0 = Date.now();
const seen = {};  // what the run saw, for the summary
const step = async (name, fn) => {
  const start = Date.now();
  await fn();
  passed++;
  console.log(`ok ${passed} - jobs: ${name} (${((Date.now() - start) / 1000).toFixed(1)} s)`);
};
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

async function openPage(size) {
  const context = await browser.newContext(SIZES[size]);
  await context.addInitScript((t) => localStorage.setItem('okrobot.token', t), TOKEN);
  const page = await context.newPage();
  page.setDefaultTimeout(30000);
  const consoleWatch = watchConsole(page);
  // CSS pixels (390x844 on the phone, not 2x): small enough to commit under docs/images.
  const shot = (name) => page.screenshot({ path: join(SCREENSHOTS, `${size}-${name}.png`), scale: 'css' });
  return { page, consoleWatch, shot, context };
}

async function go(page, hash) {
  await page.goto(stack.url + '/' + hash);
  await page.waitForSelector('body[data-ready="1"]');
  await page.waitForFunction(() => document.getElementById('st-live').textContent === 'live');
}

/** The live job view's state, phase and timeline as the page shows them. */
const liveView = (page) => page.evaluate(() => {
  const card = document.querySelector('#job-live [data-live-job]');
  return card && {
    id: card.dataset.liveJob,
    state: card.dataset.state,
    now: card.querySelector('.now')?.textContent || '',
    reason: card.querySelector('.reason')?.textContent || '',
    text: card.textContent,
    phases: [...card.querySelectorAll('.timeline li')].map((li) => li.dataset.phase),
    states: [...card.querySelectorAll('.timeline li')].map((li) => li.dataset.state),
  };
});

try {
  mkdirSync(SCREENSHOTS, { recursive: true });
  const scanPath = stack.synth(`home_seed${SEED}.r3d`, FRAMES, SEED, { cache: join(dirname(SCREENSHOTS), 'browser-cache') });
  const zip = readFileSync(scanPath);
  const scene = JSON.parse(zipEntry(zip, 'okrobot/scene.json'));
  const tasks = JSON.parse(zipEntry(zip, 'okrobot/tasks.json')).tasks;
  const plain = tasks.filter((t) => t.pick.kind === 'plain' && t.place.kind === 'plain');
  const task = (plain.length ? plain : tasks)[0];
  const start = await stack.startSim({ scene: scanPath, speed: SPEED });
  await stack.startServer();
  const up = await stack.api(`/api/v1/scans?name=home_seed${SEED}.r3d`, { method: 'POST', raw: zip });
  check(up.status === 201, 'scan uploaded: ' + JSON.stringify(up).slice(0, 300));
  const scanId = up.json.id;
  for (let i = 0; i < 600 && (await stack.api('/api/v1/scans/' + scanId)).json.state === 'indexing'; i++) await sleep(200);
  check((await stack.api('/api/v1/scans/' + scanId)).json.state === 'ready', 'scan ready');
  console.log(`# scan ${statSync(scanPath).size} bytes, ${FRAMES} frames; sim start (world) ${JSON.stringify(start)}; ` +
    `task: "${task.pick.text}" -> "${task.place.text}"`);

  browser = await launch(playwright);
  const desk = await openPage('desktop');
  const phone = await openPage('phone');
  const { page } = desk;
  let mapId;

  await step('build the map on the page: live progress from maps/<id>, then ready', async () => {
    await go(page, '#/maps');
    await page.waitForSelector(`#map-scan option[value="${scanId}"]`, { state: 'attached' });
    // Every text the progress box shows, to check the live phases afterwards.
    await page.evaluate(() => {
      window.progressTexts = [];
      const box = document.getElementById('map-progress');
      new MutationObserver(() => window.progressTexts.push(box.textContent)).observe(box, { childList: true, subtree: true });
    });
    await page.click('#map-build button[type=submit]');
    await page.waitForFunction(() => /Building map map_/.test(document.getElementById('map-build-result').textContent));
    mapId = (await page.textContent('#map-build-result')).match(/map_[0-9a-z]+/)[0];
    await page.waitForFunction(() => /^ready/.test(document.getElementById('map-progress').textContent), null, { timeout: 300000 });
    const texts = await page.evaluate(() => window.progressTexts);
    seen.mapProgress = texts.filter((t) => /frames/.test(t)).slice(-1)[0] || '';
    check(texts.some((t) => /building/.test(t)), 'the build was shown as building: ' + texts.slice(0, 3).join(' | '));
    check(seen.mapProgress, 'live progress with frames was shown: ' + texts.join(' | ').slice(0, 400));
    await page.waitForFunction(() => window.okrobot.mapView.hasFrame());
    check(/backend/.test(await page.textContent('#map-facts')), 'map facts shown');
  });

  // The robot's start pose in the map frame: world -> scan file (scene.json) -> map (T_scan_map).
  const map = (await stack.api('/api/v1/maps/' + mapId)).json;
  const T_scan_map = map.T_scan_map || map.result.T_scan_map;
  const T_map_world = inverse(matmul(quatPose(scene.T_world_file), T_scan_map));
  const robotInMap = planar(matmul(T_map_world, planarPose(start.x, start.y, start.yaw)));
  const face = { x: robotInMap.x + 0.8 * Math.cos(robotInMap.yaw), y: robotInMap.y + 0.8 * Math.sin(robotInMap.yaw) };

  await step('align by two clicks on the map; GET /api/v1/robot shows it', async () => {
    await page.click('#map-fit');
    await page.locator('#map-canvas').scrollIntoViewIfNeeded();
    await page.click('#map-align');
    const a = await page.evaluate(([x, y]) => window.okrobot.mapView.clientPoint(x, y), [robotInMap.x, robotInMap.y]);
    const b = await page.evaluate(([x, y]) => window.okrobot.mapView.clientPoint(x, y), [face.x, face.y]);
    const box = await page.locator('#map-canvas').boundingBox();
    const inside = (p) => p.x > box.x && p.x < box.x + box.width && p.y > box.y && p.y < box.y + box.height;
    check(inside(a) && inside(b), `both points on the canvas: ${JSON.stringify({ a, b, box, robotInMap })}`);
    await page.mouse.click(a.x, a.y);
    await page.waitForFunction(() => /now click a point it faces/.test(document.getElementById('map-align-result').textContent));
    await page.mouse.click(b.x, b.y);
    await page.waitForFunction(() => /^Aligned|HTTP|not/.test(document.getElementById('map-align-result').textContent));
    const said = await page.textContent('#map-align-result');
    check(/^Aligned: the robot stood at/.test(said), 'the page says it is aligned: ' + said);
    const robot = (await stack.api('/api/v1/robot')).json;
    const al = robot.alignment;
    check(al && al.map_id === mapId && al.method === 'two_points', 'alignment stored: ' + JSON.stringify(al));
    const dist = Math.hypot(al.pose.x - robotInMap.x, al.pose.y - robotInMap.y);
    const dyaw = Math.abs(Math.atan2(Math.sin(al.pose.yaw - robotInMap.yaw), Math.cos(al.pose.yaw - robotInMap.yaw)));
    seen.alignError = `${(dist * 100).toFixed(1)} cm, ${(dyaw * 180 / Math.PI).toFixed(1)} deg`;
    check(dist < 0.1 && dyaw < 0.1, `the clicks landed where the robot stands (off by ${seen.alignError})`);
    check(Math.abs(al.odom_pose.x - robot.pose.x) < 0.05, 'odometry pose stored with it');
    await desk.shot('map');
    await go(phone.page, '#/maps');
    await phone.page.click(`[data-map="${mapId}"] button`);
    await phone.page.waitForFunction(() => /^Aligned/.test(document.getElementById('map-align-result').textContent));
    await phone.page.locator('#map-canvas').scrollIntoViewIfNeeded();
    await phone.shot('map');
  });

  await step(`find "${task.pick.text}" and confirm a candidate`, async () => {
    await page.click('#nav a[data-section="find"]');
    await page.waitForSelector(`#find-map option[value="${mapId}"]`, { state: 'attached' });
    await page.fill('#find-text', task.pick.text);
    await page.press('#find-text', 'Enter');
    await page.waitForFunction(() => /Found|Several|Nothing/.test(document.getElementById('find-result').textContent));
    seen.find = await page.textContent('#find-result');
    check(!/Nothing/.test(seen.find), 'the object is found: ' + seen.find);
    await page.waitForSelector('[data-candidate="0"]');
    await page.click('button:has-text("This one")');
    await page.waitForFunction(() => /Confirmed candidate 1/.test(document.getElementById('find-result').textContent));
  });

  let jobId;
  await step('start a job: live timeline with real phases, robot on the map, at phone size too', async () => {
    await page.click('#nav a[data-section="jobs"]');
    await page.waitForSelector(`#job-map option[value="${mapId}"]`, { state: 'attached' });
    check(await page.inputValue('#job-pick') === task.pick.text, 'pick prefilled from Find');
    await page.fill('#job-place', task.place.text);
    // The plan preview from where the robot stands (POST /maps/{id}/plan, the overlay picture).
    await page.click('#job-preview-button');
    await page.waitForSelector('#job-preview [data-plan] img.plan-overlay[src^="blob:"]');
    seen.preview = (await page.textContent('#job-preview')).replace(/\s+/g, ' ').trim();
    check(/Pick ".+": /.test(seen.preview) && /Place ".+": /.test(seen.preview), 'both legs in words: ' + seen.preview);
    await page.click('#job-form button[type=submit]');
    await page.waitForFunction(() => /Job job_\w+ queued/.test(document.getElementById('job-result').textContent));
    jobId = (await page.textContent('#job-result')).match(/job_\w+/)[0];
    const posted = (await stack.api('/api/v1/jobs/' + jobId)).json;
    check(posted.confirm && posted.confirm.center, 'the confirmed object is pinned: ' + JSON.stringify(posted.confirm));
    // The phone watches the same job from the history list (its timeline filled from the job's history).
    await go(phone.page, '#/jobs');
    await phone.page.click(`[data-job="${jobId}"] button:has-text("Watch")`);
    // Running: driving to the object (the real jobs/<id> events), the robot and its trail on the map.
    const driving = (p) => p.waitForFunction(() => {
      const card = document.querySelector('#job-live [data-live-job]');
      return card && (card.dataset.state !== 'executing' && card.dataset.state !== 'queued' ||
        [...card.querySelectorAll('.timeline li')].some((li) => li.dataset.phase === 'navigating_to_object'));
    }, null, { timeout: JOB_TIMEOUT_MS });
    await Promise.all([driving(page), driving(phone.page)]);
    await page.waitForTimeout(1000);  // a little trail
    for (const w of [desk, phone]) {
      await w.page.waitForSelector('#job-live canvas.map-canvas[data-ready="1"]');
      await w.page.evaluate(() => document.getElementById('job-live').scrollIntoView({ block: 'start' }));
      await w.page.evaluate(() => window.scrollBy(0, -document.querySelector('header')?.offsetHeight || 0));
    }
    await Promise.all([desk.shot('job-running'), phone.shot('job-running')]);
    const view = await liveView(page);
    seen.runningDesktop = view.now.trim();
    seen.runningPhone = (await liveView(phone.page)).now.trim();
    check(view.phases.includes('localizing'), 'timeline starts with localizing: ' + view.phases.join(','));
    check(view.state !== 'executing' || view.phases.includes('navigating_to_object'), 'driving shown: ' + view.phases);
    check(!/null|undefined|NaN/.test(view.text), 'no null/undefined/NaN in the job view: ' + view.text);
    check((await liveView(phone.page)).phases.includes('localizing'), 'the phone\'s timeline has the history');
  });

  await step('the job ends: succeeded, or the state and the reason in words', async () => {
    await page.waitForFunction(() => ['succeeded', 'failed', 'canceled'].includes(
      document.querySelector('#job-live [data-live-job]')?.dataset.state), null, { timeout: JOB_TIMEOUT_MS });
    await page.waitForTimeout(500);  // the timings come with the job's detail after the end
    const view = await liveView(page);
    const job = (await stack.api('/api/v1/jobs/' + jobId)).json;
    seen.job = { state: job.state, error_code: job.error_code, error_msg: job.error_msg, phases: view.phases.join(' > '),
      timings: (job.timings || []).map((t) => `${t.phase} ${t.seconds.toFixed(1)}s`).join(', '),
      wall_s: job.finished && job.created ? (job.finished - job.created).toFixed(1) : '?' };
    check(view.state === job.state, `the page shows the server's state (${view.state} vs ${job.state})`);
    check(view.phases.length >= 2 && view.phases.every((p) => p === '' || /^[a-z_]+$/.test(p)), 'real phases: ' + view.phases);
    if (job.state === 'succeeded') {
      check(/Done:/.test(view.text), 'success said in words');
      check(/Time per phase/.test(view.text), 'timings shown');
      check(view.text.includes(job.error_msg || 'Done'), 'the server\'s words for it');
    } else {
      check(view.reason.length > 20 && !/^[a-z_]+$/.test(view.reason), 'failure reason in words: ' + view.reason);
      check(!job.error_code || view.reason.includes(job.error_msg || ''), 'the server\'s message is shown too');
    }
    await page.waitForSelector(`[data-job="${jobId}"][data-state="${job.state}"]`);
    await desk.shot('job-done');
  });

  await step('a second job canceled mid-way ends canceled', async () => {
    // The same words again (found in this map for sure); the robot sets off for the object.
    const body = { map_id: mapId, pick: task.pick.text, place: task.place.text };
    await page.fill('#job-pick', body.pick);
    await page.fill('#job-place', body.place);
    await page.click('#job-form button[type=submit]');
    await page.waitForFunction((prev) => {
      const m = document.getElementById('job-result').textContent.match(/Job (job_\w+) queued/);
      return m && m[1] !== prev;
    }, jobId);
    const second = (await page.textContent('#job-result')).match(/job_\w+/)[0];
    // Cancel mid-way: once it executes, as soon as it drives or after 3 s of localizing (which
    // takes 10-20 s here; a job that fails in it would leave nothing to cancel).
    // The live view shows the second job (not the first one's finished card) and it has left the queue.
    await page.waitForFunction((id) => {
      const card = document.querySelector(`#job-live [data-live-job="${id}"]`);
      return card && card.dataset.state !== 'queued';
    }, second, { timeout: JOB_TIMEOUT_MS });
    await page.waitForFunction(() => [...document.querySelectorAll('#job-live .timeline li')]
      .some((li) => li.dataset.phase.startsWith('navigating')), null, { timeout: 3000 }).catch(() => {});
    if ((await liveView(page)).state !== 'executing') {
      const j = (await stack.api('/api/v1/jobs/' + second)).json;
      throw new Error(`the second job is not running (${(await liveView(page)).state}): ${j.state} ${j.error_code} ${j.error_msg}`);
    }
    const before = await liveView(page);
    seen.lastJob = second;
    // Both together: a rejected wait must fail this step, not escape as an unhandled rejection
    // (which ends node before the finally that stops the server and the simulator).
    const [answer] = await Promise.all([
      page.waitForResponse((r) => r.url().endsWith(`/api/v1/jobs/${second}/cancel`), { timeout: 10000 }),
      page.click('#job-live button:has-text("Cancel job")', { timeout: 10000 }),
    ]);
    check(answer.status() === 200, 'cancel answered ' + answer.status() + ' ' + (await answer.text()).slice(0, 200));
    await page.waitForFunction(() => ['canceled', 'failed', 'succeeded'].includes(
      document.querySelector('#job-live [data-live-job]')?.dataset.state), null, { timeout: 60000 });
    const view = await liveView(page);
    check(view.states.includes('canceled'), 'the timeline shows canceled: ' + view.states.join(','));
    check(/Canceled: the robot stopped/.test(view.text), 'said in words');
    const job = (await stack.api('/api/v1/jobs/' + second)).json;
    check(job.state === 'canceled', 'the server says canceled: ' + job.state);
    await page.waitForSelector(`[data-job="${second}"][data-state="canceled"]`);
    const at = (st) => job.events.find((e) => e.data?.state === st)?.time;
    seen.cancel = `canceled during ${before.phases.slice(-1)[0]}; canceling -> canceled in ` +
      `${(at('canceled') - at('canceling')).toFixed(2)} s`;
    const status = (await stack.api('/api/v1/status')).json;
    seen.status = JSON.stringify(status).slice(0, 120);
  });

  for (const [size, w] of [['desktop', desk], ['phone', phone]]) {
    check(w.consoleWatch.errors.length === 0, `${size} console errors:\n` + w.consoleWatch.errors.join('\n'));
  }
  console.log('# saw: ' + JSON.stringify(seen));
  console.log(`${passed} passed, 0 failed (jobs, ${((Date.now() - t0) / 1000).toFixed(1)} s; screenshots in ${SCREENSHOTS})`);
} catch (err) {
  console.error('not ok - jobs: ' + (err.stack || err));
  console.error('# saw: ' + JSON.stringify(seen));
  if (seen.lastJob) {
    const j = (await stack.api('/api/v1/jobs/' + seen.lastJob).catch(() => ({})))?.json;
    console.error('# last job: ' + JSON.stringify({ state: j?.state, error_code: j?.error_code,
      events: (j?.events || []).map((e) => [e.time, e.data?.state, e.data?.phase]) }));
  }
  if (stack.serverLog) console.error('--- server log (tail)\n' + stack.serverLog.slice(-4000));
  if (stack.simLog) console.error('--- sim log (tail)\n' + stack.simLog.slice(-1500));
  console.log(`${passed} passed, 1 failed`);
  process.exitCode = 1;
} finally {
  await browser?.close().catch(() => {});
  await stack.stop();
}
