// The similarity matrix of a selection as a heat map, and the pair view a cell opens.

import { getJSON, postJSON, enc, allPages, objectURL } from './api.js';
import { h, clear, fmt, showError, figure, section, landmarkName } from './ui.js';
import { heatMap, curvePlot, yawDial, curvePeak, MEASURE_NAMES, MEASURE_SYMBOLS } from './plots.js';

const MAX = 40;

export async function render({ main, scope, params, navigate }) {
  const signal = scope.signal;
  const list = await allPages('/v1/landmarks', 'landmarks', { signal });
  const wanted = (params.get('ids') || '').split(',').filter(Boolean);
  const chosen = new Set(wanted.length ? wanted : list.slice(0, 12).map((l) => l.landmark_id));
  const boxes = list.map((l) => {
    const box = h('input', { type: 'checkbox', value: l.landmark_id, checked: chosen.has(l.landmark_id) });
    return h('label', { class: 'pick' }, box, ` ${landmarkName(l, list)} `, h('span', { class: 'muted small' }, `(${l.aspects})`));
  });
  const picked = () => boxes.map((b) => b.querySelector('input')).filter((b) => b.checked).map((b) => b.value);
  const countText = h('span', { class: 'small muted', id: 'mx-count' });
  const updateCount = () => {
    const n = picked().length;
    countText.textContent = `${n} selected${n > MAX ? ` — at most ${MAX}` : ''}`;
  };
  boxes.forEach((b) => b.addEventListener('change', updateCount));
  const run = h('button', { type: 'submit', id: 'mx-run' }, 'Compute the matrix');
  const all = h('button', { type: 'button', class: 'secondary small' }, 'all');
  const none = h('button', { type: 'button', class: 'secondary small' }, 'none');
  all.addEventListener('click', () => { boxes.slice(0, MAX).forEach((b) => { b.querySelector('input').checked = true; }); updateCount(); });
  none.addEventListener('click', () => { boxes.forEach((b) => { b.querySelector('input').checked = false; }); updateCount(); });
  const out = h('div', { id: 'mx-out' });
  const form = h('form', { class: 'card', id: 'mx-form' },
    h('h2', {}, 'Similarity matrix'),
    h('p', { class: 'muted small' }, 'Pairwise similarity of the selected landmarks (in the server’s measure, the one queries rank by), each compared at its best yaw (as in the paper’s Figs. 6–8). Row: the query; column: the entry. Click a cell to see the pair.'),
    list.length ? h('div', { class: 'picks', id: 'mx-picks' }, ...boxes) : h('p', {}, 'No landmarks stored yet.'),
    h('div', { class: 'row' }, run, all, none, countText));
  main.append(form, out);
  updateCount();

  const compute = async () => {
    const ids = picked();
    if (ids.length < 1) {
      showError(new Error('select at least one landmark'), 'Similarity matrix');
      return;
    }
    if (ids.length > MAX) {
      showError(new Error(`select at most ${MAX} landmarks (${ids.length} selected)`), 'Similarity matrix');
      return;
    }
    run.disabled = true;
    clear(out).append(section('Computing…', h('p', { class: 'muted' }, `${ids.length}×${ids.length} comparisons with yaw search…`)));
    try {
      const m = await postJSON('/v1/similarity-matrix', { landmark_ids: ids }, { signal });
      const labels = m.landmarks.map((l) => landmarkName(l, m.landmarks));
      const svg = heatMap({
        title: 'Landmark similarity',
        subtitle: `${labels.length} landmarks · ${MEASURE_NAMES[m.measure]} at the best yaw`,
        labels, values: m.values, scaleLabel: MEASURE_SYMBOLS[m.measure],
        onCell: (i, j) => navigate(`#/pair/${enc(m.landmarks[i].landmark_id)}/${enc(m.landmarks[j].landmark_id)}`),
      });
      clear(out).append(h('section', { class: 'card', id: 'mx-result' }, h('h2', {}, 'Heat map'),
        figure(`Colour: ${MEASURE_NAMES[m.measure]} from 0 (nothing alike) to 1 (the same); the diagonal compares each landmark with itself.`, svg, 'wide')));
    } catch (e) {
      clear(out);
      showError(e, 'Similarity matrix');
    } finally {
      run.disabled = false;
    }
  };
  form.addEventListener('submit', (e) => {
    e.preventDefault();
    const ids = picked();
    const hash = `#/matrix?ids=${ids.map(enc).join(',')}`;
    if (location.hash !== hash) history.replaceState(null, '', hash);
    compute();
  });
  if (chosen.size && list.length) await compute();
}

export async function renderPair({ main, scope }, a, b) {
  const signal = scope.signal;
  const [la, lb, cmp] = await Promise.all([
    getJSON(`/v1/landmarks/${enc(a)}`, { signal }),
    getJSON(`/v1/landmarks/${enc(b)}`, { signal }),
    postJSON('/v1/compare', { a: { landmark_id: a }, b: { landmark_id: b } }, { signal }),
  ]);
  const na = la.label || '(no label)';
  const nb = lb.label || '(no label)';
  const sameLabel = na === nb && a !== b;
  const name = (l) => `${l.label || '(no label)'}${sameLabel ? ` ${fmt.shortId(l.landmark_id)}` : ''}`;
  main.append(h('section', { class: 'card', id: 'pair' },
    h('h2', {}, `${name(la)} ↔ ${name(lb)}`),
    h('p', {}, h('a', { href: `#/landmark/${enc(a)}` }, name(la)), ' turned by the yaw against ', h('a', { href: `#/landmark/${enc(b)}` }, name(lb)), '. ',
      h('a', { href: '#/matrix', onclick: (e) => { e.preventDefault(); history.back(); } }, 'Back to the matrix')),
    h('dl', { class: 'facts' },
      h('dt', {}, 'Similarity ρ̂·√B (colour-weighted)'), h('dd', { id: 'pair-colour-weighted', 'data-value': cmp.colour_weighted_similarity }, fmt.sim(cmp.colour_weighted_similarity)),
      h('dt', {}, 'Similarity ρ̂ (normalised)'), h('dd', { id: 'pair-normalized', 'data-value': cmp.normalized_similarity }, fmt.sim(cmp.normalized_similarity)),
      h('dt', {}, 'Similarity ρ (raw)'), h('dd', { id: 'pair-raw', 'data-value': cmp.similarity }, fmt.sim(cmp.similarity)),
      h('dt', {}, 'Best yaw'), h('dd', { id: 'pair-yaw' }, fmt.deg(cmp.yaw_deg))),
    h('div', { class: 'figs two' },
      cmp.curve.length ? figure('The first landmark turned by θ about the vertical and compared with the second; the peak is the yaw.',
        curvePlot({ title: 'Similarity versus yaw', subtitle: `${name(la)} → ${name(lb)}`, yLabel: `similarity (${cmp.measure})`,
          series: [{ label: `${name(la)} → ${name(lb)}`, colour: '#1f77b4', points: cmp.curve.map((p) => [p.yaw_deg, p.similarity]), width: 3, peak: curvePeak(cmp) }],
          marks: [{ x: cmp.yaw_deg, colour: '#d62728', label: `best yaw ${fmt.deg(cmp.yaw_deg)}` }] })) : h('p', { class: 'placeholder' }, 'No curve: the server compared without a yaw search.'),
      figure('The best yaw as a dial: the landmark’s top view, 0° = its front.', yawDial({ title: 'Best yaw', yaw: cmp.yaw_deg })))));
  const tops = h('div', { class: 'figs two' });
  main.append(h('section', { class: 'card' }, h('h2', {}, 'Top views (xz)'), tops));
  for (const l of [la, lb]) {
    const img = h('img', { class: 'spatiogram', alt: `${name(l)} top view`, width: 320, height: 320 });
    tops.append(figure(`${name(l)}: top view (xz), x right, z toward the 0° camera`, img));
    objectURL(`/v1/landmarks/${enc(l.landmark_id)}/spatiogram.svg?plane=xz`, scope).then((u) => { img.src = u; }).catch((e) => showError(e, 'Drawing the spatiogram'));
  }
}
