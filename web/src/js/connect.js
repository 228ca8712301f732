// Connect: the token, entered once and kept in localStorage; clear words when it is wrong or missing.
import { api, describe, el, getToken, setResult, setToken, ApiError } from './api.js';

let resultNode;

export function showProblem(err, hadToken) {
  if (err instanceof ApiError && err.status === 401) {
    setResult(resultNode, hadToken
      ? 'Wrong token: the server refused it. Check the token in the server\'s config (auth.tokens) and try again.'
      : 'This server needs a token: enter one of the tokens from its config (auth.tokens).', 'error');
  } else {
    setResult(resultNode, describe(err), 'error');
  }
}

async function serverFacts() {
  const dl = document.getElementById('server-facts');
  dl.replaceChildren();
  try {
    const r = await api('/readyz');
    const add = (k, v) => dl.append(el('dt', { text: k }), el('dd', { text: String(v) }));
    add('status', r.status);
    if (r.store_schema !== undefined) add('store schema', 'v' + r.store_schema);
    if (r.engine_threads !== undefined) add('engine threads', r.engine_threads);
    add('address', location.host);
  } catch (err) {
    dl.append(el('dd', { class: 'error', text: describe(err) }));
  }
}

export function init(ctx) {
  resultNode = document.getElementById('connect-result');
  const input = document.getElementById('token');
  input.value = getToken();
  document.getElementById('connect-form').addEventListener('submit', async (e) => {
    e.preventDefault();
    const token = input.value.trim();
    setToken(token);
    setResult(resultNode, 'Checking…');
    try {
      await ctx.probe();
      setResult(resultNode, token ? 'Connected: the server accepted the token.' : 'Connected: this server needs no token.', 'ok');
    } catch (err) {
      showProblem(err, !!token);
    }
  });
  document.getElementById('token-forget').addEventListener('click', () => {
    setToken('');
    input.value = '';
    setResult(resultNode, 'Token forgotten from this browser.');
  });
}

export function show() { serverFacts(); }
