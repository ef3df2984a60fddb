// The dashboard shell: hash routing, the key login, the role badge, the change-feed hub.

import { apiKey, setApiKey, onAuthRequired, detectRole, session, ROLE_ALLOWS, eventStream, ApiError } from './api.js';
import { h, clear, showError, clearBanner } from './ui.js';
import * as landmarks from './landmarks.js';
import * as landmark from './landmark.js';
import * as query from './query.js';
import * as matrix from './matrix.js';
import * as feedPage from './feed.js';
import * as keys from './keys.js';

const main = () => document.getElementById('main');

// ---- the change feed, shared by every page ------------------------------------------

export const feed = {
  events: [], // newest last, at most 500
  seen: new Set(),
  status: 'closed',
  detail: null,
  listeners: new Set(),
  stream: null,
  subscribe(fn) {
    this.listeners.add(fn);
    return () => this.listeners.delete(fn);
  },
};

function startFeed() {
  stopFeed();
  // a stopped stream may still report (its 'closed' comes later): only the current one counts
  const token = {};
  feed.token = token;
  feed.stream = eventStream({
    onEvent(ev) {
      if (feed.token !== token) return;
      let data = ev.data;
      try {
        data = JSON.parse(ev.data);
      } catch {
        /* `lagged` carries text */
      }
      const item = { id: ev.id, event: ev.event, data, received: new Date().toISOString() };
      // a reconnect with Last-Event-ID may replay: keep one of each sequence number
      if (ev.id !== undefined && feed.seen.has(`${ev.event}:${ev.id}`)) return;
      if (ev.id !== undefined) feed.seen.add(`${ev.event}:${ev.id}`);
      feed.events.push(item);
      if (feed.events.length > 500) feed.events.splice(0, feed.events.length - 500);
      for (const fn of feed.listeners) fn({ type: 'event', item });
    },
    onStatus(state, detail) {
      if (feed.token !== token) return;
      feed.status = state;
      feed.detail = detail || null;
      const dot = document.getElementById('feed-dot');
      if (dot) {
        dot.className = `dot ${state}`;
        dot.title = `change feed: ${state}`;
      }
      for (const fn of feed.listeners) fn({ type: 'status', state, detail });
    },
  });
}

function stopFeed() {
  if (feed.stream) feed.stream.stop();
  feed.stream = null;
  feed.token = null;
  feed.status = 'closed';
  const dot = document.getElementById('feed-dot');
  if (dot) dot.className = 'dot closed';
}

// ---- routing ----------------------------------------------------------------------

const ROUTES = {
  landmarks: (ctx) => landmarks.render(ctx),
  landmark: (ctx) => (ctx.parts[1] ? landmark.render(ctx, ctx.parts[1]) : navigate('#/landmarks')),
  query: (ctx) => query.render(ctx),
  matrix: (ctx) => matrix.render(ctx),
  pair: (ctx) => (ctx.parts[2] ? matrix.renderPair(ctx, ctx.parts[1], ctx.parts[2]) : navigate('#/matrix')),
  feed: (ctx) => feedPage.render(ctx),
  keys: (ctx) => keys.render(ctx),
};

let scope = null;
let loginShown = false;

function newScope() {
  if (scope) {
    scope.ctl.abort();
    for (const u of scope.urls) URL.revokeObjectURL(u);
    for (const fn of scope.cleanups) {
      try {
        fn();
      } catch (e) {
        showError(e, 'Leaving the page');
      }
    }
  }
  const ctl = new AbortController();
  scope = { ctl, signal: ctl.signal, urls: [], cleanups: [], onCleanup(fn) { this.cleanups.push(fn); } };
  return scope;
}

function parseHash() {
  const raw = (location.hash || '#/landmarks').replace(/^#\/?/, '');
  const [path, qs] = raw.split('?');
  const parts = path.split('/').filter(Boolean).map(decodeURIComponent);
  return { parts: parts.length ? parts : ['landmarks'], params: new URLSearchParams(qs || '') };
}

async function route() {
  if (loginShown) return;
  const { parts, params } = parseHash();
  const page = ROUTES[parts[0]] ? parts[0] : null;
  const sc = newScope();
  clearBanner();
  for (const a of document.querySelectorAll('#nav a')) a.classList.toggle('active', a.dataset.page === (page === 'landmark' ? 'landmarks' : page === 'pair' ? 'matrix' : page));
  const el = clear(main());
  el.dataset.page = page || 'unknown';
  if (!page) {
    el.append(h('section', { class: 'card' }, h('h2', {}, 'No such page'), h('p', {}, `"#/${parts.join('/')}" is not a page of this dashboard. `, h('a', { href: '#/landmarks' }, 'Go to the landmarks.'))));
    return;
  }
  el.setAttribute('aria-busy', 'true');
  try {
    await ROUTES[page]({ main: el, scope: sc, parts, params, feed, navigate });
  } catch (e) {
    if (e.name !== 'AbortError' && !(e instanceof ApiError && e.status === 401)) showError(e, 'Loading the page');
  } finally {
    if (scope === sc) el.removeAttribute('aria-busy');
  }
}

export function navigate(hash) {
  if (location.hash === hash) route();
  else location.hash = hash;
}

// ---- who am I, and the login ---------------------------------------------------------

function renderWhoami() {
  const box = clear(document.getElementById('whoami'));
  const role = session.role;
  document.body.dataset.role = role || 'none';
  for (const a of document.querySelectorAll('[data-needs-role="admin"]')) a.hidden = role !== 'admin';
  if (!role) return;
  const who = session.authRequired === false
    ? 'authentication off (loopback caller = admin)'
    : `key ${session.keyId || '?'}${session.robotId ? ` · robot ${session.robotId}` : ''}`;
  box.append(
    h('span', { class: `role role-${role}`, id: 'role-badge', title: `${role}: ${ROLE_ALLOWS[role] || ''}` }, role),
    h('span', { class: 'who' }, who),
    h('span', { class: 'allows', id: 'role-allows' }, `can ${ROLE_ALLOWS[role] || 'do what the server allows'}`),
  );
  if (apiKey()) box.append(h('button', { type: 'button', id: 'logout', class: 'small', onclick: logout }, 'Log out'));
}

function logout() {
  setApiKey('');
  stopFeed();
  feed.events.length = 0;
  feed.seen.clear();
  establish();
}

function showLogin(err) {
  if (loginShown) return;
  loginShown = true;
  stopFeed();
  newScope();
  clearBanner();
  session.role = null;
  renderWhoami();
  const el = clear(main());
  el.dataset.page = 'login';
  const input = h('input', { type: 'password', id: 'api-key', name: 'api-key', autocomplete: 'current-password', placeholder: 'lmk_…', required: true, spellcheck: 'false', size: 60 });
  const had = apiKey();
  const form = h('form', { class: 'card login', id: 'login-form' },
    h('h2', {}, 'API key needed'),
    h('input', { type: 'text', name: 'username', autocomplete: 'username', value: 'landmark-registry', hidden: true, 'aria-hidden': 'true', tabindex: -1 }),
    h('p', {}, had
      ? `The server refused the key of this tab: ${err ? err.message : ''}.`
      : 'This server requires an API key for the dashboard (a viewer key is enough to look; admin keys also manage).'),
    h('label', { for: 'api-key' }, 'API key'),
    h('div', { class: 'row' }, input, h('button', { type: 'submit', id: 'login-submit' }, 'Sign in')),
    h('p', { class: 'muted' }, 'The key stays in this browser tab only (sessionStorage) and goes to the server as “Authorization: Bearer …”. ' +
      'Roles: viewer — read and query; robot — also ingest; admin — also delete, rebuild, keys and backups.'),
    had ? h('p', {}, h('button', { type: 'button', class: 'secondary', onclick: () => { setApiKey(''); loginShown = false; establish(); } }, 'Continue without a key')) : null);
  form.addEventListener('submit', (e) => {
    e.preventDefault();
    const key = input.value.trim();
    if (!key) return;
    setApiKey(key);
    loginShown = false;
    establish();
  });
  el.append(form);
  input.focus();
}

async function establish() {
  loginShown = false;
  try {
    await detectRole();
  } catch (e) {
    if (e instanceof ApiError && e.status === 401) return; // the login form is up
    showError(e, 'Finding the role of this key');
  }
  renderWhoami();
  startFeed();
  route();
}

async function boot() {
  onAuthRequired((err) => showLogin(err));
  window.addEventListener('hashchange', route);
  window.addEventListener('unhandledrejection', (e) => showError(e.reason, 'Unexpected'));
  window.addEventListener('error', (e) => showError(e.error || e.message, 'Unexpected'));
  await establish();
}

// for the browser's console and the browser test
window.landmarkDashboard = { feed, session, navigate };

boot();
