// DOM helpers, number/time formatting, the error banner. Text always goes in as
// text nodes (never innerHTML), so labels and ids from the API cannot inject markup.

export function h(tag, attrs = {}, ...children) {
  const el = document.createElement(tag);
  setAttrs(el, attrs);
  append(el, children);
  return el;
}

const SVG_NS = 'http://www.w3.org/2000/svg';

export function s(tag, attrs = {}, ...children) {
  const el = document.createElementNS(SVG_NS, tag);
  setAttrs(el, attrs);
  append(el, children);
  return el;
}

function setAttrs(el, attrs) {
  for (const [k, v] of Object.entries(attrs || {})) {
    if (v === undefined || v === null || v === false) continue;
    if (k.startsWith('on') && typeof v === 'function') el.addEventListener(k.slice(2), v);
    else if (k === 'dataset') Object.assign(el.dataset, v);
    // through the CSSOM, which a Content-Security-Policy without 'unsafe-inline' allows
    else if (k === 'style') el.style.cssText = v;
    else if (k === 'value' && 'value' in el) el.value = v;
    else if (k === 'checked' || k === 'disabled' || k === 'hidden' || k === 'selected') el[k] = !!v;
    else el.setAttribute(k, v === true ? '' : String(v));
  }
}

export function append(el, children) {
  for (const c of [children].flat(Infinity)) {
    if (c === undefined || c === null || c === false) continue;
    el.append(c instanceof Node ? c : document.createTextNode(String(c)));
  }
  return el;
}

export function clear(el) {
  while (el.firstChild) el.firstChild.remove();
  return el;
}

// ---- formatting ---------------------------------------------------------------------

export const fmt = {
  sim: (v) => (v === null || v === undefined ? '—' : Number(v).toFixed(3)),
  deg: (v) => (v === null || v === undefined ? '—' : `${Number(v).toFixed(1)}°`),
  m: (v) => (v === null || v === undefined ? '—' : `${Number(v).toFixed(2)} m`),
  int: (v) => (v === null || v === undefined ? '—' : Number(v).toLocaleString('en-US')),
  // ISO time as "2026-12-17 17:12:42 UTC" (the API speaks UTC; so does the page).
  time(iso) {
    if (!iso) return '—';
    const d = new Date(iso);
    if (Number.isNaN(d.getTime())) return String(iso);
    return d.toISOString().replace('T', ' ').replace(/\.\d+Z$/, ' UTC').replace(/Z$/, ' UTC');
  },
  ago(iso) {
    const t = new Date(iso).getTime();
    if (Number.isNaN(t)) return '';
    const s = Math.round((Date.now() - t) / 1000);
    if (s < 5) return 'just now';
    if (s < 90) return `${s} s ago`;
    if (s < 5400) return `${Math.round(s / 60)} min ago`;
    if (s < 129600) return `${Math.round(s / 3600)} h ago`;
    return `${Math.round(s / 86400)} d ago`;
  },
  // Ids are UUIDv7: the first digits are the time and alike; the tail tells them apart.
  shortId: (id) => (id ? `…${String(id).slice(-6)}` : '—'),
};

// A landmark's name for plots and lists: the label, with the id's tail when labels repeat.
export function landmarkName(lm, all) {
  const label = lm.label || '(no label)';
  if (!all) return label;
  const same = all.filter((o) => (o.label || '(no label)') === label).length;
  return same > 1 ? `${label} ${fmt.shortId(lm.landmark_id)}` : label;
}

export function simBar(v) {
  const pct = Math.max(0, Math.min(1, Number(v) || 0)) * 100;
  return h('span', { class: 'simbar', dataset: { value: String(v) } },
    h('span', { class: 'simbar-fill', style: `width:${pct.toFixed(1)}%` }),
    h('span', { class: 'simbar-text' }, fmt.sim(v)));
}

export function link(href, ...children) {
  return h('a', { href }, ...children);
}

export function section(title, ...children) {
  return h('section', { class: 'card' }, h('h2', {}, title), ...children);
}

export function figure(caption, content, cls = '') {
  return h('figure', { class: `fig ${cls}` }, content, h('figcaption', {}, caption));
}

// ---- the banner ---------------------------------------------------------------------

const banner = () => document.getElementById('banner');

// Shows an error in words. `context` says what the page was doing.
export function showError(err, context = '') {
  if (!err || err.name === 'AbortError') return;
  const text = typeof err.describe === 'function' ? err.describe() : (err.message || String(err));
  addBannerEntry('error', context ? `${context}: ${text}` : text);
}

export function showNotice(text) {
  addBannerEntry('notice', text);
}

function addBannerEntry(kind, text) {
  const b = banner();
  if (!b) return;
  // the same message twice in a row is shown once, with a counter
  const last = b.lastElementChild;
  if (last && last.dataset.text === text) {
    const n = Number(last.dataset.count || 1) + 1;
    last.dataset.count = String(n);
    last.querySelector('.count').textContent = ` (×${n})`;
    return;
  }
  const entry = h('div', { class: `banner-entry ${kind}`, dataset: { text, kind }, role: kind === 'error' ? 'alert' : 'status' },
    h('span', { class: 'banner-kind' }, kind === 'error' ? 'Error' : 'Done'),
    h('span', { class: 'banner-text' }, text),
    h('span', { class: 'count' }),
    h('button', { class: 'banner-close', type: 'button', title: 'dismiss', 'aria-label': 'dismiss', onclick: () => entry.remove() }, '×'));
  b.append(entry);
  while (b.children.length > 4) b.firstElementChild.remove();
}

// A notice for the page that comes next (navigation clears the banner).
const pending = [];
export function showNoticeAfterNavigation(text) {
  pending.push(text);
}

export function clearBanner() {
  clear(banner());
  for (const t of pending.splice(0)) showNotice(t);
}

// Runs `fn` over `items` with at most `n` at a time.
export async function pool(items, n, fn) {
  const out = new Array(items.length);
  let next = 0;
  const worker = async () => {
    while (next < items.length) {
      const i = next++;
      out[i] = await fn(items[i], i);
    }
  };
  await Promise.all(Array.from({ length: Math.min(n, items.length) }, worker));
  return out;
}

export function debounce(fn, ms) {
  let t = null;
  const wrapped = (...args) => {
    clearTimeout(t);
    t = setTimeout(() => fn(...args), ms);
  };
  wrapped.cancel = () => clearTimeout(t);
  return wrapped;
}
