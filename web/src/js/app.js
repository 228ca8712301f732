// The app shell: hash navigation between sections, the always-visible status bar (live link,
// robot, run-stop, battery, Stop), the server's route index (what this server can do) and the
// event stream every section listens on.
import { api, describe, getToken, on401 } from './api.js';
import { EventStream } from './events.js';
import * as connect from './connect.js';
import * as scans from './scans.js';
import * as maps from './maps.js';
import * as find from './find.js';
import * as jobs from './jobs.js';
import * as robot from './robot.js';

const sections = { connect, scans, maps, find, jobs, robot };

const ctx = {
  events: new EventStream(),
  routes: new Set(),            // "METHOD /pattern" from GET /api/v1
  connected: false,
  /** True when the server has route `method pattern` (e.g. 'POST /api/v1/maps'). */
  has(route) { return this.routes.has(route); },
  toast(text) {
    const t = document.getElementById('toast');
    t.textContent = text;
    t.classList.add('show');
    clearTimeout(t._timer);
    t._timer = setTimeout(() => t.classList.remove('show'), 4000);
  },
  /** Ask the server who we are; true when the token (or no token) is accepted. */
  async probe() {
    const index = await api('/api/v1');
    this.routes = new Set(index.routes || []);
    this.connected = true;
    for (const s of Object.values(sections)) s.onConnected?.(ctx);
    this.events.connect();
    return index;
  },
  go(section) { location.hash = '#/' + section; },
  robotState: null,
  stop: async () => {
    try {
      await api('/api/v1/robot/stop', { method: 'POST' });
      ctx.toast('Stop sent: the robot is stopping.');
      return { ok: true };
    } catch (err) {
      ctx.toast('Stop failed: ' + describe(err));
      return { ok: false, err };
    }
  },
};
window.okrobot = ctx;  // for the console and the browser tests

function pill(id, text, kind) {
  const node = document.getElementById(id);
  node.textContent = text;
  node.className = 'pill' + (kind ? ' ' + kind : '');
}

ctx.events.has = (route) => ctx.has(route);
ctx.events.onstate = (state) => {
  const kind = state === 'live' ? 'ok' : state === 'unauthorized' ? 'bad' : 'warn';
  pill('st-live', state === 'live' ? 'live' : state, kind);
};

export function showRobotStatus(s) {
  ctx.robotState = s;
  if (!s) return;
  if (!s.connected) {
    pill('st-robot', s.link === 'none' ? 'robot: none' : 'robot: offline', s.link === 'none' ? '' : 'bad');
  } else {
    pill('st-robot', 'robot: ' + (s.mode || 'connected'), s.homed ? 'ok' : 'warn');
  }
  pill('st-runstop', s.runstopped ? 'RUN-STOPPED' : 'run-stop: off', s.runstopped ? 'bad' : s.connected ? 'ok' : '');
  const fraction = s.battery?.percentage;  // 0..1 (sensor_msgs/BatteryState), null when unknown
  const volts = s.battery?.voltage;
  const known = fraction !== null && fraction !== undefined;
  const text = known ? Math.round(fraction * 100) + '%' : volts ? volts.toFixed(1) + ' V' : '?';
  pill('st-battery', 'battery: ' + text, known && fraction < 0.2 ? 'bad' : '');
}
ctx.showRobotStatus = showRobotStatus;

function route() {
  let name = (location.hash.match(/^#\/([a-z]+)/) || [])[1];
  if (!sections[name]) name = ctx.connected ? 'scans' : 'connect';
  for (const node of document.querySelectorAll('main > section')) node.hidden = node.dataset.section !== name;
  for (const a of document.querySelectorAll('#nav a')) {
    if (a.dataset.section === name) a.setAttribute('aria-current', 'page'); else a.removeAttribute('aria-current');
  }
  document.title = 'okrobot — ' + name[0].toUpperCase() + name.slice(1);
  sections[name].show?.(ctx, location.hash);
}

async function start() {
  for (const s of Object.values(sections)) s.init(ctx);
  document.getElementById('st-stop').addEventListener('click', () => ctx.stop());
  on401(() => { if (ctx.connected) ctx.toast('The server refused the token: check it on the Connect page.'); });
  window.addEventListener('hashchange', route);
  ctx.events.on('robot', (data) => showRobotStatus(data));
  try {
    await ctx.probe();
  } catch (err) {
    connect.showProblem(err, !!getToken());
    if (!location.hash.startsWith('#/connect')) location.hash = '#/connect';
  }
  route();
  document.body.dataset.ready = '1';
}

start();
