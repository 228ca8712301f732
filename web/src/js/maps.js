// Maps: build one from a scan (POST /api/v1/maps) with live progress and cancel, the 2-D
// occupancy map with pan/zoom, a 3-D view of /points, and the robot's alignment by two clicks.
// Every endpoint is checked against the server's route index first: what the server does not
// have yet is said in words, never faked.
import { api, describe, el, fmtDuration, fmtTime, imageUrl, isUnavailable, setResult } from './api.js';
import { MapView } from './mapview.js';

let ctxRef;
let current = null;      // the map shown
let view = null;         // MapView
let unsubscribe = null;  // maps/<id> listener
let points = null;       // PointsView

const ROUTES = {
  list: 'GET /api/v1/maps',
  build: 'POST /api/v1/maps',
  one: 'GET /api/v1/maps/{id}',
  cancel: 'POST /api/v1/maps/{id}/cancel',
  remove: 'DELETE /api/v1/maps/{id}',
  png: 'GET /api/v1/maps/{id}/occupancy.png',
  grid: 'GET /api/v1/maps/{id}/grid',
  points: 'GET /api/v1/maps/{id}/points',
  align: 'POST /api/v1/robot/alignment',
};

export function unavailableNote(what, route) {
  return `${what} is not available on this server yet (it has no ${route}). It arrives with a later release of okrobot.`;
}

/** Progress of a map as words: phase, frames, percent, ETA (whatever the server reports). */
export function progressText(m) {
  // GET /maps/{id} puts the build's progress under `build`; maps/<id> events carry it at the top.
  const p = m.build || (typeof m.progress === 'object' && m.progress !== null ? m.progress : m);
  const fraction = typeof p.progress === 'number' ? p.progress : typeof m.progress === 'number' ? m.progress : p.fraction;
  const parts = [];
  if (p.phase) parts.push(p.phase);
  if (p.frames_done !== undefined) parts.push(`${p.frames_done}${p.frames_total ? ' of ' + p.frames_total : ''} frames`);
  if (typeof fraction === 'number') parts.push(`${Math.round(fraction * 100)}%`);
  if (p.eta_s !== undefined && p.eta_s !== null) parts.push('ETA ' + fmtDuration(p.eta_s));
  return { text: parts.join(' · '), fraction: typeof fraction === 'number' ? fraction : null };
}

async function fillScanSelect() {
  const select = document.getElementById('map-scan');
  try {
    const { scans } = await api('/api/v1/scans');
    const ready = scans.filter((s) => s.state === 'ready');
    select.replaceChildren(...ready.map((s) => el('option', { value: s.id, text: `${s.name} (${s.frames} frames)` })));
    if (!ready.length) select.append(el('option', { value: '', text: 'no ready scan: upload one first' }));
  } catch (err) {
    select.replaceChildren(el('option', { value: '', text: describe(err) }));
  }
}

/** Maps for the Find and Jobs forms too. Returns [] when the server has no maps yet. */
export async function listMaps(ctx) {
  if (!ctx.has(ROUTES.list)) return [];
  const r = await api('/api/v1/maps');
  return r.maps || [];
}

async function refreshList() {
  const list = document.getElementById('map-list');
  try {
    const maps = await listMaps(ctxRef);
    list.replaceChildren(...maps.map((m) => {
      const pr = progressText(m);
      return el('li', { class: 'card', 'data-map': m.id },
        el('h3', { text: m.name || m.id }),
        el('p', {}, el('span', { class: 'state ' + m.state, text: m.state }), ' ', m.state === 'building' ? pr.text : '',
          m.error ? el('span', { class: 'error', text: ' ' + m.error }) : ''),
        el('p', { class: 'muted', text: `scan ${m.scan_id || '?'} · ${fmtTime(m.created)}` }),
        el('div', { class: 'row' }, el('button', { type: 'button', class: 'secondary', text: 'Open',
          'aria-label': 'Open map ' + (m.name || m.id), onclick: () => openMap(m.id) })));
    }));
    if (!maps.length) list.replaceChildren(el('li', { class: 'muted', text: 'No maps yet: build one from a scan.' }));
  } catch (err) {
    list.replaceChildren(el('li', { class: 'error', text: describe(err) }));
  }
}

function renderProgress(m) {
  const box = document.getElementById('map-progress');
  const pr = progressText(m);
  const children = [el('p', {}, el('span', { class: 'state ' + m.state, text: m.state }), ' ', m.state === 'building' ? pr.text : '')];
  if (m.state === 'building') {
    children.push(el('progress', { max: 1, value: pr.fraction ?? 0, 'aria-label': 'Map build progress' }));
    if (ctxRef.has(ROUTES.cancel)) {
      children.push(el('button', { type: 'button', class: 'danger', text: 'Cancel build', onclick: async () => {
        try { await api(`/api/v1/maps/${m.id}/cancel`, { method: 'POST' }); } catch (err) { ctxRef.toast(describe(err)); }
      } }));
    }
  }
  if (m.error) children.push(el('p', { class: 'error', text: m.error }));
  box.replaceChildren(...children);
  const facts = document.getElementById('map-facts');
  const rows = [];
  if (m.backend?.name) rows.push(['backend', m.backend.name + (m.backend.semantic ? ' (semantic: jobs can use it)' : ' (geometry only)')]);
  // The build's summary: its plain numbers and words (frames used, voxels, timings...).
  for (const [key, value] of Object.entries(m.result || {})) {
    if (rows.length >= 10) break;
    if (typeof value === 'number') rows.push([key.replaceAll('_', ' '), Number.isInteger(value) ? String(value) : value.toFixed(3)]);
    else if (typeof value === 'string' && value.length < 60) rows.push([key.replaceAll('_', ' '), value]);
  }
  facts.replaceChildren(...rows.flatMap(([k, v]) => [el('dt', { text: k }), el('dd', { text: v })]));
}

async function openMap(id) {
  const detail = document.getElementById('map-detail');
  detail.hidden = false;
  unsubscribe?.();
  let m;
  try { m = await api('/api/v1/maps/' + id); }
  catch (err) { document.getElementById('map-progress').replaceChildren(el('p', { class: 'error', text: describe(err) })); return; }
  current = m;
  setResult(document.getElementById('map-align-result'), '');
  document.getElementById('map-title').textContent = 'Map ' + (m.name || m.id);
  renderProgress(m);
  unsubscribe = ctxRef.events.on('maps/' + id, (data) => {
    if (data.event === 'aligned') {
      if (data.alignment) {
        view.robot = data.alignment.pose;
        view.draw();
        setResult(document.getElementById('map-align-result'), alignmentText(data.alignment), 'ok');
      }
      return;
    }
    const d = data.map || data;
    // Progress events carry the build's fields; the end is told by `event` (ready, failed, ...).
    const end = ['ready', 'failed', 'canceled', 'invalid', 'deleted'].includes(d.event) ? d.event : null;
    current = { ...current, ...d, ...(end ? { state: end } : {}), ...(d.phase ? { build: d } : {}) };
    renderProgress(current);
    if (end) {
      refreshList();
      api('/api/v1/maps/' + id).then((fresh) => {
        if (current?.id !== id) return;
        current = fresh;
        renderProgress(fresh);
        if (fresh.state === 'ready') loadLayers(fresh);
      }).catch((err) => ctxRef.toast(describe(err)));
    }
  });
  if (m.state === 'ready') loadLayers(m);
}

async function loadLayers(m) {
  const help = document.getElementById('map-help');
  if (!ctxRef.has(ROUTES.png) && !ctxRef.has(ROUTES.grid)) {
    help.textContent = unavailableNote('The 2-D map', ROUTES.png);
  } else {
    try {
      const [png, grid] = await Promise.all([
        ctxRef.has(ROUTES.png) ? imageUrl(`/api/v1/maps/${m.id}/occupancy.png`) : null,
        ctxRef.has(ROUTES.grid) ? api(`/api/v1/maps/${m.id}/grid`) : null]);
      view.robot = null;
      await view.setMap({ pngUrl: png, grid });
      view.markers = ctxRef.markers || [];
      showAlignment(m.id);
    } catch (err) { help.textContent = describe(err); }
  }
  const out = document.getElementById('points-result');
  if (!ctxRef.has(ROUTES.points)) { out.textContent = unavailableNote('The 3-D view', ROUTES.points); return; }
  try {
    const response = await api(`/api/v1/maps/${m.id}/points`, { as: 'response' });
    const buffer = await response.arrayBuffer();
    const probe = document.createElement('canvas');
    if (!probe.getContext('webgl2') && !probe.getContext('webgl')) {
      out.textContent = `The 3-D view needs WebGL, which this browser has switched off (${(buffer.byteLength / 1e6).toFixed(1)} MB of points received).`;
      return;
    }
    const { PointsView } = await import('./points3d.js');
    points?.dispose();
    points = new PointsView(document.getElementById('points-view'));
    const n = points.load(buffer);
    out.textContent = `${n.toLocaleString()} points. Drag to orbit, wheel to zoom, right-drag to pan.`;
  } catch (err) { out.textContent = describe(err); }
}

const deg = (rad) => Math.round(rad * 180 / Math.PI);

/** Words for a stored alignment (GET /api/v1/robot's `alignment`, or the POST answer). */
export function alignmentText(a) {
  const p = a.pose;
  return `Aligned: the robot stood at (${p.x.toFixed(2)}, ${p.y.toFixed(2)}) m facing ${deg(p.yaw)}° ` +
    `(${a.method === 'pose' ? 'a pose' : 'two clicks'}, ${fmtTime(a.created)}). Jobs on this map can start.`;
}

/** Draw the stored alignment of map `id` (if the latest one is for it) and say so. */
async function showAlignment(id) {
  if (!ctxRef.has('GET /api/v1/robot')) return;
  try {
    const robot = await api('/api/v1/robot');
    const a = robot.alignment;
    if (current?.id !== id) return;
    const out = document.getElementById('map-align-result');
    if (a && a.map_id === id) {
      view.robot = a.pose;
      view.draw();
      setResult(out, alignmentText(a), 'ok');
    } else if (!out.textContent) {
      setResult(out, 'Not aligned yet: jobs need to know where the robot stands. Press "Set alignment".');
    }
  } catch { /* the robot panel reports link problems */ }
}

async function align(a, b) {
  const out = document.getElementById('map-align-result');
  if (!ctxRef.has(ROUTES.align)) { setResult(out, unavailableNote('Alignment', ROUTES.align), 'error'); return; }
  const body = { map_id: current?.id, stand: { x: a.x, y: a.y }, face: { x: b.x, y: b.y } };
  setResult(out, `Sending: robot at (${a.x.toFixed(2)}, ${a.y.toFixed(2)}) facing (${b.x.toFixed(2)}, ${b.y.toFixed(2)})…`);
  try {
    const stored = await api('/api/v1/robot/alignment', { method: 'POST', body });
    view.picks = [];
    view.robot = stored.pose;
    view.draw();
    setResult(out, alignmentText(stored), 'ok');
  } catch (err) {
    view.picks = [];
    view.draw();
    setResult(out, isUnavailable(err) ? 'Alignment is not available on this server yet: ' + err.message : describe(err), 'error');
  }
}

export function init(ctx) {
  ctxRef = ctx;
  view = new MapView(document.getElementById('map-canvas'));
  ctx.mapView = view;  // for the console and the browser tests (map <-> page coordinates)
  document.getElementById('map-zoom-in').addEventListener('click', () => view.zoom(1.25));
  document.getElementById('map-zoom-out').addEventListener('click', () => view.zoom(0.8));
  document.getElementById('map-fit').addEventListener('click', () => view.fit());
  const alignButton = document.getElementById('map-align');
  alignButton.addEventListener('click', () => {
    const out = document.getElementById('map-align-result');
    if (!view.hasFrame()) {
      // Without the grid the picture has no map coordinates; still say what the server lacks.
      if (!ctx.has(ROUTES.align)) setResult(out, unavailableNote('Alignment', ROUTES.align), 'error');
      else setResult(out, 'Open a ready map first.', 'error');
      return;
    }
    setResult(out, 'Click where the robot stands.');
    view.pickTwo((a) => setResult(out, `Robot at (${a.x.toFixed(2)}, ${a.y.toFixed(2)}): now click a point it faces.`))
      .then(([a, b]) => align(a, b));
  });
  document.getElementById('map-build').addEventListener('submit', async (e) => {
    e.preventDefault();
    const out = document.getElementById('map-build-result');
    const scan_id = document.getElementById('map-scan').value;
    if (!ctx.has(ROUTES.build)) { setResult(out, unavailableNote('Building maps', ROUTES.build), 'error'); return; }
    if (!scan_id) { setResult(out, 'Choose a ready scan first.', 'error'); return; }
    try {
      const m = await api('/api/v1/maps', { method: 'POST', body: { scan_id } });
      setResult(out, 'Building map ' + m.id + '…', 'ok');
      refreshList();
      openMap(m.id);
    } catch (err) { setResult(out, describe(err), 'error'); }
  });
  ctx.events.on('maps', () => { if (!document.getElementById('sec-maps').hidden) refreshList(); });
}

function applyAvailability(ctx) {
  const note = document.getElementById('maps-unavailable');
  const missing = !ctx.has(ROUTES.list);
  note.hidden = !missing;
  note.textContent = missing ? unavailableNote('Maps', ROUTES.list) : '';
  document.getElementById('map-build').hidden = missing;
  document.getElementById('map-list').hidden = missing;
}

export function onConnected(ctx) { applyAvailability(ctx); }
export function show(ctx) {
  if (!ctx.connected) return;
  applyAvailability(ctx);
  if (!ctx.has(ROUTES.list)) return;
  fillScanSelect();
  refreshList();
  view.resize();
}
