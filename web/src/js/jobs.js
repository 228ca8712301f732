// Jobs: the pick + place form (with the object confirmed on Find), a live timeline of phases,
// progress and attempts from the jobs/<id> topic, cancel, failure reasons in words, and history.
import { api, describe, el, fmtDuration, fmtTime, isUnavailable, setResult } from './api.js';
import { fillMapSelect } from './find.js';
import { unavailableNote } from './maps.js';
import { MapView } from './mapview.js';
import { api as apiCall, imageUrl } from './api.js';

const SUBMIT = 'POST /api/v1/jobs';
let ctxRef;
let nextPage = '';
let liveOff = null;

const REASONS = {
  object_not_found: 'The robot could not find the object where the map says it is, nor anywhere it looked.',
  ambiguous_query: 'Several objects match the words: confirm the one you mean on the Find page.',
  no_path: 'No free path to the object or the receptacle: something blocks the way.',
  unreachable: 'The object is out of the arm\'s reach from every free spot around it.',
  grasp_failed: 'The gripper did not hold the object after every retry.',
  object_dropped: 'The object slipped out of the gripper on the way.',
  drop_failed: 'The object could not be placed on or in the receptacle.',
  localization_failed: 'The robot could not match what it sees to the map: set the alignment again.',
  robot_link_lost: 'The connection to the robot was lost; it was stopped.',
  runstopped: 'The run-stop is pressed: release it and start the job again.',
  not_homed: 'The robot is not homed: home it, then start again.',
  canceled: 'The job was cancelled.',
  timeout: 'A phase took too long and was stopped.',
  interrupted: 'The server restarted while this job ran; the robot was stopped.',
};
export function reasonText(job) {
  if (!job.error_code) return job.error_msg || '';
  return (REASONS[job.error_code] || job.error_code) + (job.error_msg ? ` (${job.error_msg})` : '');
}

function jobCard(job) {
  const canCancel = ['queued', 'executing'].includes(job.state) && ctxRef.has('POST /api/v1/jobs/{id}/cancel');
  return el('li', { class: 'card', 'data-job': job.id },
    el('h3', { text: `${job.pick} → ${job.place}` }),
    el('p', {}, el('span', { class: 'state ' + job.state, text: job.state }),
      job.phase ? ' ' + job.phase : '', job.progress ? ` · ${Math.round(job.progress * 100)}%` : '',
      job.attempts ? ` · attempt ${job.attempts}` : ''),
    job.state === 'failed' ? el('p', { class: 'error', text: reasonText(job) }) : null,
    el('p', { class: 'muted', text: `${fmtTime(job.created)} · map ${job.map_id}` }),
    el('div', { class: 'row' },
      el('button', { type: 'button', class: 'secondary', text: 'Watch', onclick: () => watch(job) }),
      canCancel ? el('button', { type: 'button', class: 'danger', text: 'Cancel', onclick: () => cancel(job.id) }) : null));
}

async function cancel(id) {
  try { await api(`/api/v1/jobs/${id}/cancel`, { method: 'POST' }); ctxRef.toast('Cancel requested.'); }
  catch (err) { ctxRef.toast(describe(err)); }
}

async function refreshList(append = false) {
  const list = document.getElementById('job-list');
  const state = document.getElementById('job-filter').value;
  const q = new URLSearchParams({ page_size: '20' });
  if (state) q.set('state', state);
  if (append && nextPage) q.set('page_token', nextPage);
  try {
    const r = await api('/api/v1/jobs?' + q);
    nextPage = r.next_page_token || '';
    const cards = r.jobs.map(jobCard);
    if (append) list.append(...cards); else list.replaceChildren(...cards);
    document.getElementById('jobs-empty').hidden = list.children.length > 0;
    document.getElementById('jobs-more').hidden = !nextPage;
  } catch (err) { list.replaceChildren(el('li', { class: 'error', text: describe(err) })); }
}

function watch(job) {
  liveOff?.();
  const box = document.getElementById('job-live');
  const head = el('div');
  const timeline = el('ol', { class: 'timeline', 'aria-label': 'Job timeline' });
  const started = performance.now();
  const update = (j) => {
    job = { ...job, ...j };
    const done = ['succeeded', 'failed', 'canceled'].includes(job.state);
    head.replaceChildren(
      el('h2', { text: `Job ${job.id}: ${job.pick} → ${job.place}` }),
      el('p', {}, el('span', { class: 'state ' + job.state, text: job.state }), ' ', job.phase || ''),
      el('progress', { max: 1, value: job.progress || 0, 'aria-label': 'Job progress' }),
      job.state === 'failed' ? el('p', { class: 'error', text: reasonText(job) }) : '',
      !done && ctxRef.has('POST /api/v1/jobs/{id}/cancel')
        ? el('button', { type: 'button', class: 'danger', text: 'Cancel job', onclick: () => cancel(job.id) }) : '');
  };
  update(job);
  box.replaceChildren(el('div', { class: 'card' }, head, timeline));
  const mapView = showJobMap(job, box.firstChild);
  let lastPhase = '';
  liveOff = ctxRef.events.on('jobs/' + job.id, (data) => {
    const j = data.job || data;
    update(j);
    mapView?.then((v) => { if (v && drawJob(v, j)) v.draw(); });
    const phase = j.phase || '';
    if (phase !== lastPhase || j.state !== undefined) {
      lastPhase = phase;
      timeline.append(el('li', { text: `${fmtDuration((performance.now() - started) / 1000)} · ${j.state || ''} ${phase}` +
        (j.attempt || j.attempts ? ` · attempt ${j.attempt || j.attempts}` : '') +
        (j.distance_remaining !== undefined ? ` · ${Number(j.distance_remaining).toFixed(1)} m to go` : '') }));
    }
    if (['succeeded', 'failed', 'canceled'].includes(job.state)) refreshList();
  });
}

const xy = (p) => (Array.isArray(p) ? { x: p[0], y: p[1], yaw: p[2] } : p);

/** Put the job's path and the robot's map pose (when the event carries them) on `view`. */
function drawJob(view, j) {
  let changed = false;
  const path = j.plan?.path || j.path;
  if (Array.isArray(path)) { view.path = path.map(xy); changed = true; }
  const pose = j.pose_map || j.robot_pose || j.pose;
  if (pose && pose.x !== undefined) { view.robot = xy(pose); changed = true; }
  return changed;
}

/** A small map under the timeline, when the server has the map picture: path and robot drawn live. */
async function showJobMap(job, card) {
  if (!job.map_id || !ctxRef.has('GET /api/v1/maps/{id}/grid')) return null;
  const canvas = el('canvas', { class: 'map-canvas', tabindex: '0', 'aria-label': 'Map with the job\'s path and the robot' });
  card.append(canvas);
  const view = new MapView(canvas);
  try {
    const [png, grid] = await Promise.all([
      ctxRef.has('GET /api/v1/maps/{id}/occupancy.png') ? imageUrl(`/api/v1/maps/${job.map_id}/occupancy.png`) : null,
      apiCall(`/api/v1/maps/${job.map_id}/grid`)]);
    await view.setMap({ pngUrl: png, grid });
    drawJob(view, job);
    view.draw();
    return view;
  } catch (err) {
    canvas.replaceWith(el('p', { class: 'error', text: describe(err) }));
    return null;
  }
}

export function init(ctx) {
  ctxRef = ctx;
  document.getElementById('job-filter').addEventListener('change', () => refreshList());
  document.getElementById('jobs-more').addEventListener('click', () => refreshList(true));
  document.getElementById('job-form').addEventListener('submit', async (e) => {
    e.preventDefault();
    const out = document.getElementById('job-result');
    const body = {
      map_id: document.getElementById('job-map').value,
      pick: document.getElementById('job-pick').value.trim(),
      place: document.getElementById('job-place').value.trim(),
    };
    if (!body.pick || !body.place) { setResult(out, 'Say what to pick and where to place it.', 'error'); return; }
    const c = ctx.confirmed;
    if (c && c.map_id === body.map_id && c.text === body.pick) body.confirm = c.candidate;
    try {
      const job = await api('/api/v1/jobs', { method: 'POST', body,
        headers: { 'Idempotency-Key': crypto.randomUUID ? crypto.randomUUID() : String(Math.random()).slice(2) } });
      setResult(out, `Job ${job.id} ${job.state}.`, 'ok');
      watch(job);
      refreshList();
    } catch (err) {
      setResult(out, isUnavailable(err) ? 'Jobs are not available on this server yet: ' + err.message : describe(err), 'error');
    }
  });
  ctx.events.on('jobs', () => { if (!document.getElementById('sec-jobs').hidden) refreshList(); });
}

function applyAvailability(ctx) {
  const note = document.getElementById('jobs-unavailable');
  const ok = ctx.has(SUBMIT) && ctx.has('GET /api/v1/maps');
  note.hidden = ok;
  note.textContent = ok ? '' : (ctx.has('GET /api/v1/maps') ? '' : unavailableNote('Maps (which jobs need)', 'GET /api/v1/maps') + ' ') +
    'Starting a job may answer "not implemented" until the jobs release.';
}

export function onConnected(ctx) { applyAvailability(ctx); }
export function show(ctx) {
  if (!ctx.connected) return;
  applyAvailability(ctx);
  fillMapSelect(ctx, document.getElementById('job-map'));
  const c = ctx.confirmed;
  document.getElementById('job-confirmed').textContent = c
    ? `Confirmed on Find: "${c.text}" (score ${Number(c.candidate.score).toFixed(2)}); it is pinned when Pick says the same.` : '';
  if (c) document.getElementById('job-pick').value ||= c.text;
  refreshList();
}
