// Query: a frame (left + right | disparity | depth, and its meta) or a stored
// landmark/aspect as the probe; top-k with similarity, the yaw as a dial, and the
// similarity-versus-yaw curves.

import { getJSON, postJSON, postForm, enc, allPages } from './api.js';
import { h, clear, fmt, showError, simBar, figure, section, pool, landmarkName } from './ui.js';
import { yawDial, curvePlot, curvePeak, PALETTE } from './plots.js';

const DEPTH_KINDS = [['right', 'right image (raw stereo pair)'], ['disparity', 'disparity (16-bit PNG, d·256)'], ['depth', 'depth (16-bit PNG, mm)']];

// Which part a file of a frame directory is, by its name.
function partOf(name) {
  const n = name.toLowerCase();
  if (n.endsWith('.json')) return 'meta';
  for (const p of ['left', 'right', 'disparity', 'depth']) if (n.startsWith(p)) return p;
  return null;
}

function setFile(input, file) {
  const dt = new DataTransfer();
  dt.items.add(file);
  input.files = dt.files;
  input.dispatchEvent(new Event('change'));
}

export async function render({ main, scope, params }) {
  const signal = scope.signal;
  let mode = params.get('landmark') ? 'stored' : 'frame';

  // ---- the frame form
  const leftIn = h('input', { type: 'file', id: 'q-left', accept: 'image/png,image/jpeg' });
  const depthKind = h('select', { id: 'q-depth-kind' }, ...DEPTH_KINDS.map(([v, t]) => h('option', { value: v }, t)));
  const depthIn = h('input', { type: 'file', id: 'q-depth', accept: 'image/png' });
  const metaIn = h('input', { type: 'file', id: 'q-meta-file', accept: 'application/json,.json' });
  const metaText = h('textarea', { id: 'q-meta', rows: 9, spellcheck: 'false', placeholder: '{"camera": {"fx": 500, "fy": 500, "cx": 319.5, "cy": 239.5, "baseline_m": 0.12, "width": 640, "height": 480},\n "window": {"x": 200, "y": 120, "w": 240, "h": 260}}' });
  const many = h('input', { type: 'file', id: 'q-files', multiple: true, accept: 'image/png,image/jpeg,application/json,.json' });
  const drop = h('div', { class: 'dropzone', id: 'q-drop', tabindex: 0 },
    h('strong', {}, 'Drop a frame here'), ' — the files of a frame directory: left.png, right.png (or disparity.png / depth.png) and meta.json — or ',
    h('label', { class: 'filelabel' }, 'choose them', many), '.');
  const fileStatus = h('p', { class: 'small muted', id: 'q-files-status' }, 'No frame chosen yet.');

  const assign = async (files) => {
    for (const f of files) {
      const part = partOf(f.name);
      if (part === 'left') setFile(leftIn, f);
      else if (part === 'meta') setFile(metaIn, f);
      else if (part) {
        depthKind.value = part;
        setFile(depthIn, f);
      }
    }
  };
  many.addEventListener('change', () => assign([...many.files]));
  drop.addEventListener('dragover', (e) => { e.preventDefault(); drop.classList.add('over'); });
  drop.addEventListener('dragleave', () => drop.classList.remove('over'));
  drop.addEventListener('drop', (e) => {
    e.preventDefault();
    drop.classList.remove('over');
    assign([...e.dataTransfer.files]);
  });
  metaIn.addEventListener('change', async () => {
    const f = metaIn.files[0];
    if (f) metaText.value = await f.text();
    updateStatus();
  });
  leftIn.addEventListener('change', () => updateStatus());
  depthIn.addEventListener('change', () => updateStatus());
  const updateStatus = () => {
    const parts = [];
    if (leftIn.files[0]) parts.push(`left: ${leftIn.files[0].name}`);
    if (depthIn.files[0]) parts.push(`${depthKind.value}: ${depthIn.files[0].name}`);
    if (metaText.value.trim()) parts.push(metaIn.files[0] ? `meta: ${metaIn.files[0].name}` : 'meta: typed in');
    fileStatus.textContent = parts.length ? parts.join(' · ') : 'No frame chosen yet.';
  };

  const frameForm = h('div', { class: 'frame-form', id: 'q-frame-form' },
    drop, fileStatus,
    h('div', { class: 'grid2' },
      h('label', { class: 'field' }, h('span', {}, 'Left image'), leftIn),
      h('label', { class: 'field' }, h('span', {}, 'Depth from'), h('span', { class: 'row' }, depthKind, depthIn)),
      h('label', { class: 'field' }, h('span', {}, 'Meta (file)'), metaIn)),
    h('label', { class: 'field wide' }, h('span', {}, 'Meta JSON (the frame’s camera, window, …; prefilled from meta.json)'), metaText));

  // ---- the stored form
  const lmSelect = h('select', { id: 'q-landmark' }, h('option', { value: '' }, 'Loading the landmarks…'));
  const aspectSelect = h('select', { id: 'q-aspect' }, h('option', { value: '' }, 'the fused entry'));
  const aspectNote = h('p', { class: 'small muted', id: 'q-aspect-note' });
  const storedForm = h('div', { class: 'stored-form', id: 'q-stored-form' },
    h('div', { class: 'grid2' },
      h('label', { class: 'field' }, h('span', {}, 'Landmark'), lmSelect),
      h('label', { class: 'field' }, h('span', {}, 'Probe'), aspectSelect)),
    aspectNote);

  const kIn = h('input', { type: 'number', id: 'q-k', min: 1, max: 100, value: 5, size: 4 });
  const run = h('button', { type: 'submit', id: 'q-run' }, 'Query');
  const tabs = h('div', { class: 'tabs', role: 'tablist' },
    ...[['frame', 'A frame (upload)'], ['stored', 'A stored landmark or aspect']].map(([m, t]) => h('button', { type: 'button', role: 'tab', class: 'tab', 'data-mode': m, id: `q-tab-${m}` }, t)));
  const setMode = (m) => {
    mode = m;
    for (const t of tabs.children) t.setAttribute('aria-selected', String(t.dataset.mode === m));
    frameForm.hidden = m !== 'frame';
    storedForm.hidden = m !== 'stored';
  };
  for (const t of tabs.children) t.addEventListener('click', () => setMode(t.dataset.mode));

  const results = h('div', { id: 'q-results' });
  const form = h('form', { class: 'card', id: 'q-form' },
    h('h2', {}, 'Query'),
    h('p', { class: 'muted small' }, 'Which stored landmarks look like this, and from which side is it seen? The probe is turned through 0–360° about the vertical against each entry.'),
    tabs, frameForm, storedForm,
    h('div', { class: 'row' }, h('label', { class: 'field inline' }, h('span', {}, 'Top k'), kIn), run));
  main.append(form, results);
  setMode(mode);

  // landmarks for the stored probe
  let all = [];
  allPages('/v1/landmarks', 'landmarks', { signal }).then((list) => {
    all = list;
    clear(lmSelect).append(h('option', { value: '' }, list.length ? '— choose a landmark —' : 'no landmarks stored'),
      ...list.map((l) => h('option', { value: l.landmark_id }, `${landmarkName(l, list)} (${l.aspects} aspect${l.aspects === 1 ? '' : 's'})`)));
    const want = params.get('landmark');
    if (want) {
      lmSelect.value = want;
      loadAspects(want).then(() => {
        if (params.get('aspect')) aspectSelect.value = params.get('aspect');
        form.requestSubmit();
      });
    }
  }).catch((e) => showError(e, 'Listing the landmarks'));

  async function loadAspects(id) {
    clear(aspectSelect).append(h('option', { value: '' }, 'the fused entry'));
    aspectNote.textContent = '';
    if (!id) return;
    try {
      const aspects = await allPages(`/v1/landmarks/${enc(id)}/aspects`, 'aspects', { signal });
      aspects.forEach((a, i) => aspectSelect.append(h('option', { value: a.aspect_id }, `aspect ${i + 1}: ${a.robot_id || '?'}, view yaw ${fmt.deg(a.view_yaw_deg)}`)));
    } catch (e) {
      showError(e, 'Listing the aspects');
    }
  }
  lmSelect.addEventListener('change', () => loadAspects(lmSelect.value));

  async function probeSpatiogram() {
    if (mode === 'stored') {
      const id = lmSelect.value;
      if (!id) throw new Error('choose a landmark to query with');
      const aid = aspectSelect.value;
      if (aid) {
        const a = await getJSON(`/v1/landmarks/${enc(id)}/aspects/${enc(aid)}`, { signal });
        return { spatiogram: a.spatiogram, what: `aspect ${aspectSelect.selectedOptions[0].textContent} of ${lmSelect.selectedOptions[0].textContent}`, self: id };
      }
      const lm = await getJSON(`/v1/landmarks/${enc(id)}`, { signal });
      return { spatiogram: lm.spatiogram, ref: { landmark_id: id }, what: `the fused entry of ${lmSelect.selectedOptions[0].textContent}`, self: id };
    }
    const left = leftIn.files[0];
    const depth = depthIn.files[0];
    if (!left) throw new Error('the frame needs its left image');
    if (!depth) throw new Error(`the frame needs one of right, disparity or depth (chosen: ${depthKind.value})`);
    const text = metaText.value.trim();
    if (!text) throw new Error('the frame needs its meta JSON (camera and window)');
    try {
      JSON.parse(text);
    } catch (e) {
      throw new Error(`the meta is not valid JSON: ${e.message}`);
    }
    const fd = new FormData();
    fd.append('left', left, left.name);
    fd.append(depthKind.value, depth, depth.name);
    fd.append('meta', new Blob([text], { type: 'application/json' }), 'meta.json');
    const built = await postForm('/v1/spatiograms', fd, { signal });
    return { spatiogram: built.spatiogram, warnings: built.warnings || [], what: `the frame ${left.name} + ${depth.name}` };
  }

  form.addEventListener('submit', async (e) => {
    e.preventDefault();
    run.disabled = true;
    clear(results).append(h('section', { class: 'card' }, h('p', { class: 'muted' }, mode === 'frame' ? 'Building the frame’s spatiogram (stereo, then the mixture fit)…' : 'Querying…')));
    main.setAttribute('aria-busy', 'true');
    try {
      const k = Math.max(1, Math.min(100, Number(kIn.value) || 5));
      const probe = await probeSpatiogram();
      const res = await postJSON('/v1/query', { spatiogram: probe.spatiogram, k }, { signal });
      const curves = await pool(res.matches, 4, (m) => postJSON('/v1/compare', { a: probe.ref || probe.spatiogram, b: { landmark_id: m.landmark_id } }, { signal }).catch((err) => {
        showError(err, `Comparing with ${m.label}`);
        return null;
      }));
      showResults(probe, res, curves);
    } catch (err) {
      if (err.name === 'AbortError') return;
      clear(results);
      showError(err, 'Query');
    } finally {
      run.disabled = false;
      main.removeAttribute('aria-busy');
    }
  });

  function showResults(probe, res, curves) {
    const sp = probe.spatiogram;
    const bins = (sp.channels || []).reduce((n, c) => n + c.bins.length, 0);
    const dialBox = h('div', { class: 'dial-box' });
    const curveBox = h('div', { class: 'curve-box' });
    let selected = 0;
    const rows = res.matches.map((m, i) => h('tr', { class: 'match-row', 'data-id': m.landmark_id, 'data-similarity': m.similarity, 'data-rank': i + 1, tabindex: 0 },
      h('td', { class: 'num' }, h('span', { class: 'swatch', style: `background:${PALETTE[i % PALETTE.length]}` }), String(i + 1)),
      h('td', { class: 'label' }, h('a', { href: `#/landmark/${enc(m.landmark_id)}` }, m.label || '(no label)'), h('span', { class: 'mono small muted' }, ` ${fmt.shortId(m.landmark_id)}`), m.landmark_id === probe.self ? h('span', { class: 'chip' }, 'the probe itself') : null),
      h('td', { class: 'sim' }, simBar(m.similarity)),
      h('td', { class: 'num yaw' }, fmt.deg(m.yaw_deg)),
      h('td', { class: 'num' }, fmt.sim(m.yaw_confidence)),
      h('td', { class: 'num' }, fmt.deg(m.runner_up_yaw_deg))));
    const select = (i) => {
      selected = i;
      rows.forEach((r, j) => r.classList.toggle('selected', j === i));
      const m = res.matches[i];
      clear(dialBox).append(figure(`${m.label || m.landmark_id}: where the probe’s camera sits around the landmark (the landmark’s top view, 0° = its front).`,
        yawDial({ title: `Estimated yaw: ${m.label || '(no label)'}`, yaw: m.yaw_deg, runnerUp: m.runner_up_yaw_deg, confidence: m.yaw_confidence })));
      const series = res.matches.map((mm, j) => {
        const c = curves[j];
        if (!c || !c.curve.length) return null;
        return {
          label: `${j + 1}. ${mm.label || fmt.shortId(mm.landmark_id)}`,
          colour: PALETTE[j % PALETTE.length],
          points: c.curve.map((p) => [p.yaw_deg, p.similarity]),
          width: j === i ? 3.5 : 1.5,
          opacity: j === i ? 1 : 0.55,
          peak: j === i ? curvePeak(c) : null,
        };
      }).filter(Boolean);
      clear(curveBox).append(series.length
        ? figure('The probe turned by θ about the vertical and compared with each match (POST /v1/compare, the coarse grid); the peak is the estimated yaw, refined.',
          curvePlot({ title: 'Similarity versus yaw', subtitle: `selected: ${i + 1}. ${m.label || m.landmark_id}`, series,
            yLabel: `similarity (${curves.find((c) => c && c.curve.length).measure})`,
            marks: [{ x: m.yaw_deg, colour: '#d62728', label: `estimated ${fmt.deg(m.yaw_deg)}` }, { x: m.runner_up_yaw_deg, colour: '#888', dash: true, label: `runner-up ${fmt.deg(m.runner_up_yaw_deg)}` }] }))
        : h('p', { class: 'placeholder' }, 'No curves (the comparisons failed).'));
    };
    rows.forEach((r, i) => {
      r.addEventListener('click', (e) => { if (!e.target.closest('a')) select(i); });
      r.addEventListener('keydown', (e) => { if (e.key === 'Enter') select(i); });
    });
    clear(results).append(h('section', { class: 'card', id: 'q-result' },
      h('h2', {}, `Top ${res.matches.length} for ${probe.what}`),
      h('p', { class: 'muted small', id: 'q-probe' }, `Probe: ${fmt.int(sp.points)} points, ${sp.scheme}, ${bins} occupied bins. Similarity: ${res.measure}. Click a row to see its yaw.`),
      ...(probe.warnings || []).map((w) => h('p', { class: 'warn q-warning' }, `The frame: ${w.field}: ${w.message}`)),
      res.matches.length
        ? h('div', { class: 'table-wrap' }, h('table', { class: 'data', id: 'q-matches' },
          h('thead', {}, h('tr', {}, ...['#', 'Landmark', `Similarity (${res.measure})`, 'Yaw', 'Confidence', 'Runner-up yaw'].map((t) => h('th', {}, t)))),
          h('tbody', {}, ...rows)))
        : h('p', {}, 'No matches: the registry is empty or nothing passed the filters.'),
      h('div', { class: 'figs dial-curve' }, dialBox, curveBox)));
    if (res.matches.length) select(selected);
  }
}
