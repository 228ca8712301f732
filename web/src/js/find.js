// Find: a query box over a map (POST /api/v1/maps/{id}/query), candidate thumbnails with scores
// and map markers, confirm one ("not this one" goes to the next), ambiguous / not-found in words.
import { api, describe, el, imageUrl, setResult } from './api.js';
import { listMaps, unavailableNote } from './maps.js';

const QUERY = 'POST /api/v1/maps/{id}/query';
let ctxRef;

function centerOf(c) {
  const p = c.center || c.position || c.centre;
  if (!p) return null;
  return Array.isArray(p) ? { x: p[0], y: p[1], z: p[2] } : p;
}

function explain(answer, text) {
  const status = answer.status || answer.result || (answer.candidates?.length ? 'found' : 'not_found');
  if (status === 'not_found') {
    return `Nothing in this map looks like "${text}"` +
      (answer.best_similarity !== undefined ? ` (best similarity ${Number(answer.best_similarity).toFixed(2)} is under the threshold ${Number(answer.threshold ?? 0).toFixed(2)}).` : '.') +
      ' Try other words, or scan the room where it is.';
  }
  if (status === 'ambiguous') {
    return `Several different objects match "${text}" about equally well: pick the one you mean below.`;
  }
  const rel = answer.relation;
  return rel ? `Found "${rel.target || text}" ${rel.kind || ''} "${rel.anchor || ''}": confirm the right one.`
    : `Found ${answer.candidates.length} candidate(s) for "${text}": confirm the right one.`;
}

async function runQuery(mapId, text) {
  const out = document.getElementById('find-result');
  const box = document.getElementById('find-answer');
  box.replaceChildren();
  setResult(out, 'Searching…');
  let answer;
  try {
    answer = await api(`/api/v1/maps/${mapId}/query`, { method: 'POST', body: { text, k: 5 } });
  } catch (err) { setResult(out, describe(err), 'error'); return; }
  const candidates = answer.candidates || [];
  setResult(out, explain(answer, text), candidates.length ? 'ok' : 'error');
  ctxRef.markers = candidates.map((c, i) => ({ ...centerOf(c), label: `#${i + 1}` })).filter((m) => m.x !== undefined);
  let index = 0;
  const showCandidate = () => {
    if (index >= candidates.length) {
      box.replaceChildren(el('p', { class: 'error', text: 'No candidate left. Try other words.' }));
      return;
    }
    const c = candidates[index];
    // The server names each candidate's crop (`thumbnail`, null when no frame saw it well).
    const url = c.thumbnail || c.thumbnail_url;
    const img = url ? el('img', { alt: `Candidate ${index + 1}` }) : el('p', { class: 'muted thumb-missing', text: 'no picture' });
    if (url) imageUrl(url).then((u) => { img.src = u; }).catch(() => img.replaceWith(el('p', { class: 'muted', text: 'picture expired' })));
    const p = centerOf(c);
    box.replaceChildren(el('div', { class: 'card candidate', 'data-candidate': String(index) }, img,
      el('div', {},
        el('h3', { text: `Candidate ${index + 1} of ${candidates.length}` }),
        el('p', { text: `score ${Number(c.score).toFixed(2)}` + (p ? ` · at (${p.x.toFixed(2)}, ${p.y.toFixed(2)}) m` : '') }),
        el('div', { class: 'row' },
          el('button', { type: 'button', text: 'This one', onclick: () => {
            ctxRef.confirmed = { map_id: mapId, text, candidate: c };
            setResult(out, `Confirmed candidate ${index + 1} for "${text}". Use it on the Jobs page.`, 'ok');
            ctxRef.toast('Confirmed: the Jobs form will pin this object.');
          } }),
          el('button', { type: 'button', class: 'secondary', text: 'Not this one', onclick: () => { index++; showCandidate(); } })))));
  };
  showCandidate();
}

export function init(ctx) {
  ctxRef = ctx;
  document.getElementById('find-form').addEventListener('submit', (e) => {
    e.preventDefault();
    const mapId = document.getElementById('find-map').value;
    const text = document.getElementById('find-text').value.trim();
    const out = document.getElementById('find-result');
    if (!ctx.has(QUERY)) { setResult(out, unavailableNote('Finding objects', QUERY), 'error'); return; }
    if (!mapId) { setResult(out, 'Choose a ready map first.', 'error'); return; }
    if (!text) { setResult(out, 'Say what to find, e.g. "the blue mug".', 'error'); return; }
    runQuery(mapId, text);
  });
}

export async function fillMapSelect(ctx, select) {
  try {
    const maps = (await listMaps(ctx)).filter((m) => m.state === 'ready');
    select.replaceChildren(...maps.map((m) => el('option', { value: m.id, text: m.name || m.id })));
    if (!maps.length) select.append(el('option', { value: '', text: ctx.has('GET /api/v1/maps') ? 'no ready map yet' : 'no maps on this server yet' }));
  } catch (err) { select.replaceChildren(el('option', { value: '', text: describe(err) })); }
}

function applyAvailability(ctx) {
  const note = document.getElementById('find-unavailable');
  note.hidden = ctx.has(QUERY);
  note.textContent = ctx.has(QUERY) ? '' : unavailableNote('Finding objects', QUERY);
}

export function onConnected(ctx) { applyAvailability(ctx); }
export function show(ctx) {
  if (!ctx.connected) return;
  applyAvailability(ctx);
  fillMapSelect(ctx, document.getElementById('find-map'));
}
