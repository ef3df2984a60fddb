// The REST client: the API key (sessionStorage, this tab only), errors in the SPEC
// shape, the caller's role (GET /v1/auth/whoami), and the SSE change feed read with
// fetch() (EventSource cannot send an Authorization header). The page is served by
// the binary it talks to, so every route it calls is there: no feature probing.

const KEY_STORAGE = 'landmark-registry.api-key';

export function apiKey() {
  try {
    return sessionStorage.getItem(KEY_STORAGE) || '';
  } catch {
    return '';
  }
}

export function setApiKey(key) {
  try {
    if (key) sessionStorage.setItem(KEY_STORAGE, key);
    else sessionStorage.removeItem(KEY_STORAGE);
  } catch {
    /* storage disabled: the key lives as long as the page */
  }
  memoryKey = key || '';
}
let memoryKey = '';

function currentKey() {
  return apiKey() || memoryKey;
}

// The public part of a key (`lmk_<id>_<secret>`).
export function keyIdOf(key) {
  const m = /^lmk_([0-9a-f]+)_/.exec(key || '');
  return m ? m[1] : null;
}

let authListener = null;
// Called with the ApiError of any 401, so the app can ask for a key.
export function onAuthRequired(fn) {
  authListener = fn;
}

export class ApiError extends Error {
  constructor({ status, code, message, field, method, path }) {
    super(message);
    this.name = 'ApiError';
    Object.assign(this, { status, code, field, method, path });
  }

  describe() {
    const what = `${this.method} ${this.path.split('?')[0]}`;
    if (this.status === 0) return `${what}: ${this.message}`;
    const code = this.code ? ` ${this.code}` : '';
    const field = this.field && !this.message.startsWith(`${this.field}:`) ? ` (field: ${this.field})` : '';
    return `${what} answered ${this.status}${code}: ${this.message}${field}`;
  }
}

function headers(extra = {}) {
  const out = { ...extra };
  const key = currentKey();
  if (key) out.authorization = `Bearer ${key}`;
  return out;
}

async function errorFrom(res, method, path) {
  const text = await res.text().catch(() => '');
  let code = '';
  let message = '';
  let field;
  if (text) {
    try {
      const j = JSON.parse(text);
      if (j && j.error) {
        code = j.error.code || '';
        message = j.error.message || '';
        field = j.error.details && j.error.details.field;
      } else message = text.slice(0, 300);
    } catch {
      message = text.slice(0, 300);
    }
  }
  if (!message) message = res.statusText || (res.status === 404 ? 'not found' : 'no error details');
  return new ApiError({ status: res.status, code, message, field, method, path });
}

export async function request(method, path, { json, form, signal, accept } = {}) {
  const h = headers(accept ? { accept } : {});
  let body;
  if (json !== undefined) {
    h['content-type'] = 'application/json';
    body = JSON.stringify(json);
  } else if (form) body = form;
  let res;
  try {
    res = await fetch(path, { method, headers: h, body, signal, cache: 'no-store' });
  } catch (e) {
    if (e.name === 'AbortError') throw e;
    throw new ApiError({ status: 0, code: 'network', message: `the server did not answer (${e.message})`, method, path });
  }
  if (res.ok) return res;
  const err = await errorFrom(res, method, path);
  if (res.status === 401 && authListener) authListener(err);
  throw err;
}

export async function getJSON(path, opts) {
  return (await request('GET', path, opts)).json();
}

export async function postJSON(path, json, opts = {}) {
  const res = await request('POST', path, { ...opts, json });
  return res.status === 204 ? null : res.json();
}

export async function postForm(path, form, opts = {}) {
  const res = await request('POST', path, { ...opts, form });
  return res.json();
}

export async function del(path, opts) {
  const res = await request('DELETE', path, opts);
  return res.status === 204 ? null : res.json();
}

// An SVG (or any body) fetched with the key, as an object URL for <img>; the
// scope revokes it when the page goes.
export async function objectURL(path, scope) {
  const res = await request('GET', path, { signal: scope && scope.signal });
  const url = URL.createObjectURL(await res.blob());
  if (scope) scope.urls.push(url);
  return url;
}

export const enc = encodeURIComponent;

// Every page of a cursor-paged listing.
export async function allPages(path, field, { signal, limit = 1000, max = 20000 } = {}) {
  const items = [];
  let cursor = null;
  do {
    const sep = path.includes('?') ? '&' : '?';
    const page = await getJSON(`${path}${sep}limit=${limit}${cursor ? `&cursor=${enc(cursor)}` : ''}`, { signal });
    items.push(...page[field]);
    cursor = page.next_cursor;
  } while (cursor && items.length < max);
  return items;
}

// ---- who am I --------------------------------------------------------------------

export const ROLE_ALLOWS = {
  viewer: 'read landmarks, query and compare, watch the feed',
  robot: 'read and query, and ingest frames (create and fuse) as its own robot',
  admin: 'read, query, ingest, and also delete, rebuild, curate (delete or move a view, merge landmarks), back up, export/import and manage API keys',
};

export const session = {
  role: null, // 'viewer' | 'robot' | 'admin'
  keyId: null,
  robotId: null,
  authRequired: null, // false: the server has no keys and serves loopback callers as admin
};

// The caller's role from GET /v1/auth/whoami. Throws the ApiError of a 401 (the
// login form is then up).
export async function detectRole() {
  Object.assign(session, { role: null, keyId: keyIdOf(currentKey()), robotId: null, authRequired: null });
  const me = await getJSON('/v1/auth/whoami');
  Object.assign(session, {
    role: me.role || null,
    keyId: me.key_id || session.keyId,
    robotId: me.robot_id || null,
    authRequired: !!me.auth_required,
  });
  return session;
}

export const isAdmin = () => session.role === 'admin';

// ---- the change feed (SSE over fetch) ----------------------------------------------

// Reads the text/event-stream body, calling dispatch({id, event, data}) per event.
async function readSSE(body, dispatch, signal) {
  const reader = body.pipeThrough(new TextDecoderStream()).getReader();
  const onAbort = () => reader.cancel().catch(() => {});
  signal.addEventListener('abort', onAbort, { once: true });
  let buf = '';
  let data = [];
  let event = '';
  let id;
  try {
    for (;;) {
      const { value, done } = await reader.read();
      if (done) return;
      buf += value;
      for (;;) {
        const i = buf.search(/[\r\n]/);
        if (i < 0) break;
        if (buf[i] === '\r' && i === buf.length - 1) break; // a CR LF split across chunks
        const line = buf.slice(0, i);
        buf = buf.slice(i + (buf.startsWith('\r\n', i) ? 2 : 1));
        if (line === '') {
          if (data.length) dispatch({ id, event: event || 'message', data: data.join('\n') });
          data = [];
          event = '';
          continue;
        }
        if (line.startsWith(':')) continue; // a comment: the keep-alive
        const c = line.indexOf(':');
        const field = c < 0 ? line : line.slice(0, c);
        let val = c < 0 ? '' : line.slice(c + 1);
        if (val.startsWith(' ')) val = val.slice(1);
        if (field === 'data') data.push(val);
        else if (field === 'event') event = val;
        else if (field === 'id' && !val.includes('\0')) id = val;
      }
    }
  } finally {
    signal.removeEventListener('abort', onAbort);
  }
}

// Opens /v1/events and keeps it open: on a drop it reconnects with Last-Event-ID
// (the last id seen), backing off up to 15 s. onStatus(state, detail) with state
// 'connecting' | 'open' | 'reconnecting' | 'refused' | 'closed'.
export function eventStream({ onEvent, onStatus }) {
  let lastId = null;
  let ctl = null;
  let stopped = false;
  let kicked = false;
  let failures = 0;
  const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
  (async () => {
    while (!stopped) {
      ctl = new AbortController();
      onStatus('connecting', { lastId });
      try {
        const h = headers({ accept: 'text/event-stream' });
        if (lastId !== null) h['last-event-id'] = lastId;
        let res;
        try {
          res = await fetch('/v1/events', { headers: h, signal: ctl.signal, cache: 'no-store' });
        } catch (e) {
          if (e.name === 'AbortError') throw e;
          throw new ApiError({ status: 0, code: 'network', message: `the server did not answer (${e.message})`, method: 'GET', path: '/v1/events' });
        }
        if (!res.ok) {
          const err = await errorFrom(res, 'GET', '/v1/events');
          if (res.status === 401 && authListener) authListener(err);
          if (res.status === 401 || res.status === 403) {
            onStatus('refused', err);
            return;
          }
          throw err;
        }
        failures = 0;
        onStatus('open', { lastId });
        await readSSE(res.body, (ev) => {
          if (ev.id !== undefined) lastId = ev.id;
          onEvent(ev);
        }, ctl.signal);
        if (!stopped) onStatus('reconnecting', { lastId, reason: 'the stream ended' });
      } catch (e) {
        if (stopped || (e.name === 'AbortError' && !kicked)) break;
        if (!kicked) onStatus('reconnecting', { lastId, error: e });
      }
      if (kicked) {
        kicked = false;
        onStatus('reconnecting', { lastId, reason: 'reconnect requested' });
        continue;
      }
      failures += 1;
      await sleep(Math.min(15000, 500 * 2 ** Math.min(failures, 5)));
    }
    onStatus('closed', { lastId });
  })();
  return {
    stop() {
      stopped = true;
      if (ctl) ctl.abort();
    },
    // drops the connection and opens a new one at once (with Last-Event-ID)
    reconnect() {
      kicked = true;
      if (ctl) ctl.abort();
    },
    get lastId() {
      return lastId;
    },
  };
}
