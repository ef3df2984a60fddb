// One landmark: the fused spatiogram's projections, aspects with provenance, the
// sides-seen and map plots, per-aspect views, nearest neighbours, admin actions.

import { getJSON, postJSON, del, enc, allPages, objectURL, isAdmin, ApiError } from './api.js';
import { h, clear, fmt, showError, showNotice, showNoticeAfterNavigation, simBar, figure, section } from './ui.js';
import { sidesPlot, mapPlot } from './plots.js';

export const PLANES = [
  ['xy', 'front view (xy): x right, y up'],
  ['xz', 'top view (xz): x right, z toward the 0° camera'],
  ['yz', 'side view (yz): z right (toward the 0° camera), y up'],
];

export function binLegend() {
  return h('p', { class: 'muted small legend-note' },
    'Each ellipse is one Gaussian component of a colour bin: its 1σ extent in the landmark frame (metres), ' +
    'filled with the colour the bin stands for (the legend under each picture shows every bin), more opaque for heavier components. ' +
    'Hover an ellipse for its bin, weight and mean.');
}

// Three projections of a spatiogram SVG endpoint (`base` + ?plane=...).
export async function projections(base, scope, captionPrefix = '') {
  const row = h('div', { class: 'figs three' });
  const imgs = await Promise.all(PLANES.map(async ([plane, caption]) => {
    // width only: the pictures are taller than wide (the legend of the bin colours)
    const img = h('img', { class: 'spatiogram', alt: `${captionPrefix}${caption}`, 'data-plane': plane, width: 320 });
    row.append(figure(`${captionPrefix}${caption}`, img));
    try {
      img.src = await objectURL(`${base}?plane=${plane}`, scope);
    } catch (e) {
      img.replaceWith(h('div', { class: 'placeholder' }, `no picture: ${e.message}`));
      throw e;
    }
    return img;
  }).map((p) => p.catch((e) => e)));
  const err = imgs.find((x) => x instanceof Error);
  if (err) showError(err, 'Drawing the spatiogram');
  return row;
}

function poseText(p) {
  if (!p) return '—';
  const parts = [`x ${p.x.toFixed(2)}`, `y ${p.y.toFixed(2)}`, `z ${(p.z || 0).toFixed(2)} m`];
  if (p.yaw_deg !== undefined && p.yaw_deg !== null) parts.push(`yaw ${fmt.deg(p.yaw_deg)}`);
  if (p.orientation) parts.push(`q [${p.orientation.map((v) => v.toFixed(3)).join(', ')}]`);
  return parts.join(', ');
}

const YAW_SOURCE = { given: 'given by the robot', pose: 'from the pose and the landmark position', estimated: 'estimated against the entry' };

// A decision's reason in a table cell; the whole of it is the cell's title.
function shorten(text, max = 48) {
  return text.length <= max ? text : `${text.slice(0, max - 1)}…`;
}

export async function render({ main, scope, feed, navigate }, id) {
  const signal = scope.signal;
  let lm;
  try {
    lm = await getJSON(`/v1/landmarks/${enc(id)}`, { signal });
  } catch (e) {
    if (e instanceof ApiError && e.status === 404) {
      main.append(section('Landmark not found', h('p', {}, `${e.message}. `, h('a', { href: '#/landmarks' }, 'Back to the landmarks.'))));
      return;
    }
    throw e;
  }
  const aspects = await allPages(`/v1/landmarks/${enc(id)}/aspects`, 'aspects', { signal });
  const name = lm.label || '(no label)';
  const bins = (lm.spatiogram.channels || []).reduce((n, c) => n + c.bins.length, 0);

  // ---- the header, with the admin actions
  const actions = h('div', { class: 'actions', id: 'admin-actions' });
  // while an action of this page runs, its own change-feed event does not reload the page
  let acting = false;
  if (isAdmin()) {
    const rebuild = h('button', { type: 'button', id: 'rebuild', title: 'recompute the entry from its stored aspects with the current fusion parameters' }, 'Rebuild');
    const remove = h('button', { type: 'button', id: 'delete', class: 'danger' }, 'Delete…');
    rebuild.addEventListener('click', async () => {
      rebuild.disabled = true;
      acting = true;
      try {
        // no abort signal: an action runs to its end even if the page goes
        const r = await postJSON(`/v1/landmarks/${enc(id)}/rebuild`);
        showNoticeAfterNavigation(`Rebuilt ${name}: version ${r.version}, ${r.aspects} aspects.`);
        navigate(location.hash);
      } catch (e) {
        showError(e, 'Rebuilding');
      } finally {
        rebuild.disabled = false;
        acting = false;
      }
    });
    remove.addEventListener('click', () => {
      const yes = h('button', { type: 'button', class: 'danger', id: 'delete-confirm' }, `Delete “${name}” and its ${lm.aspects} aspects`);
      const no = h('button', { type: 'button', class: 'secondary', id: 'delete-cancel' }, 'Cancel');
      const box = h('span', { class: 'confirm' }, yes, no);
      remove.replaceWith(box);
      no.addEventListener('click', () => box.replaceWith(remove));
      yes.addEventListener('click', async () => {
        yes.disabled = true;
        acting = true;
        try {
          await del(`/v1/landmarks/${enc(id)}`);
          showNoticeAfterNavigation(`Deleted ${name} (${id}).`);
          navigate('#/landmarks');
        } catch (e) {
          showError(e, 'Deleting');
          yes.disabled = false;
        } finally {
          acting = false;
        }
      });
    });
    const merge = h('button', { type: 'button', id: 'merge', class: 'secondary', title: 'merge another landmark (a duplicate of this one) into this entry' }, 'Merge…');
    merge.addEventListener('click', () => {
      const from = h('input', { type: 'text', id: 'merge-from', placeholder: 'id of the landmark to merge in', size: 38 });
      const go = h('button', { type: 'button', id: 'merge-confirm' }, 'Merge into this one');
      const no = h('button', { type: 'button', class: 'secondary', id: 'merge-cancel' }, 'Cancel');
      const box = h('span', { class: 'confirm' }, from, go, no);
      merge.replaceWith(box);
      from.focus();
      no.addEventListener('click', () => box.replaceWith(merge));
      go.addEventListener('click', async () => {
        const other = from.value.trim();
        if (!other) return;
        go.disabled = true;
        acting = true;
        try {
          const r = await postJSON(`/v1/landmarks/${enc(id)}/merge`, { from_landmark_id: other });
          const turned = r.yaw_deg == null ? '' : `, its frame turned by ${fmt.deg(r.yaw_deg)}`;
          showNoticeAfterNavigation(`Merged ${other} into ${name}${turned}: ${r.landmarks[0].aspects} aspects.`);
          navigate(location.hash);
        } catch (e) {
          showError(e, 'Merging');
          go.disabled = false;
        } finally {
          acting = false;
        }
      });
    });
    actions.append(h('span', { class: 'muted small' }, 'admin:'), rebuild, merge, remove);
  }
  const dl = (pairs) => h('dl', { class: 'facts' }, ...pairs.flatMap(([k, v, attrs]) => [h('dt', {}, k), h('dd', attrs || {}, v)]));
  main.append(h('section', { class: 'card' },
    h('div', { class: 'title-row' },
      h('h2', { id: 'lm-title' }, name),
      h('span', { class: 'mono small muted', title: 'landmark id' }, lm.landmark_id),
      h('span', { class: 'spacer' }), actions),
    dl([
      ['Aspects', String(lm.aspects), { id: 'lm-aspects', 'data-value': lm.aspects }],
      ['In the entry', lm.entry_aspects === lm.aspects ? 'all' : `${lm.entry_aspects} (${lm.aspects - lm.entry_aspects} held out: ambiguous yaw)`, { id: 'lm-entry', 'data-value': lm.entry_aspects }],
      ['Version', String(lm.version)],
      ['Points', fmt.int(lm.spatiogram.points), { id: 'lm-points' }],
      ['Scheme', `${lm.spatiogram.scheme}, ${bins} occupied bins`],
      ['Created', fmt.time(lm.created_at)],
      ['Last update', `${fmt.time(lm.updated_at)} (${fmt.ago(lm.updated_at)})`],
      ['Position', lm.position ? `(${lm.position.map((v) => v.toFixed(2)).join(', ')}) m, map frame` : 'not known'],
    ]),
    h('p', {}, h('a', { href: `#/query?landmark=${enc(id)}` }, 'Query with this landmark'), ' · ', h('a', { href: '#/landmarks' }, 'All landmarks'))));

  // ---- the fused spatiogram
  const proj = section('Fused spatiogram', h('p', { class: 'muted small' }, 'Loading the three projections…'));
  main.append(proj);

  // ---- aspects
  const aspectRows = aspects.map((a, i) => h('tr', { class: 'aspect-row', 'data-aspect': a.aspect_id, 'data-points': a.points },
    h('td', { class: 'num' }, String(i + 1)),
    h('td', {}, a.robot_id || '—'),
    h('td', {}, a.sensor_id || '—'),
    h('td', { class: 'small' }, poseText(a.pose)),
    h('td', { class: 'num' }, fmt.deg(a.view_yaw_deg)),
    h('td', { title: YAW_SOURCE[a.yaw_source] || '' }, h('span', { class: `chip yaw-${a.yaw_source}` }, a.yaw_source)),
    h('td', { class: 'time', title: a.captured_at }, fmt.time(a.captured_at)),
    h('td', { class: 'num points' }, fmt.int(a.points)),
    h('td', { class: 'mono small', title: a.observation_id || '' }, a.observation_id || '—'),
    h('td', { class: 'small entry', title: a.yaw_confidence == null ? '' : `yaw confidence ${a.yaw_confidence.toFixed(3)}` },
      a.held_out ? h('span', { class: 'chip held-out' }, 'held out') : 'in'),
    h('td', { class: 'small why', title: a.join_reason || '' }, a.join_reason ? shorten(a.join_reason) : '—'),
    h('td', { class: 'row-actions' },
      h('button', { type: 'button', class: 'small secondary view-aspect', 'data-aspect': a.aspect_id }, 'View'),
      ...(isAdmin() ? [
        h('button', { type: 'button', class: 'small secondary move-aspect', 'data-aspect': a.aspect_id, title: 'move this view to another landmark or a new one' }, 'Move…'),
        h('button', { type: 'button', class: 'small danger delete-aspect', 'data-aspect': a.aspect_id, title: 'remove this view and rebuild the entry' }, 'Delete'),
      ] : []))));
  const aspectPanel = h('div', { id: 'aspect-view', class: 'aspect-view' });
  main.append(section(`Aspects (${aspects.length})`,
    h('p', { class: 'muted small' }, 'Each aspect is one view that was fused into this entry, with where it came from. View yaw: the side the camera saw, in the landmark frame.'),
    h('div', { class: 'table-wrap' }, h('table', { class: 'data', id: 'aspects-table' },
      h('thead', {}, h('tr', {}, ...['#', 'Robot', 'Sensor', 'Pose (map frame)', 'View yaw', 'Yaw source', 'Captured', 'Points', 'Observation', 'Entry', 'Why here', ''].map((t) => h('th', {}, t)))),
      h('tbody', {}, ...aspectRows))),
    aspectPanel));
  for (const b of main.querySelectorAll('button.view-aspect')) {
    b.addEventListener('click', () => showAspect(b.dataset.aspect).catch((e) => showError(e, 'Showing the aspect')));
  }
  // curation: one aspect at a time; the page reloads with the rebuilt entry
  async function curate(button, context, call) {
    button.disabled = true;
    acting = true;
    try {
      const r = await call();
      const removed = r.deleted_landmark_ids.length ? ` Removed ${r.deleted_landmark_ids.join(', ')}.` : '';
      showNoticeAfterNavigation(`${context} done.${removed}`);
      navigate(r.deleted_landmark_ids.includes(id) ? '#/landmarks' : location.hash);
    } catch (e) {
      showError(e, context);
      button.disabled = false;
    } finally {
      acting = false;
    }
  }
  for (const b of main.querySelectorAll('button.delete-aspect')) {
    b.addEventListener('click', () => {
      const yes = h('button', { type: 'button', class: 'small danger delete-aspect-confirm' }, 'Delete it');
      const no = h('button', { type: 'button', class: 'small secondary' }, 'Cancel');
      const box = h('span', { class: 'confirm' }, yes, no);
      b.replaceWith(box);
      no.addEventListener('click', () => box.replaceWith(b));
      yes.addEventListener('click', () => curate(yes, 'Deleting the aspect',
        () => del(`/v1/landmarks/${enc(id)}/aspects/${enc(b.dataset.aspect)}`)));
    });
  }
  for (const b of main.querySelectorAll('button.move-aspect')) {
    b.addEventListener('click', () => {
      const to = h('input', { type: 'text', class: 'move-to', placeholder: 'landmark id (empty: a new one)', size: 30 });
      const go = h('button', { type: 'button', class: 'small move-aspect-confirm' }, 'Move');
      const no = h('button', { type: 'button', class: 'small secondary' }, 'Cancel');
      const box = h('span', { class: 'confirm' }, to, go, no);
      b.replaceWith(box);
      to.focus();
      no.addEventListener('click', () => box.replaceWith(b));
      go.addEventListener('click', () => curate(go, 'Moving the aspect', () => {
        const target = to.value.trim();
        return postJSON(`/v1/landmarks/${enc(id)}/aspects/${enc(b.dataset.aspect)}/move`, target ? { to_landmark_id: target } : {});
      }));
    });
  }

  async function showAspect(aspectId) {
    clear(aspectPanel);
    for (const tr of main.querySelectorAll('tr.aspect-row')) tr.classList.toggle('selected', tr.dataset.aspect === aspectId);
    const a = aspects.find((x) => x.aspect_id === aspectId);
    aspectPanel.append(h('h3', {}, `Aspect ${aspects.indexOf(a) + 1}: ${a.robot_id || '?'} at view yaw ${fmt.deg(a.view_yaw_deg)}`));
    const detail = await getJSON(`/v1/landmarks/${enc(id)}/aspects/${enc(aspectId)}`, { signal });
    aspectPanel.append(h('p', { class: 'muted small' }, `${fmt.int(detail.spatiogram.points)} points, in its own view frame (before the rotation by its yaw). `,
      h('a', { href: `#/query?landmark=${enc(id)}&aspect=${enc(aspectId)}` }, 'Query with this aspect')));
    aspectPanel.append(await projections(`/v1/landmarks/${enc(id)}/aspects/${enc(aspectId)}/spatiogram.svg`, scope, 'aspect · '));
  }

  // ---- where it was seen from
  const plots = h('div', { class: 'figs two' });
  plots.append(figure('Where each aspect looked from, around the landmark. Colour: robot.', sidesPlot({ aspects })));
  if (aspects.some((a) => a.pose) || lm.position) {
    plots.append(figure(`Aspect poses in the map frame${lm.position ? '; star: the landmark position' : ' (the landmark’s own position is not known)'}.`, mapPlot({ aspects, position: lm.position })));
  } else {
    plots.append(figure('Map (world frame)', h('div', { class: 'placeholder map-empty' },
      'No aspect reports a robot pose and the landmark has no position, so there is nothing to place on the map. ' +
      'The plot on the left uses the view yaw instead.')));
  }
  main.append(section('Views and poses', plots));

  // ---- neighbours
  const nb = section('Nearest neighbours', h('p', { class: 'muted small' }, 'Searching…'));
  main.append(nb);

  const [projRow] = await Promise.all([
    projections(`/v1/landmarks/${enc(id)}/spatiogram.svg`, scope).catch((e) => { showError(e, 'Drawing the spatiogram'); return h('p', {}, 'no pictures'); }),
    neighbours(),
  ]);
  clear(proj).append(h('h2', {}, 'Fused spatiogram'), binLegend(), projRow);

  async function neighbours() {
    try {
      const res = await postJSON('/v1/query', { spatiogram: lm.spatiogram, k: 6 }, { signal });
      const others = res.matches.filter((m) => m.landmark_id !== id).slice(0, 5);
      const body = others.length
        ? h('table', { class: 'data', id: 'neighbours' },
          h('thead', {}, h('tr', {}, ...['Landmark', `Similarity (${res.measure})`, 'Yaw', 'Confidence', 'Runner-up', ''].map((t) => h('th', {}, t)))),
          h('tbody', {}, ...others.map((m) => h('tr', { class: 'nb-row', 'data-id': m.landmark_id, 'data-similarity': m.similarity },
            h('td', {}, h('a', { href: `#/landmark/${enc(m.landmark_id)}` }, m.label || '(no label)'), h('span', { class: 'mono small muted' }, ` ${fmt.shortId(m.landmark_id)}`)),
            h('td', { class: 'sim' }, simBar(m.similarity)),
            h('td', { class: 'num' }, fmt.deg(m.yaw_deg)),
            h('td', { class: 'num' }, fmt.sim(m.yaw_confidence)),
            h('td', { class: 'num' }, fmt.deg(m.runner_up_yaw_deg)),
            h('td', {}, h('a', { href: `#/pair/${enc(id)}/${enc(m.landmark_id)}`, class: 'small' }, 'compare'))))))
        : h('p', {}, 'No other landmark in the registry.');
      clear(nb).append(h('h2', {}, 'Nearest neighbours'),
        h('p', { class: 'muted small' }, 'The registry queried with this landmark’s own fused spatiogram (top 6, itself left out): lookalikes at a glance.'), body);
    } catch (e) {
      if (e.name === 'AbortError') return;
      clear(nb).append(h('h2', {}, 'Nearest neighbours'), h('p', { class: 'placeholder' }, 'The query failed (see the message above).'));
      showError(e, 'Finding the neighbours');
    }
  }

  // live: this landmark changed elsewhere
  scope.onCleanup(feed.subscribe((msg) => {
    if (acting || msg.type !== 'event' || !msg.item.data || msg.item.data.landmark_id !== id) return;
    if (msg.item.event === 'deleted') {
      showNotice(`${name} was deleted (change feed).`);
      return;
    }
    if (msg.item.data.version > lm.version) navigate(location.hash);
  }));
}
