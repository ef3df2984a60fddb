// The landmark table: search, filters, sorting, cursor paging, live updates.

import { getJSON, enc, ApiError } from './api.js';
import { h, clear, fmt, showError, debounce } from './ui.js';

// Survives navigation within the tab.
const state = {
  q: '', robot: '', sensor: '', label: '', since: '', until: '',
  sort: 'updated_at', order: 'desc', limit: 50,
  cursors: [null], // cursors[i] = the cursor of page i
  page: 0,
  selected: new Set(),
};
const knownRobots = new Set();
const knownSensors = new Set();

const SORTS = { updated_at: 'last update', created_at: 'created', label: 'label', aspects: 'aspects' };

function localIso(v) {
  if (!v) return '';
  const d = new Date(v);
  return Number.isNaN(d.getTime()) ? '' : d.toISOString();
}

// The search box narrows the rows of this page (by label, id, robot or sensor);
// the filters and the sort are the server's, across all pages.
function searchLocally(rows) {
  const q = state.q.trim().toLowerCase();
  if (!q) return rows;
  return rows.filter((r) => `${r.label} ${r.landmark_id} ${r.robots.join(' ')} ${r.sensors.join(' ')}`.toLowerCase().includes(q));
}

function listURL() {
  const p = new URLSearchParams();
  p.set('limit', String(state.limit));
  const cursor = state.cursors[state.page];
  if (cursor) p.set('cursor', cursor);
  if (state.robot) p.set('robot_id', state.robot);
  if (state.sensor) p.set('sensor_id', state.sensor);
  if (state.label) p.set('label', state.label);
  if (state.since) p.set('since', localIso(state.since));
  if (state.until) p.set('until', localIso(state.until));
  p.set('sort', state.sort);
  p.set('order', state.order);
  return `/v1/landmarks?${p}`;
}

export async function render({ main, scope, feed, navigate }) {
  const resetPaging = () => {
    state.cursors = [null];
    state.page = 0;
  };
  const field = (label, input) => h('label', { class: 'field' }, h('span', {}, label), input);
  const robotList = h('datalist', { id: 'robot-options' });
  const sensorList = h('datalist', { id: 'sensor-options' });
  const inputs = {
    q: h('input', { type: 'search', id: 'lm-search', placeholder: 'label, id, robot…', value: state.q }),
    robot: h('input', { id: 'lm-robot', list: 'robot-options', placeholder: 'any', value: state.robot, size: 12 }),
    sensor: h('input', { id: 'lm-sensor', list: 'sensor-options', placeholder: 'any', value: state.sensor, size: 14 }),
    label: h('input', { id: 'lm-label', placeholder: 'contains…', value: state.label, size: 12 }),
    since: h('input', { type: 'datetime-local', id: 'lm-since', value: state.since, step: 1 }),
    until: h('input', { type: 'datetime-local', id: 'lm-until', value: state.until, step: 1 }),
    sort: h('select', { id: 'lm-sort' }, ...Object.entries(SORTS).map(([k, v]) => h('option', { value: k, selected: state.sort === k }, v))),
    order: h('select', { id: 'lm-order' }, h('option', { value: 'desc', selected: state.order === 'desc' }, 'descending'), h('option', { value: 'asc', selected: state.order === 'asc' }, 'ascending')),
    limit: h('select', { id: 'lm-limit' }, ...[10, 25, 50, 100, 250].map((n) => h('option', { value: n, selected: state.limit === n }, `${n} per page`))),
  };
  const note = h('p', { class: 'muted small', id: 'lm-note' });
  const live = h('span', { class: 'live', id: 'lm-live' });
  const count = h('span', { id: 'lm-count', class: 'count-text' });
  const tbody = h('tbody', { id: 'lm-rows' });
  const thead = h('thead');
  const prev = h('button', { type: 'button', id: 'lm-prev', class: 'secondary' }, '‹ Previous');
  const next = h('button', { type: 'button', id: 'lm-next', class: 'secondary' }, 'Next ›');
  const pageText = h('span', { id: 'lm-page' });
  const matrixBtn = h('button', { type: 'button', id: 'lm-matrix', disabled: true }, 'Similarity matrix of the selection');
  const clearSel = h('button', { type: 'button', class: 'secondary', id: 'lm-clear-selection' }, 'Clear selection');

  main.append(
    h('section', { class: 'card' },
      h('div', { class: 'title-row' }, h('h2', {}, 'Landmarks'), live),
      h('form', { class: 'filters', id: 'lm-filters', onsubmit: (e) => e.preventDefault() },
        field('Search', inputs.q), field('Robot', inputs.robot), field('Sensor', inputs.sensor), field('Label', inputs.label),
        field('Updated since', inputs.since), field('until', inputs.until), field('Sort by', inputs.sort), field('Order', inputs.order), field('Page size', inputs.limit),
        h('button', { type: 'reset', class: 'secondary', id: 'lm-reset' }, 'Reset'),
        robotList, sensorList),
      note,
      h('div', { class: 'table-wrap' }, h('table', { class: 'data', id: 'lm-table' }, thead, tbody)),
      h('div', { class: 'pager' }, prev, pageText, next, h('span', { class: 'spacer' }), count),
      h('div', { class: 'pager' }, matrixBtn, clearSel, h('span', { class: 'muted small' }, 'Tick rows to compare them pairwise.'))));

  let rows = [];
  let nextCursor = null;
  let flash = new Set();
  let loading = null;

  const renderHead = () => {
    clear(thead);
    const th = (label, key, cls = '') => {
      if (!key) return h('th', { class: cls }, label);
      const active = state.sort === key;
      const arrow = active ? (state.order === 'asc' ? ' ▲' : ' ▼') : '';
      return h('th', { class: `sortable ${cls} ${active ? 'active' : ''}`, 'data-sort': key, 'aria-sort': active ? (state.order === 'asc' ? 'ascending' : 'descending') : 'none' },
        h('button', { type: 'button', class: 'th-button', onclick: () => {
          if (state.sort === key) state.order = state.order === 'asc' ? 'desc' : 'asc';
          else { state.sort = key; state.order = key === 'label' ? 'asc' : 'desc'; }
          inputs.sort.value = state.sort;
          inputs.order.value = state.order;
          resetPaging();
          load();
        } }, label + arrow));
    };
    thead.append(h('tr', {}, h('th', { class: 'check' }, ''), th('Label', 'label'), th('Aspects', 'aspects', 'num'), th('Robots that saw it'), th('Sensors'),
      th('Last update', 'updated_at'), th('Created', 'created_at'), th('Id')));
  };

  const renderRows = () => {
    renderHead();
    clear(tbody);
    const shown = searchLocally(rows);
    if (!shown.length) {
      tbody.append(h('tr', { class: 'empty' }, h('td', { colspan: 8 }, rows.length ? 'No landmark on this page matches the filters.' : 'No landmarks yet. Robots add them by ingesting frames (see README: “Five minutes with the CLI”).')));
    }
    for (const r of shown) {
      const box = h('input', { type: 'checkbox', class: 'select', 'aria-label': `select ${r.label}`, checked: state.selected.has(r.landmark_id) });
      box.addEventListener('change', () => {
        if (box.checked) state.selected.add(r.landmark_id);
        else state.selected.delete(r.landmark_id);
        updateSelection();
      });
      tbody.append(h('tr', { class: `lm-row ${flash.has(r.landmark_id) ? 'flash' : ''}`, 'data-id': r.landmark_id, 'data-aspects': r.aspects },
        h('td', { class: 'check' }, box),
        h('td', { class: 'label' }, h('a', { href: `#/landmark/${enc(r.landmark_id)}` }, r.label || '(no label)')),
        h('td', { class: 'num aspects' }, String(r.aspects)),
        h('td', { class: 'robots' }, ...r.robots.map((x) => h('span', { class: 'chip' }, x))),
        h('td', { class: 'sensors small' }, r.sensors.join(', ')),
        h('td', { class: 'time', title: r.updated_at }, fmt.time(r.updated_at), h('span', { class: 'muted small' }, ` · ${fmt.ago(r.updated_at)}`)),
        h('td', { class: 'time', title: r.created_at }, fmt.time(r.created_at)),
        h('td', { class: 'mono small', title: r.landmark_id }, fmt.shortId(r.landmark_id))));
    }
    flash = new Set();
    const filtered = shown.length !== rows.length;
    count.textContent = `${shown.length} landmark${shown.length === 1 ? '' : 's'} shown${filtered ? ` of ${rows.length} on this page` : ''}`;
    count.dataset.shown = String(shown.length);
    pageText.textContent = `page ${state.page + 1}`;
    prev.disabled = state.page === 0;
    next.disabled = !nextCursor;
    note.textContent = 'Filters and sorting are applied by the server, across all pages; the search box narrows the rows of this page.';
    for (const o of [[robotList, knownRobots], [sensorList, knownSensors]]) {
      clear(o[0]);
      for (const v of [...o[1]].sort()) o[0].append(h('option', { value: v }));
    }
  };

  const updateSelection = () => {
    const n = state.selected.size;
    matrixBtn.disabled = n < 2;
    matrixBtn.textContent = `Similarity matrix of the selection (${n})`;
  };
  matrixBtn.addEventListener('click', () => navigate(`#/matrix?ids=${[...state.selected].map(enc).join(',')}`));
  clearSel.addEventListener('click', () => {
    state.selected.clear();
    for (const b of tbody.querySelectorAll('input.select')) b.checked = false;
    updateSelection();
  });
  updateSelection();

  async function fetchPage() {
    const page = await getJSON(listURL(), { signal: scope.signal });
    for (const l of page.landmarks) {
      l.robots.forEach((x) => knownRobots.add(x));
      l.sensors.forEach((x) => knownSensors.add(x));
    }
    return { items: page.landmarks, next: page.next_cursor };
  }

  async function load() {
    const mine = (loading = Symbol('load'));
    main.setAttribute('aria-busy', 'true');
    try {
      const res = await fetchPage();
      if (mine !== loading) return;
      rows = res.items;
      nextCursor = res.next;
      state.cursors[state.page + 1] = nextCursor;
      state.cursors.length = state.page + 2;
      renderRows();
    } catch (e) {
      if (e.name !== 'AbortError' && !(e instanceof ApiError && e.status === 401)) showError(e, 'Listing the landmarks');
    } finally {
      if (mine === loading) {
        main.removeAttribute('aria-busy');
        main.dataset.loaded = String(Number(main.dataset.loaded || 0) + 1);
      }
    }
  }

  const onFilter = debounce(() => {
    for (const k of ['robot', 'sensor', 'label', 'since', 'until']) state[k] = inputs[k].value.trim();
    state.sort = inputs.sort.value;
    state.order = inputs.order.value;
    state.limit = Number(inputs.limit.value);
    resetPaging();
    load();
  }, 250);
  for (const k of ['robot', 'sensor', 'label', 'since', 'until', 'sort', 'order', 'limit']) {
    inputs[k].addEventListener('input', onFilter);
    inputs[k].addEventListener('change', onFilter);
  }
  inputs.q.addEventListener('input', () => {
    state.q = inputs.q.value;
    renderRows();
  });
  main.querySelector('#lm-reset').addEventListener('click', () => {
    Object.assign(state, { q: '', robot: '', sensor: '', label: '', since: '', until: '', sort: 'updated_at', order: 'desc' });
    setTimeout(() => {
      // the form's reset put every control back to its first option: the page size stays
      for (const k of ['q', 'robot', 'sensor', 'label', 'since', 'until', 'sort', 'order', 'limit']) inputs[k].value = String(state[k]);
      resetPaging();
      load();
    }, 0);
  });
  prev.addEventListener('click', () => {
    if (state.page > 0) {
      state.page -= 1;
      load();
    }
  });
  next.addEventListener('click', () => {
    if (nextCursor) {
      state.page += 1;
      load();
    }
  });

  // live: a change re-reads this page and highlights the rows it touched
  const pending = new Set();
  const refresh = debounce(() => {
    flash = new Set(pending);
    pending.clear();
    load();
  }, 300);
  const showLive = (state, detail) => {
    const words = { open: 'live', connecting: 'connecting…', reconnecting: 'reconnecting…', refused: 'feed refused', closed: 'feed closed' };
    live.className = `live ${state}`;
    live.textContent = `● ${words[state] || state}`;
    live.title = detail && detail.error ? detail.error.message : 'the change feed (/v1/events)';
  };
  showLive(feed.status, feed.detail);
  scope.onCleanup(feed.subscribe((msg) => {
    if (msg.type === 'status') return showLive(msg.state, msg.detail);
    const { item } = msg;
    if (item.data && item.data.landmark_id) pending.add(item.data.landmark_id);
    live.textContent = `● live · ${item.event}${item.data && item.data.landmark_id ? ` ${fmt.shortId(item.data.landmark_id)}` : ''} at ${fmt.time(item.received)}`;
    refresh();
  }));
  scope.onCleanup(() => { refresh.cancel(); onFilter.cancel(); });

  await load();
}
