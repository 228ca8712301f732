// The WebSocket side (api/events.md): opens /api/v1/events with a single-use ticket offered as a
// subprotocol (never a token in the URL), reconnects with backoff, and resumes every topic from
// the last seq it saw (`since`), so a dropped connection loses no event.
import { api, getToken, isUnavailable } from './api.js';

export class EventStream {
  constructor() {
    this.handlers = new Map();   // topic -> Set(fn(data, message))
    this.lastSeq = {};           // topic -> last seq delivered
    this.ws = null;
    this.delay_ms = 500;
    this.closedByUs = false;
    this.onstate = () => {};
    this.state = 'offline';
    this.timer = null;
    this.has = null;  // route check (set by the app once it read GET /api/v1)
  }

  /** Call `fn(data, message)` for every event on `topic`; returns an unsubscribe function. */
  on(topic, fn) {
    if (!this.handlers.has(topic)) {
      this.handlers.set(topic, new Set());
      this.send({ op: 'subscribe', topics: [topic] });
    }
    this.handlers.get(topic).add(fn);
    return () => {
      const set = this.handlers.get(topic);
      if (!set) return;
      set.delete(fn);
      if (set.size === 0) {
        this.handlers.delete(topic);
        this.send({ op: 'unsubscribe', topics: [topic] });
      }
    };
  }

  setState(state, detail = '') {
    this.state = state;
    this.onstate(state, detail);
  }

  send(message) {
    if (this.ws && this.ws.readyState === WebSocket.OPEN) this.ws.send(JSON.stringify(message));
  }

  async subprotocols() {
    // A server without tickets (older than this page): the token as a subprotocol, or nothing.
    if (this.has && !this.has('POST /api/v1/events/ticket')) return getToken() ? ['okrobot.v1', 'bearer.' + getToken()] : [];
    try {
      const t = await api('/api/v1/events/ticket', { method: 'POST' });
      return t.subprotocols;
    } catch (err) {
      // An older server without tickets: offer the token as a subprotocol instead.
      if (isUnavailable(err) && getToken()) return ['okrobot.v1', 'bearer.' + getToken()];
      if (isUnavailable(err)) return ['okrobot.v1'];
      throw err;
    }
  }

  /** (Re)connect now. */
  async connect() {
    this.closedByUs = false;
    clearTimeout(this.timer);
    if (this.ws) { this.closedByUs = true; this.ws.close(); this.closedByUs = false; this.ws = null; }
    this.setState('connecting');
    let protocols;
    try {
      protocols = await this.subprotocols();
    } catch (err) {
      this.setState(err.status === 401 ? 'unauthorized' : 'offline', err.message);
      if (err.status !== 401) this.retry();
      return;
    }
    const url = (location.protocol === 'https:' ? 'wss://' : 'ws://') + location.host + '/api/v1/events';
    const ws = new WebSocket(url, protocols);
    this.ws = ws;
    ws.onopen = () => {
      this.delay_ms = 500;
      this.setState('live');
      const topics = [...this.handlers.keys()];
      if (topics.length) {
        const since = {};
        for (const t of topics) if (this.lastSeq[t] !== undefined) since[t] = this.lastSeq[t];
        this.send({ op: 'subscribe', topics, since });
      }
    };
    ws.onmessage = (e) => {
      let m;
      try { m = JSON.parse(e.data); } catch { return; }
      if (m.op === 'subscribed') {
        for (const [t, s] of Object.entries(m.seq || {})) if (this.lastSeq[t] === undefined) this.lastSeq[t] = s;
      } else if (m.op === 'event') {
        if (this.lastSeq[m.topic] !== undefined && m.seq <= this.lastSeq[m.topic]) return;  // duplicate
        this.lastSeq[m.topic] = m.seq;
        for (const [topic, set] of this.handlers) {
          const match = topic === m.topic || (topic.endsWith('/*') && m.topic.startsWith(topic.slice(0, -1)));
          if (match) for (const fn of set) { try { fn(m.data, m); } catch (err) { console.warn(err); } }
        }
      }
    };
    ws.onclose = () => {
      if (this.ws !== ws) return;
      this.ws = null;
      if (this.closedByUs) return;
      this.setState('reconnecting');
      this.retry();
    };
    ws.onerror = () => {};  // onclose follows and reconnects
  }

  retry() {
    clearTimeout(this.timer);
    this.timer = setTimeout(() => this.connect(), this.delay_ms);
    this.delay_ms = Math.min(this.delay_ms * 2, 10000);
  }

  /** Drop the connection as if the network went away (tests, "reconnect" button). */
  drop() { if (this.ws) this.ws.close(); }
}
