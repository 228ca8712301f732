// Robot: link, mode, run-stop, homed, battery, pose, joints, and a big Stop button.
import { api, describe, el, fmtTime, isUnavailable, setResult } from './api.js';

let ctxRef;
let robotConnected = false;  // from the last robot state: the camera is polled only while connected
let alignment = null;  // the latest stored alignment (GET /api/v1/robot)

function render(s) {
  const dl = document.getElementById('robot-facts');
  if (!s) return;
  robotConnected = !!s.connected;
  const rows = [
    ['link', s.link],
    ['connected', s.connected ? 'yes' : 'no'],
    ['mode', s.mode || '—'],
    ['run-stop', s.runstopped ? 'RUN-STOPPED (motion refused)' : 'off'],
    ['homed', s.homed ? 'yes' : 'no (motion refused until homed)'],
    ['battery', s.battery?.percentage !== null && s.battery?.percentage !== undefined
      ? `${Math.round(s.battery.percentage * 100)}%` + (s.battery.voltage ? ` (${s.battery.voltage.toFixed(2)} V)` : '')
      : s.battery?.voltage ? s.battery.voltage.toFixed(2) + ' V' : '—'],
    ['pose (odom)', s.pose ? `x ${s.pose.x.toFixed(2)} m, y ${s.pose.y.toFixed(2)} m, yaw ${(s.pose.yaw * 180 / Math.PI).toFixed(0)}°` : '—'],
    ['velocity', s.velocity ? `${s.velocity.linear.toFixed(2)} m/s, ${s.velocity.angular.toFixed(2)} rad/s` : '—'],
    ['updates', s.updates ?? '—'],
  ];
  // GET /api/v1/robot carries the latest alignment (robot events do not): keep the last one seen.
  if (s.alignment !== undefined) alignment = s.alignment;
  rows.push(['alignment', alignment
    ? `map ${alignment.map_id}: stood at (${alignment.pose.x.toFixed(2)}, ${alignment.pose.y.toFixed(2)}) m, ` +
      `${Math.round(alignment.pose.yaw * 180 / Math.PI)}° (${fmtTime(alignment.created)})`
    : 'none yet (Maps page: Set alignment)']);
  const joints = Object.entries(s.joints || {});
  dl.replaceChildren(...rows.flatMap(([k, v]) => [el('dt', { text: k }), el('dd', { text: String(v), 'data-fact': k })]));
  if (joints.length) {
    dl.append(el('dt', { text: 'joints' }),
      el('dd', { text: joints.map(([n, j]) => `${n} ${Number(j.position).toFixed(3)}`).join(', ') }));
  }
  ctxRef.showRobotStatus(s);
}

async function load() {
  try { render(await api('/api/v1/robot')); }
  catch (err) { document.getElementById('robot-facts').replaceChildren(el('dd', { class: 'error', text: describe(err) })); }
}

export function init(ctx) {
  ctxRef = ctx;
  document.getElementById('robot-stop').addEventListener('click', async () => {
    const out = document.getElementById('robot-stop-result');
    setResult(out, 'Stopping…');
    const r = await ctx.stop();
    setResult(out, r.ok ? 'Stopped: zero velocity sent, trajectories cancelled.' : 'Stop failed: ' + describe(r.err),
      r.ok ? 'ok' : 'error');
  });
  document.getElementById('robot-align').addEventListener('submit', async (e) => {
    e.preventDefault();
    const out = document.getElementById('robot-align-result');
    const body = {
      map_id: document.getElementById('align-map').value.trim(),
      pose: { x: Number(document.getElementById('align-x').value), y: Number(document.getElementById('align-y').value),
        yaw: Number(document.getElementById('align-yaw').value) * Math.PI / 180 },
    };
    setResult(out, 'Sending…');
    try {
      const stored = await api('/api/v1/robot/alignment', { method: 'POST', body });
      setResult(out, 'Alignment stored.', 'ok');
      alignment = stored;
      load();
    } catch (err) {
      setResult(out, isUnavailable(err) ? 'Alignment is not available on this server yet: ' + err.message : describe(err), 'error');
    }
  });
  let last = 0;
  ctx.events.on('robot', (s) => {
    // Telemetry comes at up to 10 Hz; redraw the table at most 4 times a second.
    const now = performance.now();
    if (!document.getElementById('sec-robot').hidden && now - last > 250) { last = now; render(s); }
  });
  // The head camera: GET /api/v1/robot/camera.png every 2 s while the Robot page is open.
  setInterval(refreshCamera, 2000);
}

let cameraUrl = null;
let cameraBusy = false;
async function refreshCamera() {
  const note = document.getElementById('robot-camera');
  const img = document.getElementById('robot-camera-img');
  if (document.getElementById('sec-robot').hidden || cameraBusy) return;
  if (!robotConnected) {
    img.hidden = true;
    note.textContent = 'No head-camera picture: the robot is not connected.';
    return;
  }
  cameraBusy = true;
  try {
    const blob = await api('/api/v1/robot/camera.png', { as: 'blob' });
    if (cameraUrl) URL.revokeObjectURL(cameraUrl);
    cameraUrl = URL.createObjectURL(blob);
    img.src = cameraUrl;
    img.hidden = false;
    note.textContent = 'Last head-camera frame, ' + new Date().toLocaleTimeString();
  } catch (err) {
    img.hidden = true;
    note.textContent = 'No head-camera picture: ' + describe(err);
  } finally {
    cameraBusy = false;
  }
}

export function onConnected() { load(); }
export function show(ctx) { if (ctx.connected) load(); }
