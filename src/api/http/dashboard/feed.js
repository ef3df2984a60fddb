// The change feed: the newest stored events (/v1/events/recent), then the live
// ones (/v1/events) as they come.

import { enc, allPages, getJSON } from './api.js';
import { h, clear, fmt, showError, debounce } from './ui.js';

// landmark id -> label, from the listing (the events carry ids only)
const labels = new Map();

const KIND_TEXT = {
  created: 'a new landmark',
  fused: 'a view fused into a landmark',
  rebuilt: 'an entry recomputed from its aspects',
  deleted: 'a landmark deleted',
  lagged: 'this tab fell behind: events were dropped',
};

export async function render({ main, scope, feed }) {
  const status = h('span', { class: 'live', id: 'feed-status' });
  const lastId = h('span', { class: 'mono small', id: 'feed-last-id' });
  const counts = h('span', { class: 'small muted', id: 'feed-counts' });
  const tbody = h('tbody', { id: 'feed-rows' });
  const clearBtn = h('button', { type: 'button', class: 'secondary small' }, 'Clear the list');
  main.append(h('section', { class: 'card' },
    h('div', { class: 'title-row' }, h('h2', {}, 'Change feed'), status),
    h('p', { class: 'muted small' },
      'Every change to the registry: the newest stored ones first (marked stored), then each as it happens (server-sent events over GET /v1/events, read with the key of this tab). ' +
      'When the connection drops, the page reconnects and sends Last-Event-ID with the last id seen, so a server that keeps its events can replay what was missed.'),
    h('p', { class: 'small' }, 'Last event id: ', lastId, ' · ', counts, ' ', clearBtn),
    h('div', { class: 'table-wrap' }, h('table', { class: 'data', id: 'feed-table' },
      h('thead', {}, h('tr', {}, ...['Received', 'Id', 'Event', 'Landmark', 'Aspect', 'Version', 'Server time'].map((t) => h('th', {}, t)))),
      tbody))));

  const row = (it) => {
    const d = typeof it.data === 'object' && it.data ? it.data : {};
    return h('tr', { class: `feed-row kind-${it.event}${it.stored ? ' stored' : ''}`, 'data-id': it.id ?? '' },
      h('td', { class: 'time', title: it.stored ? 'from the stored log: before this tab connected' : '' },
        it.stored ? 'stored' : fmt.time(it.received)),
      h('td', { class: 'num mono' }, it.id ?? '—'),
      h('td', { title: KIND_TEXT[it.event] || '' }, h('span', { class: `chip ev-${it.event}` }, it.event)),
      h('td', { class: 'feed-landmark', 'data-landmark': d.landmark_id || '' }, d.landmark_id ? landmarkCell(d.landmark_id, it.event === 'deleted') : (typeof it.data === 'string' ? it.data : '—')),
      h('td', { class: 'mono small' }, d.aspect_id || '—'),
      h('td', { class: 'num' }, d.version ?? '—'),
      h('td', { class: 'time' }, d.at ? fmt.time(d.at) : '—'));
  };
  const landmarkCell = (id, gone) => {
    const label = labels.get(id);
    const name = label === undefined ? '' : label || '(no label)';
    return gone
      ? h('span', {}, name ? `${name} ` : '', h('span', { class: 'mono small muted' }, id))
      : h('span', {}, h('a', { href: `#/landmark/${enc(id)}` }, name || fmt.shortId(id)), ' ', h('span', { class: 'mono small muted' }, id));
  };
  // learn the labels of ids not seen yet, then redraw those cells
  const learn = debounce(async () => {
    try {
      for (const l of await allPages('/v1/landmarks', 'landmarks', { signal: scope.signal })) labels.set(l.landmark_id, l.label);
    } catch (e) {
      showError(e, 'Listing the landmarks for their labels');
      return;
    }
    for (const td of tbody.querySelectorAll('td.feed-landmark')) {
      const id = td.dataset.landmark;
      if (id && labels.has(id)) clear(td).append(landmarkCell(id, td.closest('tr').classList.contains('kind-deleted')));
    }
  }, 300);
  const empty = () => h('tr', { class: 'empty' }, h('td', { colspan: 7 }, 'No events yet. Ingest a frame (or fuse, rebuild, delete) and it shows here at once.'));
  const draw = () => {
    clear(tbody);
    const evs = [...feed.events].reverse();
    if (!evs.length) tbody.append(empty());
    for (const it of evs) tbody.append(row(it));
    lastId.textContent = feed.stream && feed.stream.lastId !== null ? feed.stream.lastId : '—';
    const by = {};
    for (const e of feed.events) by[e.event] = (by[e.event] || 0) + 1;
    counts.textContent = Object.keys(by).length ? Object.entries(by).map(([k, v]) => `${v} ${k}`).join(', ') : 'no events yet';
  };
  const showStatus = (state, detail) => {
    const words = { open: 'connected, live', connecting: 'connecting…', reconnecting: 'reconnecting…', refused: 'refused', closed: 'closed' };
    status.className = `live ${state}`;
    let text = `● ${words[state] || state}`;
    if (state === 'reconnecting' && detail) text += ` (${detail.error ? detail.error.message : detail.reason || ''})`;
    if (state === 'refused' && detail) text += `: ${detail.message}`;
    status.textContent = text;
  };
  clearBtn.addEventListener('click', () => {
    feed.events.length = 0;
    draw();
  });
  showStatus(feed.status, feed.detail);
  draw();
  if (feed.events.some((e) => e.data && e.data.landmark_id && !labels.has(e.data.landmark_id))) learn();
  scope.onCleanup(() => learn.cancel());
  scope.onCleanup(feed.subscribe((msg) => {
    if (msg.type === 'status') showStatus(msg.state, msg.detail);
    else {
      const first = tbody.querySelector('tr.empty');
      if (first) first.remove();
      const tr = row(msg.item);
      tr.classList.add('flash');
      tbody.prepend(tr);
      const id = msg.item.data && msg.item.data.landmark_id;
      if (id && !labels.has(id)) learn();
      lastId.textContent = feed.stream && feed.stream.lastId !== null ? feed.stream.lastId : '—';
      const by = {};
      for (const e of feed.events) by[e.event] = (by[e.event] || 0) + 1;
      counts.textContent = Object.entries(by).map(([k, v]) => `${v} ${k}`).join(', ');
    }
  }));
  // what happened before this tab connected: the newest stored events, once
  if (!feed.storedRead) {
    try {
      const { events } = await getJSON('/v1/events/recent?limit=50', { signal: scope.signal });
      const stored = [];
      for (const e of events) {
        const key = `${e.kind}:${e.sequence}`;
        if (feed.seen.has(key)) continue;
        feed.seen.add(key);
        stored.push({ id: String(e.sequence), event: e.kind, data: e, received: e.at, stored: true });
      }
      feed.events.unshift(...stored);
      feed.storedRead = true;
      if (stored.length) draw();
      if (stored.some((e) => e.data.landmark_id && !labels.has(e.data.landmark_id))) learn();
    } catch (e) {
      if (e.name !== 'AbortError') showError(e, 'Reading the stored events');
    }
  }
}
