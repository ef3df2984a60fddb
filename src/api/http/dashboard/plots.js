// Hand-written SVG plots: every one has a title, axes with units and a legend.
//
// Angles: the landmark frame's top view, as the xz projection of the spatiograms
// draws it (x right, z down toward the camera at azimuth 0°). A camera at azimuth θ
// sits at (x, z) = (sin θ, cos θ): 0° at the bottom (front), 90° at the right.

import { s, fmt } from './ui.js';

export const PALETTE = ['#1f77b4', '#d62728', '#2ca02c', '#9467bd', '#ff7f0e', '#8c564b', '#e377c2', '#17becf', '#7f7f7f', '#bcbd22'];

export function niceTicks(lo, hi, n = 5) {
  if (!(hi > lo)) return [lo];
  const raw = (hi - lo) / n;
  const mag = 10 ** Math.floor(Math.log10(raw));
  const e = raw / mag;
  const step = (e >= 7.5 ? 10 : e >= 3.5 ? 5 : e >= 1.5 ? 2 : 1) * mag;
  const out = [];
  for (let v = Math.ceil(lo / step - 1e-9) * step; v <= hi + step * 1e-9; v += step) out.push(Number(v.toFixed(10)));
  return out;
}

const tickText = (v) => (Math.abs(v) < 1e-12 ? '0' : String(Number(v.toPrecision(6))));

function header(root, width, title, subtitle) {
  root.append(s('text', { x: 12, y: 20, class: 'plot-title' }, title));
  if (subtitle) root.append(s('text', { x: 12, y: 36, class: 'plot-subtitle' }, subtitle));
}

// A legend box: items {label, colour, kind: 'line' | 'dash' | 'dot' | 'ring' | 'square' | 'star'}.
function legend(items, x, y, { cols = 1, colWidth = 150 } = {}) {
  const g = s('g', { class: 'legend', transform: `translate(${x},${y})` });
  items.forEach((it, i) => {
    const gx = (i % cols) * colWidth;
    const gy = Math.floor(i / cols) * 16;
    const c = it.colour || '#333';
    let mark;
    if (it.kind === 'dash') mark = s('line', { x1: gx, y1: gy, x2: gx + 18, y2: gy, stroke: c, 'stroke-width': 2, 'stroke-dasharray': '5 3' });
    else if (it.kind === 'dot') mark = s('circle', { cx: gx + 9, cy: gy, r: 4, fill: c });
    else if (it.kind === 'ring') mark = s('circle', { cx: gx + 9, cy: gy, r: 4, fill: '#fff', stroke: c, 'stroke-width': 2 });
    else if (it.kind === 'square') mark = s('rect', { x: gx + 4, y: gy - 5, width: 10, height: 10, fill: c });
    else if (it.kind === 'star') mark = star(gx + 9, gy, 6, c);
    else mark = s('line', { x1: gx, y1: gy, x2: gx + 18, y2: gy, stroke: c, 'stroke-width': it.width || 2.5 });
    g.append(mark, s('text', { x: gx + 24, y: gy + 4, class: 'legend-text' }, it.label));
  });
  return g;
}

function star(cx, cy, r, fill) {
  const pts = [];
  for (let i = 0; i < 10; i++) {
    const a = (Math.PI / 5) * i - Math.PI / 2;
    const rr = i % 2 ? r * 0.45 : r;
    pts.push(`${(cx + rr * Math.cos(a)).toFixed(1)},${(cy + rr * Math.sin(a)).toFixed(1)}`);
  }
  return s('polygon', { points: pts.join(' '), fill, stroke: '#333', 'stroke-width': 0.8 });
}

// Cartesian axes. Returns the root <svg>, the plot group and the scales.
function axes({ width, height, margin, title, subtitle, xLabel, yLabel, xDomain, yDomain, xTicks, yTicks, label }) {
  const root = s('svg', { viewBox: `0 0 ${width} ${height}`, width, height, class: 'plot', role: 'img', 'aria-label': label || title });
  root.append(s('rect', { width, height, fill: '#fff' }));
  header(root, width, title, subtitle);
  const [x0, x1] = xDomain;
  const [y0, y1] = yDomain;
  const L = margin.left;
  const R = width - margin.right;
  const T = margin.top;
  const B = height - margin.bottom;
  const X = (v) => L + ((v - x0) / (x1 - x0 || 1)) * (R - L);
  const Y = (v) => B - ((v - y0) / (y1 - y0 || 1)) * (B - T);
  const grid = s('g', { class: 'grid' });
  for (const t of xTicks) {
    grid.append(s('line', { x1: X(t), y1: T, x2: X(t), y2: B, class: Math.abs(t) < 1e-12 ? 'zero' : '' }));
    root.append(s('text', { x: X(t), y: B + 16, class: 'tick', 'text-anchor': 'middle' }, tickText(t)));
  }
  for (const t of yTicks) {
    grid.append(s('line', { x1: L, y1: Y(t), x2: R, y2: Y(t), class: Math.abs(t) < 1e-12 ? 'zero' : '' }));
    root.append(s('text', { x: L - 6, y: Y(t) + 4, class: 'tick', 'text-anchor': 'end' }, tickText(t)));
  }
  root.append(grid, s('rect', { x: L, y: T, width: R - L, height: B - T, class: 'frame' }));
  root.append(s('text', { x: (L + R) / 2, y: B + 34, class: 'axis-label', 'text-anchor': 'middle' }, xLabel));
  root.append(s('text', { x: 14, y: (T + B) / 2, class: 'axis-label', 'text-anchor': 'middle', transform: `rotate(-90 14 ${(T + B) / 2})` }, yLabel));
  const plot = s('g', { class: 'plot-area' });
  root.append(plot);
  return { root, plot, X, Y, L, R, T, B };
}

// A compare response's curve is in the server's measure, which it names
// (`cmp.measure`); it also gives the similarity at the best yaw in every measure.
// The similarity of a compare response in a measure (the curve's by default).
export function inMeasure(cmp, measure = cmp.measure) {
  return { colour_weighted: cmp.colour_weighted_similarity, normalized: cmp.normalized_similarity, raw: cmp.similarity }[measure];
}

export function curvePeak(cmp) {
  return [cmp.yaw_deg, inMeasure(cmp)];
}

// How the dashboard names a measure, in words and as a symbol.
export const MEASURE_NAMES = { colour_weighted: 'colour-weighted ρ̂·√B', normalized: 'normalised ρ̂', raw: 'raw ρ' };
export const MEASURE_SYMBOLS = { colour_weighted: 'ρ̂√B', normalized: 'ρ̂', raw: 'ρ' };

// Similarity versus yaw (the compare curve), one line per series; vertical marks
// for the estimated and runner-up yaw.
export function curvePlot({ title, subtitle, series, marks = [], width = 600, height = 320, yLabel = 'similarity at that yaw' }) {
  const ymax = Math.max(0.05, ...series.flatMap((se) => se.points.map((p) => p[1])));
  const yTicks = niceTicks(0, ymax * 1.08, 5);
  const yTop = Math.max(yTicks[yTicks.length - 1], ymax);
  const items = [
    ...series.map((se) => ({ label: se.label, colour: se.colour, width: se.width })),
    ...marks.filter((m) => m.x !== null && m.x !== undefined).map((m) => ({ label: m.label, colour: m.colour, kind: m.dash ? 'dash' : 'line' })),
  ];
  // as many legend columns as the longest label allows (at most 3)
  const plotW = width - 58 - 16;
  const colW = 30 + 6.4 * Math.max(...items.map((it) => it.label.length), 4);
  const cols = Math.max(1, Math.min(3, Math.floor(plotW / colW)));
  const legendRows = Math.ceil(items.length / cols);
  const a = axes({
    width, height: height + legendRows * 16, margin: { left: 58, right: 16, top: 48, bottom: 58 + legendRows * 16 },
    title, subtitle, xLabel: 'yaw θ applied to the probe (degrees)', yLabel,
    xDomain: [0, 360], yDomain: [0, yTop], xTicks: [0, 45, 90, 135, 180, 225, 270, 315, 360], yTicks,
  });
  for (const m of marks) {
    if (m.x === null || m.x === undefined) continue;
    a.plot.append(s('line', { x1: a.X(m.x), y1: a.T, x2: a.X(m.x), y2: a.B, stroke: m.colour, 'stroke-width': 1.5, 'stroke-dasharray': m.dash ? '5 4' : null, class: 'mark' }));
  }
  for (const se of series) {
    const pts = [...se.points].sort((p, q) => p[0] - q[0]);
    // the curve is periodic: close it at 360°
    if (pts.length && pts[0][0] === 0 && pts[pts.length - 1][0] < 360) pts.push([360, pts[0][1]]);
    const d = pts.map((p, i) => `${i ? 'L' : 'M'}${a.X(p[0]).toFixed(1)},${a.Y(p[1]).toFixed(1)}`).join('');
    a.plot.append(s('path', { d, fill: 'none', stroke: se.colour, 'stroke-width': se.width || 2, opacity: se.opacity ?? 1, class: 'series', 'data-series': se.label }));
    if (se.peak) a.plot.append(s('circle', { cx: a.X(se.peak[0]), cy: a.Y(se.peak[1]), r: 4, fill: se.colour, stroke: '#fff' }));
  }
  a.root.append(legend(items, a.L, a.B + 54, { cols, colWidth: plotW / cols }));
  return a.root;
}

// ---- the landmark's top view: a compass of azimuths -------------------------------

function compass({ size, title, subtitle, extraHeight = 0 }) {
  const width = size;
  const height = size + 50 + extraHeight;
  const root = s('svg', { viewBox: `0 0 ${width} ${height}`, width, height, class: 'plot', role: 'img', 'aria-label': title });
  root.append(s('rect', { width, height, fill: '#fff' }));
  header(root, width, title, subtitle);
  const cx = width / 2;
  const cy = 50 + size / 2;
  const r = size / 2 - 34;
  const at = (deg, rr) => {
    const t = (deg * Math.PI) / 180;
    return [cx + rr * Math.sin(t), cy + rr * Math.cos(t)];
  };
  root.append(s('circle', { cx, cy, r, class: 'dial-ring' }));
  for (let d = 0; d < 360; d += 10) {
    const major = d % 90 === 0;
    const [x1, y1] = at(d, r);
    const [x2, y2] = at(d, r - (major ? 10 : d % 30 === 0 ? 7 : 4));
    root.append(s('line', { x1, y1, x2, y2, class: major ? 'dial-tick major' : 'dial-tick' }));
    if (d % 30 === 0) {
      const [tx, ty] = at(d, r + 14);
      root.append(s('text', { x: tx, y: ty + 4, class: 'tick', 'text-anchor': 'middle' }, `${d}°`));
    }
  }
  // the landmark at the centre, and which way the frame's axes point
  root.append(s('rect', { x: cx - 6, y: cy - 6, width: 12, height: 12, class: 'dial-landmark' }));
  // a small axis glyph in the corner: x to the right, z down (toward the 0° camera)
  const gx = width - 52;
  const gy = 58;
  root.append(s('g', { class: 'axis-glyph' },
    s('line', { x1: gx, y1: gy, x2: gx + 26, y2: gy, stroke: '#8a96a3', 'stroke-width': 1.5 }),
    s('polygon', { points: `${gx + 30},${gy} ${gx + 24},${gy - 3} ${gx + 24},${gy + 3}`, fill: '#8a96a3' }),
    s('line', { x1: gx, y1: gy, x2: gx, y2: gy + 26, stroke: '#8a96a3', 'stroke-width': 1.5 }),
    s('polygon', { points: `${gx},${gy + 30} ${gx - 3},${gy + 24} ${gx + 3},${gy + 24}`, fill: '#8a96a3' }),
    s('text', { x: gx + 34, y: gy + 4, class: 'axis-hint' }, 'x'),
    s('text', { x: gx + 5, y: gy + 34, class: 'axis-hint' }, 'z (front)')));
  return { root, at, cx, cy, r, width, height, size };
}

function camera(g, at, deg, r, colour, { dashed = false, hollow = false, label } = {}) {
  const [x, y] = at(deg, r);
  const [x0, y0] = at(deg, 10);
  g.append(s('line', { x1: x0, y1: y0, x2: x, y2: y, stroke: colour, 'stroke-width': 2.5, 'stroke-dasharray': dashed ? '6 4' : null }));
  g.append(s('circle', { cx: x, cy: y, r: 6, fill: hollow ? '#fff' : colour, stroke: colour, 'stroke-width': 2 }));
  if (label) {
    const [lx, ly] = at(deg, r * 0.55);
    g.append(s('text', { x: lx, y: ly + 4, class: 'dial-value', 'text-anchor': 'middle', fill: colour }, label));
  }
}

// The estimated yaw of a match as a dial: where the probe's camera sits around the landmark.
export function yawDial({ title = 'estimated yaw', subtitle, yaw, runnerUp, confidence, size = 280 }) {
  const c = compass({ size, title, subtitle: subtitle || 'top view: camera azimuth around the landmark', extraHeight: 52 });
  const g = s('g', { class: 'dial-values' });
  if (runnerUp !== null && runnerUp !== undefined) camera(g, c.at, runnerUp, c.r - 16, '#888', { dashed: true, hollow: true });
  if (yaw !== null && yaw !== undefined) camera(g, c.at, yaw, c.r - 16, '#d62728', { label: fmt.deg(yaw) });
  c.root.append(g);
  const items = [{ label: `estimated yaw ${fmt.deg(yaw)}`, colour: '#d62728' }];
  if (runnerUp !== null && runnerUp !== undefined) items.push({ label: `runner-up ${fmt.deg(runnerUp)}`, colour: '#888', kind: 'dash' });
  c.root.append(legend(items, 12, c.height - 44, { cols: 1 }));
  if (confidence !== null && confidence !== undefined) {
    c.root.append(s('text', { x: 12, y: c.height - 8, class: 'legend-text' }, `confidence ${fmt.sim(confidence)}: best peak over the best ≥ 30° away`));
  }
  return c.root;
}

// The sides a landmark was seen from: one ray per aspect at its view yaw, coloured
// by robot; dashed when the yaw was estimated rather than given or derived from a pose.
// One colour per robot, the same in every plot of a landmark.
export function robotColours(aspects) {
  const robots = [...new Set(aspects.map((a) => a.robot_id || '(no robot)'))].sort();
  const of = (a) => PALETTE[robots.indexOf(a.robot_id || '(no robot)') % PALETTE.length];
  return { robots, of, byName: (r) => PALETTE[robots.indexOf(r) % PALETTE.length] };
}

export function sidesPlot({ aspects, size = 320 }) {
  const { robots, of: colour, byName } = robotColours(aspects);
  const rows = Math.ceil(robots.length / 2) + 1;
  const c = compass({ size, title: 'Sides seen (landmark frame)', subtitle: 'top view, as the xz projection; ray = view yaw', extraHeight: rows * 16 + 6 });
  const g = s('g', { class: 'sides' });
  aspects.forEach((a) => {
    const est = a.yaw_source === 'estimated';
    camera(g, c.at, a.view_yaw_deg, c.r - 16, colour(a), { dashed: est, hollow: est });
  });
  c.root.append(g);
  const items = robots.map((r) => ({ label: r, colour: byName(r), kind: 'dot' }));
  items.push({ label: 'yaw given or pose', colour: '#555' }, { label: 'yaw estimated', colour: '#555', kind: 'dash' });
  c.root.append(legend(items, 12, c.size + 50 + 6, { cols: 2, colWidth: (size - 24) / 2 }));
  return c.root;
}

// Aspect poses on the map (world frame, metres): a dot per pose with an arrow for the
// robot's heading (yaw, counter-clockwise from +x), and the landmark's position.
export function mapPlot({ aspects, position, width = 420, height = 380 }) {
  const posed = aspects.filter((a) => a.pose && Number.isFinite(a.pose.x) && Number.isFinite(a.pose.y));
  const { of: colour, byName } = robotColours(aspects);
  const robots = [...new Set(posed.map((a) => a.robot_id || '(no robot)'))].sort();
  const xs = posed.map((a) => a.pose.x);
  const ys = posed.map((a) => a.pose.y);
  if (position) {
    xs.push(position[0]);
    ys.push(position[1]);
  }
  let [x0, x1] = [Math.min(...xs), Math.max(...xs)];
  let [y0, y1] = [Math.min(...ys), Math.max(...ys)];
  const span = Math.max(x1 - x0, y1 - y0, 1) * 1.25;
  const mx = (x0 + x1) / 2;
  const my = (y0 + y1) / 2;
  const legendRows = Math.ceil((robots.length + (position ? 1 : 0)) / 2);
  const margin = { left: 56, right: 16, top: 48, bottom: 58 + legendRows * 16 };
  const pw = width - margin.left - margin.right;
  const ph = height - margin.top - margin.bottom + legendRows * 16;
  // equal scale on both axes
  const sx = span * Math.max(1, pw / ph);
  const sy = span * Math.max(1, ph / pw);
  [x0, x1] = [mx - sx / 2, mx + sx / 2];
  [y0, y1] = [my - sy / 2, my + sy / 2];
  const a = axes({
    width, height: height + legendRows * 16, margin, title: 'Map (world frame)', subtitle: 'robot positions at capture; arrow = heading (pose yaw)',
    xLabel: 'x (m)', yLabel: 'y (m)', xDomain: [x0, x1], yDomain: [y0, y1], xTicks: niceTicks(x0, x1, 5), yTicks: niceTicks(y0, y1, 5),
  });
  const arrowLen = span * 0.12;
  for (const asp of posed) {
    const { x, y } = asp.pose;
    const col = colour(asp);
    if (asp.pose.yaw_deg !== undefined && asp.pose.yaw_deg !== null) {
      const t = (asp.pose.yaw_deg * Math.PI) / 180;
      const ex = x + arrowLen * Math.cos(t);
      const ey = y + arrowLen * Math.sin(t);
      a.plot.append(s('line', { x1: a.X(x), y1: a.Y(y), x2: a.X(ex), y2: a.Y(ey), stroke: col, 'stroke-width': 2 }));
      const hx = a.X(ex);
      const hy = a.Y(ey);
      const ang = Math.atan2(a.Y(ey) - a.Y(y), a.X(ex) - a.X(x));
      const p = (d, k) => `${(hx - k * Math.cos(ang + d)).toFixed(1)},${(hy - k * Math.sin(ang + d)).toFixed(1)}`;
      a.plot.append(s('polygon', { points: `${hx},${hy} ${p(0.45, 9)} ${p(-0.45, 9)}`, fill: col }));
    }
    a.plot.append(s('circle', { cx: a.X(x), cy: a.Y(y), r: 5, fill: col, stroke: '#fff', 'stroke-width': 1.5 },
      s('title', {}, `${asp.robot_id} at (${x.toFixed(2)}, ${y.toFixed(2)}) m, view yaw ${fmt.deg(asp.view_yaw_deg)}`)));
  }
  if (position) a.plot.append(star(a.X(position[0]), a.Y(position[1]), 9, '#f5c518'));
  const items = robots.map((r) => ({ label: r, colour: byName(r), kind: 'dot' }));
  if (position) items.push({ label: 'landmark position', colour: '#f5c518', kind: 'star' });
  a.root.append(legend(items, a.L, a.B + 54, { cols: 2, colWidth: (a.R - a.L) / 2 }));
  return a.root;
}

// ---- the heat map ---------------------------------------------------------------------

const VIRIDIS = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]];

export function viridis(v) {
  const t = Math.max(0, Math.min(1, Number(v) || 0)) * (VIRIDIS.length - 1);
  const i = Math.min(VIRIDIS.length - 2, Math.floor(t));
  const f = t - i;
  const c = VIRIDIS[i].map((a, k) => Math.round(a + (VIRIDIS[i + 1][k] - a) * f));
  return `rgb(${c[0]},${c[1]},${c[2]})`;
}

// values[i][j]: row i = query, column j = entry. onCell(i, j) on click.
export function heatMap({ title, subtitle, labels, values, onCell, scaleLabel = 'ρ̂' }) {
  const n = labels.length;
  const cell = Math.max(22, Math.min(56, Math.floor(560 / Math.max(1, n))));
  const labelW = Math.min(190, 16 + 7 * Math.max(4, ...labels.map((l) => l.length)));
  const left = labelW + 28;
  const top = 56 + labelW * 0.72;
  const gridW = n * cell;
  const width = left + gridW + 110;
  const height = top + gridW + 24;
  const root = s('svg', { viewBox: `0 0 ${width} ${height}`, width, height, class: 'plot heatmap', role: 'img', 'aria-label': title });
  root.append(s('rect', { width, height, fill: '#fff' }));
  header(root, width, title, subtitle);
  root.append(s('text', { x: left + gridW / 2, y: 52, class: 'axis-label', 'text-anchor': 'middle' }, 'entry (column)'));
  root.append(s('text', { x: 14, y: top + gridW / 2, class: 'axis-label', 'text-anchor': 'middle', transform: `rotate(-90 14 ${top + gridW / 2})` }, 'query (row)'));
  labels.forEach((l, i) => {
    root.append(s('text', { x: left - 6, y: top + i * cell + cell / 2 + 4, class: 'tick', 'text-anchor': 'end' }, l));
    const cx = left + i * cell + cell / 2;
    root.append(s('text', { x: cx, y: top - 6, class: 'tick', 'text-anchor': 'start', transform: `rotate(-45 ${cx} ${top - 6})` }, l));
  });
  const g = s('g', { class: 'cells' });
  values.forEach((row, i) => row.forEach((v, j) => {
    const x = left + j * cell;
    const y = top + i * cell;
    const rect = s('rect', { x, y, width: cell - 1, height: cell - 1, fill: viridis(v), class: 'cell', 'data-row': i, 'data-col': j, 'data-value': v, tabindex: 0 },
      s('title', {}, `query ${labels[i]} → entry ${labels[j]}: ${fmt.sim(v)}${onCell ? ' (click for the pair)' : ''}`));
    if (onCell) {
      rect.addEventListener('click', () => onCell(i, j));
      rect.addEventListener('keydown', (e) => { if (e.key === 'Enter') onCell(i, j); });
    }
    g.append(rect);
    if (cell >= 30) {
      g.append(s('text', { x: x + cell / 2, y: y + cell / 2 + 4, class: 'cell-text', 'text-anchor': 'middle', fill: v > 0.55 ? '#111' : '#fff' }, Number(v).toFixed(2)));
    }
  }));
  root.append(g);
  // the colour scale
  const sx = left + gridW + 28;
  const sh = Math.max(120, Math.min(gridW, 260));
  const defs = s('defs', {}, s('linearGradient', { id: 'viridis-scale', x1: 0, y1: 1, x2: 0, y2: 0 },
    ...VIRIDIS.map((_, k) => s('stop', { offset: `${(k / (VIRIDIS.length - 1)) * 100}%`, 'stop-color': viridis(k / (VIRIDIS.length - 1)) }))));
  root.append(defs, s('rect', { x: sx, y: top, width: 16, height: sh, fill: 'url(#viridis-scale)', stroke: '#9aa4ae' }));
  for (const t of [0, 0.25, 0.5, 0.75, 1]) {
    const y = top + sh - t * sh;
    root.append(s('line', { x1: sx + 16, y1: y, x2: sx + 20, y2: y, stroke: '#333' }), s('text', { x: sx + 23, y: y + 4, class: 'tick' }, t.toFixed(2)));
  }
  root.append(s('text', { x: sx, y: top - 10, class: 'legend-text' }, scaleLabel));
  return root;
}
