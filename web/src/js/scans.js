// Scans: resumable tus uploads (progress, MB/s, ETA, pause/resume, survives a reload: choose the
// same file again and it continues where the server stopped), the library with thumbnails, and
// a frame strip with an RGB/depth scrubber.
import { api, authHeaders, describe, el, fmtBytes, fmtDuration, fmtTime, forgetImages, imageUrl } from './api.js';

const ENDPOINT = '/api/v1/uploads';
const active = new Map();  // fingerprint-ish key -> {upload, row}
let ctxRef;
let listTimer = null;
let detailId = null;

function chunkBytes() {
  // Tests shrink this (localStorage okrobot.chunkBytes) to make an upload span many PATCHes.
  const v = Number(localStorage.getItem('okrobot.chunkBytes'));
  return v > 0 ? v : 16 * 1024 * 1024;
}

/** Unfinished uploads tus-js-client remembered in localStorage (they survive a reload). */
function rememberedUploads() {
  const out = [];
  for (let i = 0; i < localStorage.length; i++) {
    const key = localStorage.key(i);
    if (!key.startsWith('tus::')) continue;
    try {
      const v = JSON.parse(localStorage.getItem(key));
      if (v?.uploadUrl) out.push({ key, ...v });
    } catch { /* not ours */ }
  }
  return out;
}

function rateTracker() {
  const samples = [];
  return (bytes) => {
    const now = performance.now();
    samples.push([now, bytes]);
    while (samples.length > 2 && now - samples[0][0] > 4000) samples.shift();
    const [t0, b0] = samples[0];
    return now - t0 > 200 ? ((bytes - b0) / (now - t0)) * 1000 : NaN;
  };
}

function uploadRow(name) {
  const bar = el('progress', { max: 100, value: 0, 'aria-label': 'Upload of ' + name });
  const text = el('p', { class: 'muted upload-text', text: 'starting…' });
  const pause = el('button', { type: 'button', class: 'secondary', text: 'Pause' });
  const cancel = el('button', { type: 'button', class: 'secondary', text: 'Cancel' });
  const result = el('p', { class: 'result', role: 'alert' });
  const row = el('div', { class: 'card upload', 'data-upload': name },
    el('strong', { text: name }), bar, text, el('div', { class: 'row' }, pause, cancel), result);
  document.getElementById('uploads').append(row);
  return { row, bar, text, pause, cancel, result };
}

export function startUpload(file) {
  if (!window.tus) throw new Error('tus-js-client did not load');
  const ui = uploadRow(file.name);
  const rate = rateTracker();
  let paused = false;
  const upload = new window.tus.Upload(file, {
    endpoint: ENDPOINT,
    headers: authHeaders(),
    chunkSize: chunkBytes(),
    retryDelays: [0, 1000, 3000, 5000, 10000],
    metadata: { filename: file.name, filetype: file.type || 'application/octet-stream' },
    storeFingerprintForResuming: true,
    removeFingerprintOnSuccess: true,
    onProgress(sent, total) {
      const pct = total ? (sent / total) * 100 : 0;
      ui.bar.value = pct;
      const bps = rate(sent);
      const eta = bps > 0 ? (total - sent) / bps : NaN;
      ui.text.textContent = `${fmtBytes(sent)} of ${fmtBytes(total)} (${pct.toFixed(0)}%)` +
        (Number.isFinite(bps) ? ` · ${(bps / 1e6).toFixed(1)} MB/s · ETA ${fmtDuration(eta)}` : '');
      ui.row.dataset.offset = String(sent);
    },
    async onSuccess() {
      ui.bar.value = 100;
      ui.pause.hidden = ui.cancel.hidden = true;
      let scanId = '';
      try { scanId = (await api(upload.url.replace(/^https?:\/\/[^/]+/, ''))).scan_id || ''; } catch { /* list shows it */ }
      ui.text.textContent = `Uploaded ${fmtBytes(file.size)}; the server is indexing it.`;
      ui.row.dataset.done = '1';
      if (scanId) ui.row.dataset.scanId = scanId;
      refreshList();
      setTimeout(() => ui.row.remove(), 8000);
    },
    onError(err) {
      const status = err.originalResponse?.getStatus?.();
      let detail = err.message;
      try { detail = JSON.parse(err.originalResponse.getBody()).detail || detail; } catch { /* keep message */ }
      ui.result.textContent = status === 401 ? 'The server refused the token: check it on the Connect page.'
        : 'Upload failed: ' + detail + ' — press Resume to try again.';
      ui.result.className = 'result error';
      paused = true;
      ui.pause.textContent = 'Resume';
    },
  });
  ui.pause.addEventListener('click', () => {
    if (paused) {
      paused = false;
      ui.pause.textContent = 'Pause';
      ui.result.textContent = '';
      upload.start();
    } else {
      paused = true;
      ui.pause.textContent = 'Resume';
      upload.abort();
      ui.text.textContent += ' · paused';
    }
  });
  ui.cancel.addEventListener('click', async () => {
    await upload.abort(true).catch(() => {});  // true: DELETE on the server and forget it
    ui.row.remove();
    renderRemembered();
  });
  upload.findPreviousUploads().then((previous) => {
    if (previous.length) {
      upload.resumeFromPreviousUpload(previous[0]);
      ui.text.textContent = 'resuming where the server stopped…';
      ui.row.dataset.resumed = '1';
    }
    upload.start();
    renderRemembered();
  });
  active.set(file.name + ':' + file.size, { upload, ui });
  return upload;
}

/** After a reload: say which uploads are unfinished and how to continue them. */
let rememberedGeneration = 0;
async function renderRemembered() {
  const generation = ++rememberedGeneration;
  const box = document.getElementById('uploads');
  const rows = [];
  for (const r of rememberedUploads()) {
    const name = r.metadata?.filename || 'upload';
    if (active.has(name + ':' + r.size)) continue;
    const path = r.uploadUrl.replace(/^https?:\/\/[^/]+/, '');
    let offset = null;
    try {
      const info = await api(path);
      offset = info.offset;
      if (info.complete) { localStorage.removeItem(r.key); continue; }
    } catch (err) {
      if (err.status === 404) { localStorage.removeItem(r.key); continue; }
    }
    const pick = el('label', { class: 'button', text: 'Choose ' + name + ' to resume' });
    const input = el('input', { type: 'file', class: 'visually-hidden', accept: '.r3d,.zip', 'aria-label': 'Choose ' + name + ' again to resume its upload' });
    pick.append(input);
    input.addEventListener('change', () => { if (input.files[0]) { startUpload(input.files[0]); row.remove(); } });
    const discard = el('button', { type: 'button', class: 'secondary', text: 'Discard',
      onclick: async () => {
        try { await api(path, { method: 'DELETE', headers: { 'Tus-Resumable': '1.0.0' } }); } catch { /* gone */ }
        localStorage.removeItem(r.key);
        row.remove();
      } });
    const row = el('div', { class: 'card remembered', 'data-remembered': name },
      el('strong', { text: 'Unfinished upload: ' + name }),
      el('p', { class: 'muted', text: offset !== null
        ? `${fmtBytes(offset)} of ${fmtBytes(r.size)} are on the server. Choose the same file to continue.`
        : `Choose the same file to continue (${fmtBytes(r.size)}).` }),
      el('div', { class: 'row' }, pick, discard));
    rows.push(row);
  }
  if (generation !== rememberedGeneration) return;  // a newer call is drawing
  box.querySelectorAll('.remembered').forEach((n) => n.remove());
  box.prepend(...rows);
}

function scanCard(scan) {
  const img = el('div', { class: 'thumb-placeholder', 'aria-hidden': 'true' });
  if (scan.state === 'ready') {
    imageUrl(`/api/v1/scans/${scan.id}/thumbnail.jpg`).then((url) => {
      img.replaceWith(el('img', { class: 'thumb', src: url, alt: 'Thumbnail of ' + scan.name }));
    }).catch(() => {});
  }
  const facts = [];
  if (scan.frames) facts.push(`${scan.frames} frames`);
  if (scan.duration_s) facts.push(fmtDuration(scan.duration_s));
  if (scan.size_bytes) facts.push(fmtBytes(scan.size_bytes));
  if (scan.format) facts.push(scan.format);
  const open = el('button', { type: 'button', class: 'secondary', text: 'Frames',
    'aria-label': 'Show frames of ' + scan.name, disabled: scan.state !== 'ready', onclick: () => showDetail(scan) });
  return el('li', { class: 'card scan', 'data-scan': scan.id, 'data-state': scan.state },
    img,
    el('div', {},
      el('h3', { text: scan.name || scan.id }),
      el('p', {}, el('span', { class: 'state ' + scan.state, text: scan.state }), ' ', facts.join(' · ')),
      scan.state === 'invalid' ? el('p', { class: 'error', text: 'Invalid: ' + (scan.error || 'unknown reason') }) : null,
      el('p', { class: 'muted', text: fmtTime(scan.created) }),
      el('div', { class: 'row' }, open)));
}

export async function refreshList() {
  const list = document.getElementById('scan-list');
  try {
    const { scans } = await api('/api/v1/scans');
    list.replaceChildren(...scans.map(scanCard));
    document.getElementById('scans-empty').hidden = scans.length > 0;
    return scans;
  } catch (err) {
    list.replaceChildren(el('li', { class: 'error', text: describe(err) }));
    return [];
  }
}

function scheduleRefresh() {
  clearTimeout(listTimer);
  listTimer = setTimeout(refreshList, 250);
}

async function showDetail(scan) {
  detailId = scan.id;
  const box = document.getElementById('scan-detail');
  box.hidden = false;
  const n = scan.frames || 0;
  const strip = el('div', { class: 'strip', role: 'list', 'aria-label': 'Frames of ' + scan.name });
  const slider = el('input', { type: 'range', min: 0, max: Math.max(0, n - 1), value: 0, id: 'frame-slider' });
  const label = el('label', { for: 'frame-slider', text: 'Frame 0' });
  const rgb = el('img', { alt: 'RGB frame' });
  const depth = el('img', { alt: 'Depth frame (turbo colours, black = no reading)' });
  const del = el('button', { type: 'button', class: 'danger', text: 'Delete scan', onclick: async () => {
    if (!confirm('Delete ' + scan.name + '?')) return;
    try { await api('/api/v1/scans/' + scan.id, { method: 'DELETE' }); box.hidden = true; refreshList(); }
    catch (err) { ctxRef.toast(describe(err)); }
  } });
  const close = el('button', { type: 'button', class: 'secondary', text: 'Close', onclick: () => { box.hidden = true; detailId = null; } });
  box.replaceChildren(el('h2', { text: scan.name }), strip, label, slider,
    el('div', { class: 'frame-view' }, rgb, depth), el('div', { class: 'row' }, close, del));
  let shown = -1;
  const showFrame = async (i) => {
    if (i === shown) return;
    shown = i;
    label.textContent = `Frame ${i} of ${n}`;
    try {
      const [a, b] = await Promise.all([imageUrl(`/api/v1/scans/${scan.id}/frames/${i}.jpg`),
        imageUrl(`/api/v1/scans/${scan.id}/frames/${i}/depth.png`)]);
      if (shown === i) { rgb.src = a; depth.src = b; }
    } catch (err) { label.textContent = describe(err); }
  };
  slider.addEventListener('input', () => showFrame(Number(slider.value)));
  const count = Math.min(n, 12);
  for (let k = 0; k < count; k++) {
    const i = Math.round((k * (n - 1)) / Math.max(1, count - 1));
    const b = el('button', { type: 'button', class: 'secondary', 'aria-label': 'Frame ' + i, role: 'listitem',
      style: 'padding:0', onclick: () => { slider.value = i; showFrame(i); } });
    strip.append(b);
    imageUrl(`/api/v1/scans/${scan.id}/frames/${i}.jpg`).then((url) => b.append(el('img', { src: url, alt: '' }))).catch(() => {});
  }
  showFrame(0);
  box.scrollIntoView({ block: 'nearest' });
}

export function init(ctx) {
  ctxRef = ctx;
  const zone = document.getElementById('dropzone');
  const input = document.getElementById('scan-file');
  input.addEventListener('change', () => { for (const f of input.files) startUpload(f); input.value = ''; });
  zone.addEventListener('dragover', (e) => { e.preventDefault(); zone.classList.add('over'); });
  zone.addEventListener('dragleave', () => zone.classList.remove('over'));
  zone.addEventListener('drop', (e) => {
    e.preventDefault();
    zone.classList.remove('over');
    for (const f of e.dataTransfer.files) startUpload(f);
  });
  ctx.events.on('scans', (data) => {
    if (['indexing', 'ready', 'invalid', 'deleted', 'upload_complete'].includes(data.event)) {
      if (data.event === 'deleted') forgetImages('/api/v1/scans/' + data.scan_id);
      if (data.event === 'deleted' && data.scan_id === detailId) document.getElementById('scan-detail').hidden = true;
      scheduleRefresh();
    }
  });
}

export function onConnected() { refreshList(); renderRemembered(); }
export function show() { if (ctxRef?.connected) { refreshList(); renderRemembered(); } }
