// Jobs: the pick + place form (with the object confirmed on Find), a live timeline of phases,
// progress and attempts from the jobs/<id> topic, cancel, failure reasons in words, and history.
import { api, describe, el, fmtDuration, fmtTime, imageUrl, isUnavailable, setResult } from './api.js';
import { fillMapSelect } from './find.js';
import { unavailableNote } from './maps.js';
import { MapView } from './mapview.js';

const SUBMIT = 'POST /api/v1/jobs';
let ctxRef;
let nextPage = '';
let liveOff = null;
let previewed = null;  // the last plan preview {map_id, pick, place, path}: drawn under a job that matches it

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
  low_battery: 'The battery is too low to start: charge the robot first.',
  not_aligned: 'The map has no alignment: on the Maps page press "Set alignment" and click where the robot stands.',
  not_implemented: 'This server cannot run the task yet (not implemented).',
  unknown: 'The task stopped for a reason the server did not name.',
};

/** What each phase means, for the timeline. */
export const PHASES = {
  localizing: 'finding itself on the map',
  navigating_to_object: 'driving to the object',
  perceiving_object: 'looking at the object',
  grasping: 'grasping it',
  lifting: 'lifting it',
  navigating_to_receptacle: 'driving to the receptacle',
  perceiving_receptacle: 'looking at the receptacle',
  dropping: 'putting it down',
  done: 'done',
};
const TERMINAL = ['succeeded', 'failed', 'canceled'];

/** A refused job (409 with a `gate`) in words a person can act on. */
function refusalText(err) {
  const gate = err.problem?.gate;
  if (gate && REASONS[gate]) return 'The robot cannot start: ' + REASONS[gate] + ` (${err.message})`;
  return describe(err);
}
export function reasonText(job) {
  if (!job.error_code) return job.error_msg || '';
  return (REASONS[job.error_code] || job.error_code) + (job.error_msg ? ` (${job.error_msg})` : '');
}

function jobCard(job) {
  const canCancel = ['queued', 'executing'].includes(job.state) && ctxRef.has('POST /api/v1/jobs/{id}/cancel');
  return el('li', { class: 'card', 'data-job': job.id, 'data-state': job.state },
    el('h3', { text: `${job.pick} → ${job.place}` }),
    el('p', {}, el('span', { class: 'state ' + job.state, text: job.state }),
      job.phase ? ' ' + job.phase : '', job.progress ? ` · ${Math.round(job.progress * 100)}%` : '',
      job.attempts ? ` · attempt ${job.attempts}` : ''),
    job.state === 'failed' ? el('p', { class: 'error', text: reasonText(job) }) : null,
    el('p', { class: 'muted', text: `${fmtTime(job.created)} · map ${job.map_id}` +
      (job.started && job.finished ? ` · took ${fmtDuration(job.finished - job.started)}` : '') }),
    el('div', { class: 'row' },
      el('button', { type: 'button', class: 'secondary', text: 'Watch', 'aria-label': `Watch job ${job.id}`, onclick: () => watch(job) }),
      canCancel ? el('button', { type: 'button', class: 'danger', text: 'Cancel', 'aria-label': `Cancel job ${job.id}`,
        onclick: () => cancel(job.id) }) : null));
}

async function cancel(id) {
  try { await api(`/api/v1/jobs/${id}/cancel`, { method: 'POST' }); ctxRef.toast('Cancel requested: the robot stops.'); }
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

const phaseText = (phase) => (phase ? phase + (PHASES[phase] ? ` (${PHASES[phase]})` : '') : '');

/**
 * The live view of one job: its state, phase, progress, attempt and distance to go; a timeline of
 * its state and phase changes (its history from GET /jobs/{id}, then the jobs/<id> events); the
 * robot's trail on the map; at the end the failure reason in words and the time per phase.
 */
function watch(job) {
  liveOff?.();
  const box = document.getElementById('job-live');
  const head = el('div');
  // One button for the whole view (the head is redrawn at every event; a button in it would be
  // replaced under the pointer).
  const cancelButton = el('button', { type: 'button', class: 'danger', text: 'Cancel job', onclick: () => cancel(job.id) });
  const timeline = el('ol', { class: 'timeline', 'aria-label': 'Job timeline' });
  const timings = el('p', { class: 'muted timings' });
  const mapSlot = el('div');
  const card = el('div', { class: 'card', 'data-live-job': job.id }, head, cancelButton, mapSlot, timeline, timings);
  box.replaceChildren(card);
  let distance = null;
  const update = (j) => {
    const { event, job_id, message, ...fields } = j;
    job = { ...job, ...fields };
    if (fields.attempt) job.attempts = Math.max(job.attempts || 0, fields.attempt);
    if (fields.distance_remaining !== undefined) distance = fields.distance_remaining;
    if (fields.phase && !String(fields.phase).startsWith('navigating')) distance = null;
    const done = TERMINAL.includes(job.state);
    card.dataset.state = job.state;
    head.replaceChildren(
      el('h2', { text: `Job ${job.id}: ${job.pick} → ${job.place}` }),
      el('p', { class: 'now' }, el('span', { class: 'state ' + job.state, text: job.state }), ' ', phaseText(job.phase),
        !done && job.attempts ? ` · attempt ${job.attempts}` : '',
        !done && distance > 0.05 ? ` · ${Number(distance).toFixed(1)} m to go` : ''),
      el('progress', { max: 1, value: job.progress || 0, 'aria-label': 'Job progress' }),
      job.state === 'failed' || (job.state === 'canceled' && job.error_msg && job.error_msg !== 'canceled')
        ? el('p', { class: 'error reason', text: reasonText(job) }) : '',
      job.state === 'succeeded' ? el('p', { class: 'ok', text: `Done: ${job.error_msg || `"${job.pick}" is at "${job.place}"`}.` }) : '',
      job.state === 'canceled' ? el('p', { class: 'muted', text: 'Canceled: the robot stopped.' }) : '');
    cancelButton.hidden = done || job.state === 'canceling' || !ctxRef.has('POST /api/v1/jobs/{id}/cancel');
  };
  update(job);

  // Timeline entries: one per state or phase change, timed from the job's creation.
  let last = null;
  const t0 = () => job.created || 0;
  const addEntry = (time, d) => {
    const state = d.state || last?.state || job.state;
    const phase = d.phase || last?.phase || '';
    if (last && last.state === state && last.phase === phase) return;
    last = { state, phase, time };
    const attempt = d.attempt || d.attempts;
    // "executing" is implied by a phase; other states (queued, canceling, the end) are said.
    const words = [state !== 'executing' || !phase ? state : '', phase ? PHASES[phase] || phase : ''].filter(Boolean).join(' · ');
    timeline.append(el('li', { 'data-phase': phase, 'data-state': state },
      el('span', { class: 'when', text: `+${fmtDuration(Math.max(0, time - t0()))}` }), ' ', words,
      phase && PHASES[phase] ? el('span', { class: 'muted', text: ` (${phase})` }) : '',
      attempt > 1 ? ` · attempt ${attempt}` : ''));
  };

  const mapView = showJobMap(job, mapSlot);
  const onMap = (j) => mapView.then((v) => { if (v && drawJob(v, j)) v.draw(); });
  const finished = async () => {
    refreshList();
    try {
      const detail = await api(`/api/v1/jobs/${job.id}`);
      update(detail);
      onMap(detail);
      timings.textContent = (detail.timings || []).length
        ? 'Time per phase (robot clock): ' + detail.timings.map((t) => `${t.phase} ${fmtDuration(t.seconds)}`).join(', ') : '';
    } catch (err) { timings.textContent = describe(err); }
  };

  // Live events first (buffered), then the stored history, then the buffer: nothing is missed.
  let pending = [];
  const apply = (data, time) => {
    update(data);
    onMap(data);
    if (data.state !== undefined || data.event === 'phase') addEntry(time, data);
    if (data.state && TERMINAL.includes(data.state)) finished();
  };
  liveOff = ctxRef.events.on('jobs/' + job.id, (data, message) => {
    const time = message?.time || Date.now() / 1000;
    if (pending) pending.push([data, time]); else apply(data, time);
  });
  api(`/api/v1/jobs/${job.id}`).then((detail) => {
    const { events: history, ...fields } = detail;
    job = { ...job, ...fields };
    for (const e of history || []) if (e.data) addEntry(e.time, e.data);
    update(job);
    if (TERMINAL.includes(job.state)) finished();
  }).catch(() => {}).finally(() => {
    const queued = pending;
    pending = null;
    for (const [data, time] of queued) apply(data, time);
  });
}

const xy = (p) => (Array.isArray(p) ? { x: p[0], y: p[1], yaw: p[2] } : p);

/** Put the job's plan path and the robot (its map pose, and the trail it leaves) on `view`. */
function drawJob(view, j) {
  let changed = false;
  const path = j.plan?.path || j.path;
  if (Array.isArray(path) && path.length) { view.path = path.map(xy); changed = true; }
  const pose = j.pose_map;
  if (pose && pose.x !== undefined) {
    view.robot = xy(pose);
    const prev = view.trail[view.trail.length - 1];
    if (!prev || Math.hypot(prev.x - pose.x, prev.y - pose.y) > 0.02) view.trail.push({ x: pose.x, y: pose.y });
    changed = true;
  }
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
      api(`/api/v1/maps/${job.map_id}/grid`)]);
    await view.setMap({ pngUrl: png, grid });
    if (previewed && previewed.map_id === job.map_id && previewed.pick === job.pick && previewed.place === job.place) {
      view.path = previewed.path.map(xy);
    }
    drawJob(view, job);
    view.draw();
    canvas.dataset.ready = '1';
    return view;
  } catch (err) {
    canvas.replaceWith(el('p', { class: 'error', text: describe(err) }));
    return null;
  }
}

/** The robot's pose in map `mapId` now: its odometry through the stored alignment, or null. */
async function robotInMap(mapId) {
  const robot = await api('/api/v1/robot');
  const a = robot.alignment;
  if (!a || a.map_id !== mapId || !robot.pose) return null;
  const t = a.map_from_odom, p = robot.pose;
  const c = Math.cos(t.yaw), s = Math.sin(t.yaw);
  return { x: t.x + c * p.x - s * p.y, y: t.y + s * p.x + c * p.y, yaw: t.yaw + p.yaw };
}

const legText = (name, leg) => {
  if (!leg) return '';
  if (leg.ok) return `${name} "${leg.text}": reachable` + (leg.path?.length_m ? `, ${leg.path.length_m.toFixed(1)} m to drive` : '') + '.';
  return `${name} "${leg.text}": ${leg.reason || leg.path?.reason || leg.base_goal?.reason || 'not reachable'}.`;
};

/** POST /maps/{id}/plan from where the robot stands: the legs in words and the server's overlay picture. */
async function previewPlan() {
  const out = document.getElementById('job-preview');
  const map_id = document.getElementById('job-map').value;
  const pick = document.getElementById('job-pick').value.trim(), place = document.getElementById('job-place').value.trim();
  if (!map_id || !pick || !place) { out.replaceChildren(el('p', { class: 'error', text: 'Choose a map and say what to pick and where to place it.' })); return; }
  out.replaceChildren(el('p', { class: 'muted', text: 'Planning…' }));
  try {
    const start = await robotInMap(map_id);
    if (!start) { out.replaceChildren(el('p', { class: 'error', text: REASONS.not_aligned })); return; }
    const plan = await api(`/api/v1/maps/${map_id}/plan`, { method: 'POST', body: { pick, place, start } });
    previewed = { map_id, pick, place, path: [plan.pick, plan.place].flatMap((l) => l?.path?.waypoints || []) };
    const img = el('img', { class: 'plan-overlay', alt: 'The plan on the map: base goals, paths and targets' });
    imageUrl(plan.overlay).then((u) => { img.src = u; }).catch(() => img.remove());
    out.replaceChildren(el('div', { class: 'card', 'data-plan': plan.plan_id },
      el('p', { class: plan.ok ? 'ok' : 'error', text: plan.ok ? 'The plan works from where the robot stands.' : 'The plan does not work yet:' }),
      el('p', { text: legText('Pick', plan.pick) }), el('p', { text: legText('Place', plan.place) }), img));
  } catch (err) { out.replaceChildren(el('p', { class: 'error', text: describe(err) })); }
}

export function init(ctx) {
  document.getElementById('job-preview-button').addEventListener('click', previewPlan);
  document.getElementById('job-preview-button').hidden = !ctx.has?.('POST /api/v1/maps/{id}/plan');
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
    if (!body.map_id) { setResult(out, 'Choose a ready map first: build one on the Maps page.', 'error'); return; }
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
      setResult(out, isUnavailable(err) ? 'Jobs are not available on this server yet: ' + err.message : refusalText(err), 'error');
    }
  });
  // The list follows state changes (progress events come at up to 4/s and change no card much).
  ctx.events.on('jobs', (data) => {
    if (data.state !== undefined && !document.getElementById('sec-jobs').hidden) refreshList();
  });
}

function applyAvailability(ctx) {
  const note = document.getElementById('jobs-unavailable');
  const ok = ctx.has(SUBMIT) && ctx.has('GET /api/v1/maps');
  note.hidden = ok;
  note.textContent = ok ? '' : (ctx.has('GET /api/v1/maps') ? '' : unavailableNote('Maps (which jobs need)', 'GET /api/v1/maps') + ' ') +
    'Starting a job may answer "not implemented" until the jobs release.';
}

export function onConnected(ctx) {
  applyAvailability(ctx);
  document.getElementById('job-preview-button').hidden = !ctx.has('POST /api/v1/maps/{id}/plan');
}
export async function show(ctx, hash = '') {
  if (!ctx.connected) return;
  applyAvailability(ctx);
  // #/jobs?pick=..&place=..&map=.. fills the form (scripts/demo prints such a link: one click to start).
  const params = new URLSearchParams(hash.split('?')[1] || '');
  if (params.get('pick')) document.getElementById('job-pick').value = params.get('pick');
  if (params.get('place')) document.getElementById('job-place').value = params.get('place');
  const select = document.getElementById('job-map');
  await fillMapSelect(ctx, select);
  if (params.get('map') && [...select.options].some((o) => o.value === params.get('map'))) select.value = params.get('map');
  const c = ctx.confirmed;
  document.getElementById('job-confirmed').textContent = c
    ? `Confirmed on Find: "${c.text}" (score ${Number(c.candidate.score).toFixed(2)}); it is pinned when Pick says the same.` : '';
  if (c) document.getElementById('job-pick').value ||= c.text;
  refreshList();
}
