//! SVG pictures for the dashboard: a terrain spatiogram projected on a plane (paper Figs. 1c/d,
//! 2c/d) and a landmark similarity matrix as a heat map (paper Figs. 6–8). Std only.
//!
//! Conventions (view/landmark frame of SPEC §2: x right, y up, z toward the camera):
//! - [`Plane::Xy`]: front view, x to the right, y up the page.
//! - [`Plane::Xz`]: top view seen from above, x to the right, z *down* the page (toward the
//!   camera, which sits below the picture). This keeps the view right-handed (y out of the page).
//! - [`Plane::Yz`]: side view seen from the left (−x), z to the right (toward the camera), y up.
//!   Also right-handed (x into the page).
//!
//! Output is deterministic (no maps, no clocks, numbers printed with at most 2 decimals), every
//! user string is XML-escaped, and nothing panics on odd input: bad blobs are skipped and
//! counted in the caption, a malformed matrix draws its largest well-formed top-left square and
//! says so in a note.

use std::f64::consts::FRAC_1_SQRT_2;
use std::fmt::{self, Write as _};

/// One Gaussian to draw: its bin's display colour, weight (0..1, e.g. n_b × α) and 3-D
/// mean/covariance (metres, m²), and what it is (`r 0.34–0.38`) for the tooltip.
#[derive(Clone, Debug, PartialEq)]
pub struct Blob {
    pub label: String,
    pub colour: [u8; 3],
    pub weight: f64,
    pub mean: [f64; 3],
    /// Upper triangle: xx, xy, xz, yy, yz, zz.
    pub cov: [f64; 6],
}

/// Which two axes to project on; see the module docs for the orientation of each.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Plane {
    Xy,
    Xz,
    Yz,
}

impl Plane {
    /// Parse a query value such as `?plane=xy` (case-insensitive; `zy` is accepted for `Yz`).
    pub fn parse(s: &str) -> Option<Plane> {
        match s.to_ascii_lowercase().as_str() {
            "xy" => Some(Plane::Xy),
            "xz" => Some(Plane::Xz),
            "yz" | "zy" => Some(Plane::Yz),
            _ => None,
        }
    }

    /// (horizontal axis, vertical axis, vertical axis points up the page, caption).
    fn axes(self) -> (usize, usize, bool, &'static str) {
        match self {
            Plane::Xy => (0, 1, true, "front view: x right, y up"),
            Plane::Xz => (0, 2, false, "top view: x right, z down (toward camera)"),
            Plane::Yz => (
                2,
                1,
                true,
                "side view from \u{2212}x: z right (toward camera), y up",
            ),
        }
    }
}

/// A spatiogram picture request. `sigma` ≤ 0 or non-finite means 1; it is capped at 10.
/// Sizes are clamped to 160..=4096 px.
#[derive(Clone, Debug)]
pub struct SpatiogramPicture<'a> {
    pub title: &'a str,
    pub blobs: &'a [Blob],
    /// The bin colours, drawn under the plot (the picture grows by its height).
    pub legend: Option<&'a Legend>,
    pub plane: Plane,
    pub sigma: f64,
    pub width_px: u32,
    pub height_px: u32,
}

impl<'a> SpatiogramPicture<'a> {
    /// Defaults: 1σ ellipses on a 480×480 px picture.
    pub fn new(title: &'a str, blobs: &'a [Blob], plane: Plane) -> Self {
        SpatiogramPicture {
            title,
            blobs,
            legend: None,
            plane,
            sigma: 1.0,
            width_px: 480,
            height_px: 480,
        }
    }
}

/// A similarity matrix request: `values[i][j]` is row i, column j, expected in 0..1 (clamped;
/// non-finite cells are drawn grey with "–"). `cell_px` is clamped to 8..=160; below 18 px the
/// per-cell numbers are left out (they would not fit) but stay in the hover tooltips.
#[derive(Clone, Debug)]
pub struct MatrixPicture<'a> {
    pub title: &'a str,
    pub labels: &'a [String],
    pub values: &'a [Vec<f64>],
    pub cell_px: u32,
}

/// Largest matrix drawn; beyond it the picture shows the first `MAX_MATRIX_N` landmarks and a
/// note (200² cells is already a few MB of SVG).
pub const MAX_MATRIX_N: usize = 200;

/// Coordinates (m) beyond this are treated as garbage: such a blob is skipped rather than
/// squashing every other blob into a dot.
const MAX_METRES: f64 = 1.0e6;
/// The view spans at least this much (m) on each axis, so a single point blob still gets axes.
const MIN_SPAN: f64 = 0.1;
/// Smallest ellipse radius drawn (px), so degenerate (zero-variance) blobs stay visible.
const MIN_RADIUS_PX: f64 = 1.0;
const MAX_LABEL_CHARS: usize = 24;

/// The luma given to the r and g chromaticity bins, whose own luma is unknown: a mid
/// grey's, so that a neutral chromaticity draws grey and a strong one its full hue.
const MID_LUMA: f64 = 128.0;

/// The 8-bit RGB of chromaticities r, g (b = 1 − r − g) at luma Y (SPEC §3.5 inverted:
/// R = r·S, G = g·S, B = b·S with S = Y / (0.299 r + 0.587 g + 0.114 b)). A colour
/// outside the displayable range is moved toward the grey of the same luma until it
/// fits: luma and hue are kept, saturation gives way (so brighter bins still draw
/// lighter).
pub fn rgb_of_rgy(r: f64, g: f64, luma: f64) -> [u8; 3] {
    let clean = |v: f64, hi: f64| if v.is_finite() { v.clamp(0.0, hi) } else { 0.0 };
    let (r, luma) = (clean(r, 1.0), clean(luma, 255.0));
    let g = clean(g, 1.0 - r);
    let b = (1.0 - r - g).max(0.0);
    let weight = 0.299 * r + 0.587 * g + 0.114 * b;
    let sum = if weight > 1e-9 { luma / weight } else { 0.0 };
    let rgb = [r * sum, g * sum, b * sum];
    let top = rgb.iter().copied().fold(0.0, f64::max);
    let t = if top > 255.0 && top > luma {
        (255.0 - luma) / (top - luma)
    } else {
        1.0
    };
    rgb.map(|c| (luma + t * (c - luma)).round().clamp(0.0, 255.0) as u8)
}

/// The colour each bin of a spatiogram stands for. A bin fixes one channel only,
/// so the others are taken at the spatiogram's typical values:
/// - an r bin: chromaticity r at the bin centre, g the spatiogram's mean g, mid luma;
/// - a g bin: the same with the mean r;
/// - a Y bin (absolute luma): the mean chromaticity at that luma, so the shading of a
///   blue landmark stays blue;
/// - a Yn bin (luma relative to the landmark's median, `rgYn`): the grey of that
///   ratio, median = mid grey, twice the median and above = white.
#[derive(Debug, Clone, PartialEq)]
pub struct Palette {
    channels: Vec<(f64, f64, u16)>,
    relative_luma: bool,
    mean_r: f64,
    mean_g: f64,
}

impl Palette {
    pub fn of(h: &crate::spatiogram::Spatiogram) -> Palette {
        let specs = h.scheme().channels();
        let centre = |c: usize, bin: u16| {
            let s = specs[c];
            s.lo + (f64::from(bin) + 0.5) * (s.hi - s.lo) / f64::from(s.bins.max(1))
        };
        // n-weighted mean of a channel's bin centres; an empty channel: neutral.
        let mean = |c: usize| {
            let bins = h.channels().get(c).map(|ch| ch.bins()).unwrap_or_default();
            let total: f64 = bins.iter().map(|b| b.n()).sum();
            if total > 0.0 {
                bins.iter()
                    .map(|b| b.n() * centre(c, b.index()))
                    .sum::<f64>()
                    / total
            } else {
                1.0 / 3.0
            }
        };
        Palette {
            channels: specs.iter().map(|s| (s.lo, s.hi, s.bins)).collect(),
            relative_luma: h.scheme().luma() == crate::spatiogram::Luma::Relative,
            mean_r: mean(0),
            mean_g: mean(1),
        }
    }

    /// The centre of a bin (bins past the last are the last; never panics).
    fn centre(&self, channel: usize, bin: u16) -> f64 {
        let Some(&(lo, hi, bins)) = self.channels.get(channel) else {
            return 0.0;
        };
        let bins = bins.max(1);
        lo + (f64::from(bin.min(bins - 1)) + 0.5) * (hi - lo) / f64::from(bins)
    }

    pub fn colour(&self, channel: usize, bin: u16) -> [u8; 3] {
        let v = self.centre(channel, bin);
        match channel {
            0 => rgb_of_rgy(v, self.mean_g, MID_LUMA),
            1 => rgb_of_rgy(self.mean_r, v, MID_LUMA),
            _ if self.relative_luma => {
                let grey = (v * 128.0).round().clamp(0.0, 255.0) as u8;
                [grey; 3]
            }
            _ => rgb_of_rgy(self.mean_r, self.mean_g, v),
        }
    }

    /// What a bin holds, e.g. `r 0.34–0.38`.
    fn describe(&self, name: &str, channel: usize, bin: u16) -> String {
        let Some(&(lo, hi, bins)) = self.channels.get(channel) else {
            return name.to_string();
        };
        let step = (hi - lo) / f64::from(bins.max(1));
        let a = lo + f64::from(bin) * step;
        let dec = if hi > 10.0 { 0 } else { 2 };
        format!("{name} {a:.dec$}\u{2013}{:.dec$}", a + step)
    }
}

/// One row of the legend: a channel's bins in their colours over its range.
#[derive(Debug, Clone, PartialEq)]
pub struct LegendRow {
    /// `r`, `g`, `Y`, `Yn`, with what it measures.
    pub name: String,
    /// The channel's range as its end labels.
    pub lo: String,
    pub hi: String,
    /// Every bin's colour and whether the spatiogram has points in it.
    pub bins: Vec<([u8; 3], bool)>,
}

/// What the colours of a spatiogram picture mean.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Legend {
    pub rows: Vec<LegendRow>,
}

impl Legend {
    pub fn of(h: &crate::spatiogram::Spatiogram, palette: &Palette) -> Legend {
        let specs = h.scheme().channels();
        let rows = specs
            .iter()
            .enumerate()
            .map(|(c, spec)| {
                let occupied: Vec<u16> = h
                    .channels()
                    .get(c)
                    .map(|ch| ch.bins().iter().map(|b| b.index()).collect())
                    .unwrap_or_default();
                let what = match (c, spec.name) {
                    (0, _) => "red share",
                    (1, _) => "green share",
                    (_, "Yn") => "luma / median",
                    _ => "luma",
                };
                let end = |v: f64| {
                    if spec.hi > 10.0 {
                        format!("{v:.0}")
                    } else {
                        N(v).to_string()
                    }
                };
                LegendRow {
                    name: format!("{} ({what})", spec.name),
                    lo: end(spec.lo),
                    hi: end(spec.hi),
                    bins: (0..spec.bins)
                        .map(|b| (palette.colour(c, b), occupied.contains(&b)))
                        .collect(),
                }
            })
            .collect();
        Legend { rows }
    }
}

const LEGEND_TITLE_H: f64 = 18.0;
const LEGEND_ROW_H: f64 = 17.0;

fn legend_height(legend: Option<&Legend>) -> f64 {
    legend.map_or(0.0, |l| {
        if l.rows.is_empty() {
            0.0
        } else {
            LEGEND_TITLE_H + LEGEND_ROW_H * l.rows.len() as f64 + 6.0
        }
    })
}

/// The legend under the plot: one strip of bins per channel, occupied bins opaque
/// and outlined, with the channel's range at the ends.
fn write_legend(o: &mut String, legend: &Legend, x0: f64, width: f64, y0: f64) {
    if legend.rows.is_empty() {
        return;
    }
    let attrs = r##"class="legend-title" font-size="11" fill="#333333""##;
    text(
        o,
        x0,
        y0 + 12.0,
        attrs,
        "bin colours: the colour each bin stands for (outlined: bins with points)",
    );
    let (name_w, end_w) = (100.0, 28.0);
    let strip_x = x0 + name_w;
    let strip_w = (width - name_w - end_w).max(40.0);
    o.push_str("<g class=\"legend\">\n");
    for (i, row) in legend.rows.iter().enumerate() {
        let y = y0 + LEGEND_TITLE_H + LEGEND_ROW_H * i as f64;
        let label = r##"class="legend-name" font-size="10" dy="0.35em" fill="#333333""##;
        text(o, x0, y + 6.0, label, &row.name);
        let cell = strip_w / row.bins.len().max(1) as f64;
        for (b, (colour, occupied)) in row.bins.iter().enumerate() {
            let (x, op) = (strip_x + b as f64 * cell, if *occupied { 1.0 } else { 0.3 });
            let stroke = if *occupied {
                r##" stroke="#222222" stroke-width="0.6""##
            } else {
                ""
            };
            let _ = writeln!(
                o,
                r#"<rect class="swatch" x="{}" y="{}" width="{}" height="12" fill="{}" fill-opacity="{}"{stroke}/>"#,
                N(x),
                N(y),
                N(cell),
                hex(*colour),
                N(op)
            );
        }
        let end = r##"font-size="9" dy="0.35em" fill="#666666""##;
        text(
            o,
            strip_x - 3.0,
            y + 6.0,
            &format!(r#"{end} text-anchor="end""#),
            &row.lo,
        );
        text(o, strip_x + strip_w + 3.0, y + 6.0, end, &row.hi);
    }
    o.push_str("</g>\n");
}

// ---------------------------------------------------------------------------------------------
// Spatiogram
// ---------------------------------------------------------------------------------------------

/// A blob projected on the picture plane, in world units (m).
struct Shape {
    label: String,
    colour: [u8; 3],
    weight: f64,
    h: f64,
    v: f64,
    /// Semi-axes at `sigma` standard deviations, major first.
    r_major: f64,
    r_minor: f64,
    /// Angle of the major axis from +h toward +v (world, radians).
    angle: f64,
    /// Half extents of the ellipse's bounding box along h and v.
    ext_h: f64,
    ext_v: f64,
    mean: [f64; 3],
}

fn cov_at(c: &[f64; 6], i: usize, j: usize) -> f64 {
    match (i.min(j), i.max(j)) {
        (0, 0) => c[0],
        (0, 1) => c[1],
        (0, 2) => c[2],
        (1, 1) => c[3],
        (1, 2) => c[4],
        _ => c[5],
    }
}

/// Project a blob on axes (ha, va); `None` if anything is non-finite or absurdly large.
fn project(b: &Blob, ha: usize, va: usize, sigma: f64) -> Option<Shape> {
    // A blob with any non-finite number is corrupt, whichever plane is asked for.
    if !b.mean.iter().chain(&b.cov).all(|x| x.is_finite()) {
        return None;
    }
    let (h, v) = (b.mean[ha], b.mean[va]);
    let (a, off, c) = (
        cov_at(&b.cov, ha, ha),
        cov_at(&b.cov, ha, va),
        cov_at(&b.cov, va, va),
    );
    // Eigen-decomposition of [[a, off], [off, c]]; negative variances / non-PSD input are
    // clamped to zero-width rather than rejected (rounding can make a flat blob slightly so).
    let (a, c) = (a.max(0.0), c.max(0.0));
    let mid = 0.5 * (a + c);
    let dev = (0.5 * (a - c)).hypot(off);
    let r_major = sigma * (mid + dev).max(0.0).sqrt();
    let r_minor = sigma * (mid - dev).max(0.0).sqrt();
    let angle = 0.5 * (2.0 * off).atan2(a - c);
    let (cs, sn) = (angle.cos(), angle.sin());
    let ext_h = (r_major * r_major * cs * cs + r_minor * r_minor * sn * sn).sqrt();
    let ext_v = (r_major * r_major * sn * sn + r_minor * r_minor * cs * cs).sqrt();
    let sane = |x: f64| x.is_finite() && x.abs() <= MAX_METRES;
    if !b
        .mean
        .iter()
        .chain(&[r_major, ext_h, ext_v])
        .all(|&x| sane(x))
    {
        return None;
    }
    Some(Shape {
        label: b.label.clone(),
        colour: b.colour,
        weight: if b.weight.is_finite() {
            b.weight.max(0.0)
        } else {
            0.0
        },
        h,
        v,
        r_major,
        r_minor,
        angle,
        ext_h,
        ext_v,
        mean: b.mean,
    })
}

/// World window mapped onto the plot rectangle with one scale for both axes (metres are metres).
struct Frame {
    x0: f64,
    y0: f64,
    pw: f64,
    ph: f64,
    h0: f64,
    h1: f64,
    v0: f64,
    v1: f64,
    scale: f64,
    up: bool,
}

impl Frame {
    fn sx(&self, h: f64) -> f64 {
        self.x0 + (h - self.h0) * self.scale
    }
    /// SVG's y points down: flip when the vertical axis points up the page.
    fn sy(&self, v: f64) -> f64 {
        if self.up {
            self.y0 + (self.v1 - v) * self.scale
        } else {
            self.y0 + (v - self.v0) * self.scale
        }
    }
}

const PLOT_LEFT: f64 = 64.0;
const PLOT_RIGHT: f64 = 18.0;
const PLOT_TOP: f64 = 42.0;
const PLOT_BOTTOM: f64 = 48.0;

fn fit_frame(shapes: &[Shape], w: f64, h: f64, up: bool) -> Frame {
    let (mut h0, mut h1, mut v0, mut v1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for s in shapes {
        h0 = h0.min(s.h - s.ext_h);
        h1 = h1.max(s.h + s.ext_h);
        v0 = v0.min(s.v - s.ext_v);
        v1 = v1.max(s.v + s.ext_v);
    }
    if shapes.is_empty() {
        (h0, h1, v0, v1) = (-1.0, 1.0, -1.0, 1.0);
    }
    let widen = |lo: &mut f64, hi: &mut f64| {
        if *hi - *lo < MIN_SPAN {
            let m = 0.5 * (*lo + *hi);
            (*lo, *hi) = (m - 0.5 * MIN_SPAN, m + 0.5 * MIN_SPAN);
        }
    };
    widen(&mut h0, &mut h1);
    widen(&mut v0, &mut v1);
    let pad = 0.06 * (h1 - h0).max(v1 - v0);
    let (pw, ph) = (w - PLOT_LEFT - PLOT_RIGHT, h - PLOT_TOP - PLOT_BOTTOM);
    let scale = (pw / (h1 - h0 + 2.0 * pad)).min(ph / (v1 - v0 + 2.0 * pad));
    // Grow the window on the slack axis so the axes span the whole plot rectangle.
    let (gh, gv) = (
        0.5 * (pw / scale - (h1 - h0)),
        0.5 * (ph / scale - (v1 - v0)),
    );
    Frame {
        x0: PLOT_LEFT,
        y0: PLOT_TOP,
        pw,
        ph,
        h0: h0 - gh,
        h1: h1 + gh,
        v0: v0 - gv,
        v1: v1 + gv,
        scale,
        up,
    }
}

/// A "nice" tick step (1, 2 or 5 × 10^k) giving about `target` intervals over `span`.
fn nice_step(span: f64, target: f64) -> f64 {
    let raw = span / target.max(1.0);
    let mag = 10f64.powf(raw.log10().floor());
    let m = match raw / mag {
        x if x <= 1.0 => 1.0,
        x if x <= 2.0 => 2.0,
        x if x <= 5.0 => 5.0,
        _ => 10.0,
    };
    m * mag
}

/// Tick values in [lo, hi] at multiples of `step`, with labels at the step's precision.
fn ticks(lo: f64, hi: f64, step: f64) -> Vec<(f64, String)> {
    let dec = if step >= 1.0 {
        0
    } else {
        (-step.log10().floor()) as usize
    };
    let (k0, k1) = (
        (lo / step - 1e-9).ceil() as i64,
        (hi / step + 1e-9).floor() as i64,
    );
    // Integer multiples avoid drift; k = 0 is spelled "0", never "-0".
    (k0..=k1)
        .map(|k| {
            let v = k as f64 * step;
            (v, format!("{:.*}", dec, if k == 0 { 0.0 } else { v }))
        })
        .collect()
}

/// Render a terrain spatiogram projected on `p.plane`, one ellipse per blob.
pub fn spatiogram_svg(p: &SpatiogramPicture) -> String {
    let (w, h) = (
        f64::from(p.width_px.clamp(160, 4096)),
        f64::from(p.height_px.clamp(160, 4096)),
    );
    let sigma = if p.sigma.is_finite() && p.sigma > 0.0 {
        p.sigma.min(10.0)
    } else {
        1.0
    };
    let (ha, va, up, view) = p.plane.axes();
    let mut shapes: Vec<Shape> = p
        .blobs
        .iter()
        .filter_map(|b| project(b, ha, va, sigma))
        .collect();
    let skipped = p.blobs.len() - shapes.len();
    // Big ellipses first so small ones stay visible on top (stable: ties keep input order).
    shapes.sort_by(|a, b| (b.r_major * b.r_minor).total_cmp(&(a.r_major * a.r_minor)));
    let max_w = shapes.iter().map(|s| s.weight).fold(0.0, f64::max);
    let f = fit_frame(&shapes, w, h, up);

    let mut o = String::new();
    open_svg(&mut o, w, h + legend_height(p.legend));

    // Grid, with the landmark-centre axes (the frame's origin) a little darker.
    let tx = ticks(
        f.h0,
        f.h1,
        nice_step(f.h1 - f.h0, (f.pw / 70.0).floor().max(2.0)),
    );
    let ty = ticks(
        f.v0,
        f.v1,
        nice_step(f.v1 - f.v0, (f.ph / 60.0).floor().max(2.0)),
    );
    let grey = |v: f64| {
        if v == 0.0 {
            r##"stroke="#bdbdbd""##
        } else {
            r##"stroke="#ececec""##
        }
    };
    let (right, bottom) = (f.x0 + f.pw, f.y0 + f.ph);
    for (v, _) in &tx {
        line(&mut o, [f.sx(*v), f.y0, f.sx(*v), bottom], grey(*v));
    }
    for (v, _) in &ty {
        line(&mut o, [f.x0, f.sy(*v), right, f.sy(*v)], grey(*v));
    }

    o.push_str("<g stroke-width=\"0.8\">\n");
    for s in &shapes {
        let (cx, cy) = (f.sx(s.h), f.sy(s.v));
        let rx = (s.r_major * f.scale).max(MIN_RADIUS_PX);
        let ry = (s.r_minor * f.scale).max(MIN_RADIUS_PX);
        // World angle is from +h toward +v; with the y flip, +v is up the page, which is a
        // negative (counter-clockwise) rotation in SVG's y-down coordinates.
        let rot = N(if up { -s.angle } else { s.angle }.to_degrees()).to_string();
        let transform = if rot == "0" || rx == ry {
            String::new()
        } else {
            format!(r#" transform="rotate({rot} {} {})""#, N(cx), N(cy))
        };
        let ratio = if max_w > 0.0 { s.weight / max_w } else { 1.0 };
        let (fill, dark) = (
            hex(s.colour),
            hex(s.colour.map(|c| (f64::from(c) * 0.6) as u8)),
        );
        let (cx, cy, rx, ry, op) = (N(cx), N(cy), N(rx), N(ry), N(0.15 + 0.75 * ratio));
        let (wt, [mx, my, mz]) = (N3(s.weight), s.mean.map(N3));
        let what = if s.label.is_empty() {
            String::new()
        } else {
            format!("{}: ", esc(&s.label))
        };
        let _ = writeln!(
            o,
            r#"<ellipse class="blob" cx="{cx}" cy="{cy}" rx="{rx}" ry="{ry}"{transform} fill="{fill}" fill-opacity="{op}" stroke="{dark}"><title>{what}weight {wt}, mean ({mx}, {my}, {mz}) m</title></ellipse>"#
        );
    }
    o.push_str("</g>\n");

    // Frame, outward ticks, tick labels, axis names.
    let stroke = r##"stroke="#333333""##;
    let [x0, y0, pw, ph] = [f.x0, f.y0, f.pw, f.ph].map(N);
    let _ = writeln!(
        o,
        r#"<rect x="{x0}" y="{y0}" width="{pw}" height="{ph}" fill="none" {stroke}/>"#
    );
    for (v, label) in &tx {
        line(&mut o, [f.sx(*v), bottom, f.sx(*v), bottom + 5.0], stroke);
        let attrs = r#"class="xtick" font-size="11" text-anchor="middle""#;
        text(&mut o, f.sx(*v), bottom + 17.0, attrs, label);
    }
    for (v, label) in &ty {
        line(&mut o, [f.x0 - 5.0, f.sy(*v), f.x0, f.sy(*v)], stroke);
        let attrs = r#"class="ytick" font-size="11" dy="0.35em" text-anchor="end""#;
        text(&mut o, f.x0 - 8.0, f.sy(*v), attrs, label);
    }
    let (xc, yc) = (f.x0 + 0.5 * f.pw, f.y0 + 0.5 * f.ph);
    let names = ["x", "y", "z"];
    let mid = r#"font-size="12" text-anchor="middle""#;
    text(
        &mut o,
        xc,
        bottom + 36.0,
        mid,
        &format!("{} (m)", names[ha]),
    );
    let vertical = format!(r#"{mid} transform="rotate(-90 16 {})""#, N(yc));
    text(&mut o, 16.0, yc, &vertical, &format!("{} (m)", names[va]));
    if shapes.is_empty() {
        let attrs = r##"font-size="13" text-anchor="middle" fill="#777777""##;
        text(&mut o, xc, yc, attrs, "no blobs to draw");
    }
    // Counts first: if the caption must be clipped, the view description goes, not the news
    // that blobs were skipped (non-finite or beyond MAX_METRES; see `project`).
    let mut caption = format!("{} blobs", shapes.len());
    if skipped > 0 {
        let _ = write!(caption, ", {skipped} skipped");
    }
    let _ = write!(
        caption,
        " \u{b7} {}\u{3c3} ellipses \u{b7} {view}",
        N(sigma)
    );
    title_and_caption(&mut o, p.title, &caption, f.x0, w);
    if let Some(legend) = p.legend {
        write_legend(&mut o, legend, 10.0, w - 20.0, h);
    }
    o.push_str("</svg>\n");
    o
}

// ---------------------------------------------------------------------------------------------
// Similarity matrix
// ---------------------------------------------------------------------------------------------

/// Matplotlib's viridis sampled at 8 evenly spaced points; interpolated linearly in sRGB
/// (perceptually uniform enough at this density, and identical to what the SVG colour-bar
/// gradient shows between the same stops).
const VIRIDIS: [[u8; 3]; 8] = [
    [0x44, 0x01, 0x54],
    [0x46, 0x32, 0x7e],
    [0x36, 0x5c, 0x8d],
    [0x27, 0x7f, 0x8e],
    [0x1f, 0xa1, 0x87],
    [0x4a, 0xc1, 0x6d],
    [0xa0, 0xda, 0x39],
    [0xfd, 0xe7, 0x25],
];
const NAN_FILL: [u8; 3] = [0xc8, 0xc8, 0xc8];

fn viridis(t: f64) -> [u8; 3] {
    let x = t.clamp(0.0, 1.0) * 7.0;
    let i = (x.floor() as usize).min(6);
    let fr = x - i as f64;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    [0, 1, 2].map(|k| (f64::from(a[k]) + (f64::from(b[k]) - f64::from(a[k])) * fr).round() as u8)
}

/// Black text on light cells, white on dark (Rec. 601 luma of the fill).
fn text_on(bg: [u8; 3]) -> &'static str {
    let y = 0.299 * f64::from(bg[0]) + 0.587 * f64::from(bg[1]) + 0.114 * f64::from(bg[2]);
    if y > 140.0 {
        "#000000"
    } else {
        "#ffffff"
    }
}

/// Render an N×N similarity matrix as a viridis heat map with labels and a colour bar.
pub fn similarity_matrix_svg(p: &MatrixPicture) -> String {
    let mut notes: Vec<String> = Vec::new();
    let rows = p.values.len();
    // Largest top-left square block that the rows actually cover (all of it when well formed).
    let mut n = rows.min(MAX_MATRIX_N + 1);
    while n > 0 && p.values[..n].iter().any(|r| r.len() < n) {
        n -= 1;
    }
    if p.values.iter().any(|r| r.len() != rows) {
        let (lo, hi) = p.values.iter().fold((usize::MAX, 0), |(lo, hi), r| {
            (lo.min(r.len()), hi.max(r.len()))
        });
        notes.push(format!(
            "malformed matrix: {rows} rows of {lo}..{hi} values; showing the top-left {n}\u{d7}{n}"
        ));
    }
    if n > MAX_MATRIX_N {
        notes.push(format!(
            "showing the first {MAX_MATRIX_N} of {rows} landmarks"
        ));
        n = MAX_MATRIX_N;
    }
    if !p.labels.is_empty() && p.labels.len() != rows {
        notes.push(format!(
            "{} labels for {rows} rows; unlabelled ones are numbered",
            p.labels.len()
        ));
    }
    let labels: Vec<String> = (0..n)
        .map(|i| {
            clip(
                p.labels
                    .get(i)
                    .map_or(&format!("#{}", i + 1)[..], |s| s.as_str()),
                MAX_LABEL_CHARS,
            )
        })
        .collect();

    const FS: f64 = 12.0;
    const CHAR_W: f64 = 0.62 * FS; // rough average glyph width of a sans-serif font
    let title = clip(p.title, 120);
    let title_w = 20.0 + title.chars().count() as f64 * 0.62 * 14.0;
    let notes_w = notes
        .iter()
        .map(|s| 20.0 + s.chars().count() as f64 * 0.62 * 11.0)
        .fold(0.0, f64::max);
    let notes_h = 16.0 * notes.len() as f64;
    let mut o = String::new();

    if n == 0 {
        let (w, h) = (title_w.max(notes_w).max(320.0).ceil(), 84.0 + notes_h);
        open_svg(&mut o, w, h);
        let attrs = r##"font-size="14" text-anchor="middle" fill="#777777""##;
        text(&mut o, w / 2.0, 60.0, attrs, "no landmarks");
        write_notes(&mut o, &notes, 84.0);
        title_and_caption(&mut o, &title, "", 10.0, w);
        o.push_str("</svg>\n");
        return o;
    }

    let cell = f64::from(p.cell_px.clamp(8, 160));
    let label_w = labels
        .iter()
        .map(|s| s.chars().count())
        .max()
        .unwrap_or(1)
        .max(1) as f64
        * CHAR_W;
    let diag = label_w * FRAC_1_SQRT_2;
    let (left, top) = ((10.0 + label_w + 8.0).round(), (34.0 + diag + FS).round());
    let grid = n as f64 * cell;
    let bar_h = grid.max(100.0);
    let bar_x = left + grid + 20.0;
    let w = (bar_x + 14.0 + 44.0)
        .max(left + grid - 0.5 * cell + diag + FS + 10.0)
        .max(title_w)
        .max(notes_w)
        .ceil();
    let h = (top + bar_h + 16.0 + notes_h).ceil();
    open_svg(&mut o, w, h);

    // Cells: fill, hover tooltip, and the value when it fits.
    let fs_cell = N((cell * 0.3).min(14.0));
    let _ = writeln!(
        o,
        r#"<g class="cells" font-size="{fs_cell}" text-anchor="middle">"#
    );
    let size = N(cell);
    for (i, row) in p.values[..n].iter().enumerate() {
        for (j, &v) in row[..n].iter().enumerate() {
            let (x, y) = (left + j as f64 * cell, top + i as f64 * cell);
            let (fill, txt) = if v.is_finite() {
                (viridis(v), format!("{:.2}", v.clamp(0.0, 1.0)))
            } else {
                (NAN_FILL, "\u{2013}".to_string())
            };
            let (rx, ry, bg, li, lj) = (N(x), N(y), hex(fill), esc(&labels[i]), esc(&labels[j]));
            let _ = writeln!(
                o,
                r##"<rect class="cell" x="{rx}" y="{ry}" width="{size}" height="{size}" fill="{bg}" stroke="#ffffff" stroke-width="0.5"><title>{li} / {lj}: {txt}</title></rect>"##
            );
            if cell >= 18.0 {
                let attrs = format!(r#"dy="0.35em" fill="{}""#, text_on(fill));
                text(&mut o, x + 0.5 * cell, y + 0.5 * cell, &attrs, &txt);
            }
        }
    }
    o.push_str("</g>\n");

    // Row labels on the left, column labels above at −45° so long names do not collide.
    let _ = writeln!(o, r##"<g font-size="{FS}" fill="#333333">"##);
    for (i, l) in labels.iter().enumerate() {
        let attrs = r#"class="rowlabel" dy="0.35em" text-anchor="end""#;
        text(&mut o, left - 6.0, top + (i as f64 + 0.5) * cell, attrs, l);
    }
    for (j, l) in labels.iter().enumerate() {
        let (x, y) = (left + (j as f64 + 0.5) * cell, top - 6.0);
        let attrs = format!(
            r#"class="collabel" transform="rotate(-45 {} {})""#,
            N(x),
            N(y)
        );
        text(&mut o, x, y, &attrs, l);
    }
    o.push_str("</g>\n");

    // Colour bar 0..1, drawn with the same stops as the cell colour map.
    o.push_str(r#"<defs><linearGradient id="lr-viridis-bar" x1="0" y1="1" x2="0" y2="0">"#);
    for (k, c) in VIRIDIS.iter().enumerate() {
        let _ = write!(
            o,
            r#"<stop offset="{}" stop-color="{}"/>"#,
            N(k as f64 / 7.0),
            hex(*c)
        );
    }
    o.push_str("</linearGradient></defs>\n");
    let (bx, by, bh) = (N(bar_x), N(top), N(bar_h));
    let _ = writeln!(
        o,
        r##"<rect x="{bx}" y="{by}" width="14" height="{bh}" fill="url(#lr-viridis-bar)" stroke="#333333" stroke-width="0.5"/>"##
    );
    for k in 0..=4 {
        let (t, y) = (f64::from(k) / 4.0, top + bar_h * (1.0 - f64::from(k) / 4.0));
        line(
            &mut o,
            [bar_x + 14.0, y, bar_x + 18.0, y],
            r##"stroke="#333333""##,
        );
        let attrs = r##"font-size="10" dy="0.35em" fill="#333333""##;
        text(&mut o, bar_x + 21.0, y, attrs, &format!("{t:.2}"));
    }
    write_notes(&mut o, &notes, top + bar_h + 16.0);
    title_and_caption(&mut o, &title, "", 10.0, w);
    o.push_str("</svg>\n");
    o
}

// ---------------------------------------------------------------------------------------------
// Shared helpers
// ---------------------------------------------------------------------------------------------

/// `<line>` from (x1, y1) to (x2, y2) with extra attributes.
fn line(o: &mut String, [x1, y1, x2, y2]: [f64; 4], attrs: &str) {
    let [x1, y1, x2, y2] = [x1, y1, x2, y2].map(N);
    let _ = writeln!(
        o,
        r#"<line x1="{x1}" y1="{y1}" x2="{x2}" y2="{y2}" {attrs}/>"#
    );
}

/// `<text>` at (x, y); `content` is escaped here, `attrs` is trusted markup.
fn text(o: &mut String, x: f64, y: f64, attrs: &str, content: &str) {
    let _ = writeln!(
        o,
        r#"<text x="{}" y="{}" {attrs}>{}</text>"#,
        N(x),
        N(y),
        esc(content)
    );
}

fn open_svg(o: &mut String, w: f64, h: f64) {
    let (w, h) = (N(w), N(h));
    let _ = writeln!(o, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        o,
        r#"<svg xmlns="http://www.w3.org/2000/svg" version="1.1" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="DejaVu Sans, Arial, Helvetica, sans-serif">"#
    );
    let _ = writeln!(o, r##"<rect width="{w}" height="{h}" fill="#ffffff"/>"##);
}

/// Bold title (clipped to the picture width) and an optional grey caption line under it.
fn title_and_caption(o: &mut String, title: &str, caption: &str, x: f64, w: f64) {
    let fit = ((w - x - 10.0) / (0.62 * 14.0)).max(4.0) as usize;
    let attrs = r##"font-size="14" font-weight="bold" fill="#111111""##;
    text(o, x, 19.0, attrs, &clip(title, fit));
    if !caption.is_empty() {
        let fit = ((w - x - 10.0) / (0.56 * 10.0)).max(4.0) as usize;
        text(
            o,
            x,
            33.0,
            r##"font-size="10" fill="#666666""##,
            &clip(caption, fit),
        );
    }
}

fn write_notes(o: &mut String, notes: &[String], y0: f64) {
    for (k, note) in notes.iter().enumerate() {
        let attrs = r##"class="note" font-size="11" fill="#b00020""##;
        text(o, 10.0, y0 + 12.0 + 16.0 * k as f64, attrs, note);
    }
}

/// Escape text for XML content and attribute values. Characters XML 1.0 forbids even when
/// escaped (C0 controls other than whitespace, U+FFFE/U+FFFF) become U+FFFD; tab/newline/CR
/// become spaces since a label is one line.
fn esc(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for ch in s.chars() {
        match ch {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\t' | '\n' | '\r' => out.push(' '),
            c if (c as u32) < 0x20 || c == '\u{fffe}' || c == '\u{ffff}' => out.push('\u{fffd}'),
            c => out.push(c),
        }
    }
    out
}

/// At most `max` characters (not bytes, so multi-byte labels are cut safely), "…" if cut.
fn clip(s: &str, max: usize) -> String {
    if s.chars().count() <= max {
        s.to_string()
    } else {
        let mut t: String = s.chars().take(max.saturating_sub(1)).collect();
        t.push('\u{2026}');
        t
    }
}

fn hex(c: [u8; 3]) -> String {
    format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2])
}

/// A coordinate printed with at most 2 decimals, trailing zeros trimmed, never "-0" or "NaN".
struct N(f64);
/// Same with 3 decimals (tooltips).
struct N3(f64);

fn trimmed(f: &mut fmt::Formatter, v: f64, dec: usize) -> fmt::Result {
    let v = if v.is_finite() { v } else { 0.0 };
    let s = format!("{v:.dec$}");
    let s = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.')
    } else {
        &s
    };
    f.write_str(if s == "-0" { "0" } else { s })
}

impl fmt::Display for N {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        trimmed(f, self.0, 2)
    }
}

impl fmt::Display for N3 {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        trimmed(f, self.0, 3)
    }
}

/// Every component of every occupied bin as a blob: the colour its bin stands for
/// ([`Palette`]), weight `n_b · α` (the share of the channel's points it stands for).
pub fn spatiogram_blobs(h: &crate::spatiogram::Spatiogram) -> Vec<Blob> {
    let palette = Palette::of(h);
    let specs = h.scheme().channels();
    h.channels()
        .iter()
        .zip(specs)
        .enumerate()
        .flat_map(|(c, (channel, spec))| {
            let palette = &palette;
            channel.bins().iter().flat_map(move |bin| {
                let colour = palette.colour(c, bin.index());
                let label = palette.describe(spec.name, c, bin.index());
                bin.mixture().components().iter().map(move |comp| Blob {
                    label: label.clone(),
                    colour,
                    weight: bin.n() * comp.weight,
                    mean: comp.gaussian.mean_array(),
                    cov: comp.gaussian.cov_upper(),
                })
            })
        })
        .collect()
}

/// A spatiogram's picture on `plane`, with the legend of its bin colours: what the
/// service and the CLI draw.
pub fn spatiogram_picture(title: &str, h: &crate::spatiogram::Spatiogram, plane: Plane) -> String {
    let blobs = spatiogram_blobs(h);
    let legend = Legend::of(h, &Palette::of(h));
    spatiogram_svg(&SpatiogramPicture {
        legend: Some(&legend),
        ..SpatiogramPicture::new(title, &blobs, plane)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Minimal XML well-formedness checker: one root element, balanced and properly nested
    /// tags, quoted unique attributes, no raw `<` in text or values, and only known entity
    /// references. Enough to catch every way string building can go wrong here.
    fn check_xml(s: &str) -> Result<(), String> {
        fn entities(t: &str) -> Result<(), String> {
            let mut rest = t;
            while let Some(k) = rest.find('&') {
                let after = &rest[k + 1..];
                let end = after.find(';').ok_or_else(|| format!("bare & in {t:?}"))?;
                let name = &after[..end];
                let ok = matches!(name, "amp" | "lt" | "gt" | "quot" | "apos")
                    || name
                        .strip_prefix("#x")
                        .is_some_and(|h| !h.is_empty() && h.chars().all(|c| c.is_ascii_hexdigit()))
                    || name
                        .strip_prefix('#')
                        .is_some_and(|d| !d.is_empty() && d.chars().all(|c| c.is_ascii_digit()));
                if !ok {
                    return Err(format!("bad entity &{name};"));
                }
                rest = &after[end + 1..];
            }
            Ok(())
        }
        fn name_len(s: &str) -> usize {
            s.find(|c: char| !(c.is_ascii_alphanumeric() || "_:.-".contains(c)))
                .unwrap_or(s.len())
        }
        let (mut i, mut stack, mut roots) = (0usize, Vec::<&str>::new(), 0);
        while i < s.len() {
            let rest = &s[i..];
            if !rest.starts_with('<') {
                let end = rest.find('<').unwrap_or(rest.len());
                let text = &rest[..end];
                if stack.is_empty() && !text.trim().is_empty() {
                    return Err(format!("text outside the root: {text:?}"));
                }
                entities(text)?;
                i += end;
            } else if rest.starts_with("<?") {
                if roots > 0 || !stack.is_empty() {
                    return Err("processing instruction after the root started".into());
                }
                i += rest.find("?>").ok_or("unterminated <?")? + 2;
            } else if let Some(c) = rest.strip_prefix("<!--") {
                i += 4 + c.find("-->").ok_or("unterminated comment")? + 3;
            } else if let Some(c) = rest.strip_prefix("</") {
                let n = name_len(c);
                let tail = c[n..].trim_start();
                if n == 0 || !tail.starts_with('>') {
                    return Err(format!(
                        "bad end tag near {:?}",
                        &rest[..rest.len().min(30)]
                    ));
                }
                match stack.pop() {
                    Some(open) if open == &c[..n] => {}
                    other => return Err(format!("</{}> closes {other:?}", &c[..n])),
                }
                i = s.len() - tail.len() + 1;
            } else {
                let c = &rest[1..];
                let n = name_len(c);
                if n == 0 || !c.starts_with(|ch: char| ch.is_ascii_alphabetic()) {
                    return Err(format!(
                        "bad start tag near {:?}",
                        &rest[..rest.len().min(30)]
                    ));
                }
                let name = &c[..n];
                let mut a = &c[n..];
                let mut seen = Vec::new();
                let self_closing = loop {
                    let t = a.trim_start();
                    let had_space = t.len() < a.len();
                    if let Some(t) = t.strip_prefix("/>") {
                        a = t;
                        break true;
                    }
                    if let Some(t) = t.strip_prefix('>') {
                        a = t;
                        break false;
                    }
                    let an = name_len(t);
                    if an == 0 || !had_space {
                        return Err(format!(
                            "bad attribute in <{name}> near {:?}",
                            &t[..t.len().min(30)]
                        ));
                    }
                    let key = &t[..an];
                    if seen.contains(&key) {
                        return Err(format!("duplicate attribute {key} in <{name}>"));
                    }
                    seen.push(key);
                    let t = t[an..]
                        .trim_start()
                        .strip_prefix('=')
                        .ok_or(format!("{key} without ="))?
                        .trim_start();
                    let q = t
                        .chars()
                        .next()
                        .filter(|&q| q == '"' || q == '\'')
                        .ok_or(format!("unquoted {key}"))?;
                    let end = t[1..].find(q).ok_or(format!("unterminated {key}"))?;
                    let value = &t[1..1 + end];
                    if value.contains('<') {
                        return Err(format!("< in value of {key}"));
                    }
                    entities(value)?;
                    a = &t[end + 2..];
                };
                if stack.is_empty() {
                    roots += 1;
                    if roots > 1 {
                        return Err("more than one root element".into());
                    }
                }
                if !self_closing {
                    stack.push(name);
                }
                i = s.len() - a.len();
            }
        }
        match (roots, stack.last()) {
            (1, None) => Ok(()),
            (_, Some(open)) => Err(format!("<{open}> never closed")),
            _ => Err("no root element".into()),
        }
    }

    fn assert_svg(s: &str) {
        if let Err(e) = check_xml(s) {
            panic!("not well-formed: {e}\n{s}");
        }
        assert!(s.starts_with("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<svg xmlns=\"http://www.w3.org/2000/svg\" version=\"1.1\" width=\""), "{s}");
        let root = &tags(s, "svg")[0];
        let (w, h) = (attr(root, "width"), attr(root, "height"));
        assert!(w > 0.0 && h > 0.0);
        assert_eq!(
            root.iter().find(|(k, _)| k == "viewBox").unwrap().1,
            format!("0 0 {} {}", N(w), N(h))
        );
        assert!(
            !s.contains("NaN") && !s.contains("inf"),
            "non-finite number leaked"
        );
    }

    type Attrs = Vec<(String, String)>;

    /// Attributes of every `<name ...>` start tag (values kept escaped).
    fn tags(s: &str, name: &str) -> Vec<Attrs> {
        let open = format!("<{name} ");
        s.match_indices(&open)
            .map(|(k, _)| {
                let body = &s[k + open.len()..];
                let body = &body[..body.find('>').unwrap()];
                body.split('"')
                    .collect::<Vec<_>>()
                    .chunks(2)
                    .filter(|c| c.len() == 2)
                    .map(|c| {
                        (
                            c[0].trim().trim_end_matches('=').to_string(),
                            c[1].to_string(),
                        )
                    })
                    .collect()
            })
            .collect()
    }

    fn get<'a>(a: &'a Attrs, key: &str) -> Option<&'a str> {
        a.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str())
    }

    fn attr(a: &Attrs, key: &str) -> f64 {
        get(a, key)
            .unwrap_or_else(|| panic!("no {key} in {a:?}"))
            .parse()
            .unwrap()
    }

    /// (attributes, content) of each `<text ... class="{class}" ...>content</text>`.
    fn texts(s: &str, class: &str) -> Vec<(Attrs, String)> {
        s.match_indices("<text ")
            .map(|(k, _)| {
                let body = &s[k..];
                let (gt, end) = (body.find('>').unwrap(), body.find("</text>").unwrap());
                (
                    tags(&body[..=gt], "text")[0].clone(),
                    body[gt + 1..end].to_string(),
                )
            })
            .filter(|(a, _)| get(a, "class") == Some(class))
            .collect()
    }

    /// Pixels per metre along an axis, read back from the drawn tick labels (signed: negative
    /// means the axis value grows up the page).
    fn tick_scale(s: &str, class: &str, coord: &str) -> f64 {
        let t = texts(s, class);
        assert!(t.len() >= 2, "need two {class} ticks");
        let (a, b) = (&t[0], &t[t.len() - 1]);
        let (va, vb): (f64, f64) = (a.1.parse().unwrap(), b.1.parse().unwrap());
        (attr(&b.0, coord) - attr(&a.0, coord)) / (vb - va)
    }

    fn tick_pos(s: &str, class: &str, coord: &str, label: &str) -> f64 {
        let t = texts(s, class);
        attr(
            &t.iter()
                .find(|(_, l)| l == label)
                .unwrap_or_else(|| panic!("no tick {label}"))
                .0,
            coord,
        )
    }

    fn blob(mean: [f64; 3], cov: [f64; 6]) -> Blob {
        Blob {
            label: String::new(),
            colour: [200, 40, 40],
            weight: 0.5,
            mean,
            cov,
        }
    }

    fn draw(blobs: &[Blob], plane: Plane) -> String {
        let s = spatiogram_svg(&SpatiogramPicture::new("t", blobs, plane));
        assert_svg(&s);
        s
    }

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn checker_rejects_malformed_xml() {
        assert!(check_xml("<a><b/></a>").is_ok());
        assert!(
            check_xml("<?xml version=\"1.0\"?>\n<a x='1' y=\"&lt;\">t &amp; &#8211;</a>\n").is_ok()
        );
        for bad in [
            "<a><b></a></b>",
            "<a>",
            "<a></a><b/>",
            "<a x=1/>",
            "<a x=\"1\" x=\"2\"/>",
            "<a>&</a>",
            "<a x=\"<\"/>",
            "<a>&bogus;</a>",
            "<a x=\"1\"y=\"2\"/>",
            "text<a/>",
            "",
        ] {
            assert!(check_xml(bad).is_err(), "accepted {bad:?}");
        }
    }

    #[test]
    fn every_plane_gives_valid_svg_with_axes_and_title() {
        let b = [blob(
            [0.1, 0.5, -0.2],
            [0.01, 0.002, 0.001, 0.02, 0.0, 0.005],
        )];
        for (plane, h, v) in [
            (Plane::Xy, "x", "y"),
            (Plane::Xz, "x", "z"),
            (Plane::Yz, "z", "y"),
        ] {
            let s = draw(&b, plane);
            assert!(
                s.contains(&format!(">{h} (m)</text>")) && s.contains(&format!(">{v} (m)</text>")),
                "{plane:?}"
            );
            assert_eq!(tags(&s, "ellipse").len(), 1);
            assert!(texts(&s, "xtick").len() >= 2 && texts(&s, "ytick").len() >= 2);
        }
    }

    #[test]
    fn isotropic_gaussian_is_a_circle_of_sigma_times_sd() {
        // sd 0.2 m on every axis; at sigma 1.5 the circle's radius is 0.3 m.
        let b = [blob([0.0, 0.0, 0.0], [0.04, 0.0, 0.0, 0.04, 0.0, 0.04])];
        for plane in [Plane::Xy, Plane::Xz, Plane::Yz] {
            let mut p = SpatiogramPicture::new("iso", &b, plane);
            p.sigma = 1.5;
            let s = spatiogram_svg(&p);
            assert_svg(&s);
            let scale = tick_scale(&s, "xtick", "x");
            let e = &tags(&s, "ellipse")[0];
            assert_eq!(attr(e, "rx"), attr(e, "ry"));
            assert!(
                close(attr(e, "rx"), 0.3 * scale, 0.02),
                "rx {} vs {}",
                attr(e, "rx"),
                0.3 * scale
            );
            assert!(get(e, "transform").is_none());
            // Centred on the origin ticks.
            assert!(close(
                attr(e, "cx"),
                tick_pos(&s, "xtick", "x", "0.0"),
                0.011
            ));
            assert!(close(
                attr(e, "cy"),
                tick_pos(&s, "ytick", "y", "0.0"),
                0.011
            ));
        }
    }

    #[test]
    fn one_scale_for_both_axes_with_y_up_and_z_down_in_top_view() {
        let b = [blob([0.0, 0.0, 0.0], [0.25, 0.0, 0.0, 0.01, 0.0, 0.04])];
        for (plane, sign) in [(Plane::Xy, -1.0), (Plane::Xz, 1.0), (Plane::Yz, -1.0)] {
            let s = draw(&b, plane);
            let (sx, sy) = (tick_scale(&s, "xtick", "x"), tick_scale(&s, "ytick", "y"));
            assert!(sx > 0.0);
            assert!(close(sy, sign * sx, 0.01 * sx), "{plane:?}: {sx} vs {sy}");
        }
    }

    #[test]
    fn projection_takes_the_planes_sub_covariance() {
        // Long in z (sd 0.3), short in x/y (sd 0.1): wide in Yz (z horizontal), tall in Xz.
        let b = [blob([0.0, 0.0, 0.0], [0.01, 0.0, 0.0, 0.01, 0.0, 0.09])];
        let yz = draw(&b, Plane::Yz);
        let e = &tags(&yz, "ellipse")[0];
        let scale = tick_scale(&yz, "xtick", "x");
        assert!(close(attr(e, "rx"), 0.3 * scale, 0.02) && close(attr(e, "ry"), 0.1 * scale, 0.02));
        assert!(get(e, "transform").is_none(), "major axis is horizontal");
        let xz = draw(&b, Plane::Xz);
        let e = &tags(&xz, "ellipse")[0];
        assert!(
            get(e, "transform").unwrap().starts_with("rotate(90 "),
            "major axis vertical: {e:?}"
        );
        let xy = draw(&b, Plane::Xy);
        let e = &tags(&xy, "ellipse")[0];
        assert_eq!(attr(e, "rx"), attr(e, "ry"));
    }

    #[test]
    fn correlation_rotates_with_the_right_sign_after_the_flip() {
        // var 0.04 on both axes, covariance 0.03: eigenvalues 0.07 and 0.01, major axis along
        // the +h/+v diagonal.
        let cases = [
            // Positive xy correlation points up-right: counter-clockwise on screen = -45.
            (Plane::Xy, [0.04, 0.03, 0.0, 0.04, 0.0, 0.01], -45.0),
            (Plane::Xy, [0.04, -0.03, 0.0, 0.04, 0.0, 0.01], 45.0),
            // Top view: z grows down the page, no flip, so +xz correlation is clockwise = +45.
            (Plane::Xz, [0.04, 0.0, 0.03, 0.01, 0.0, 0.04], 45.0),
            // Side view: z right, y up (flipped): +yz correlation is up-right = -45.
            (Plane::Yz, [0.01, 0.0, 0.0, 0.04, 0.03, 0.04], -45.0),
        ];
        for (plane, cov, deg) in cases {
            let s = draw(&[blob([0.0; 3], cov)], plane);
            let e = &tags(&s, "ellipse")[0];
            let scale = tick_scale(&s, "xtick", "x");
            let (cx, cy) = (get(e, "cx").unwrap(), get(e, "cy").unwrap());
            assert_eq!(
                get(e, "transform").unwrap(),
                format!("rotate({deg} {cx} {cy})"),
                "{plane:?}"
            );
            assert!(
                close(attr(e, "rx"), 0.07f64.sqrt() * scale, 0.02),
                "{plane:?}"
            );
            assert!(close(attr(e, "ry"), 0.1 * scale, 0.02), "{plane:?}");
        }
    }

    #[test]
    fn view_box_contains_every_ellipse() {
        let b = [
            blob([5.0, 2.0, 0.0], [0.04, 0.0, 0.0, 0.01, 0.0, 0.01]),
            blob([-3.0, -1.0, 0.0], [0.25, 0.2, 0.0, 0.25, 0.0, 0.01]),
        ];
        let s = draw(&b, Plane::Xy);
        let frame = tags(&s, "rect")
            .into_iter()
            .find(|r| get(r, "fill") == Some("none"))
            .unwrap();
        let (x0, y0) = (attr(&frame, "x"), attr(&frame, "y"));
        let (x1, y1) = (x0 + attr(&frame, "width"), y0 + attr(&frame, "height"));
        for e in tags(&s, "ellipse") {
            let r = attr(&e, "rx").max(attr(&e, "ry"));
            let (cx, cy) = (attr(&e, "cx"), attr(&e, "cy"));
            assert!(
                cx - r >= x0 && cx + r <= x1 && cy - r >= y0 && cy + r <= y1,
                "{e:?}"
            );
        }
    }

    #[test]
    fn degenerate_blobs_never_panic() {
        let nan = f64::NAN;
        let inf = f64::INFINITY;
        let bad = [
            blob([nan, 0.0, 0.0], [0.01; 6]),
            blob([0.0, 0.0, 0.0], [inf, 0.0, 0.0, 0.01, 0.0, 0.01]),
            blob([0.0, 0.0, 0.0], [nan; 6]),
            blob([1e300, 0.0, 0.0], [0.01; 6]),
            blob([0.0, 0.0, 0.0], [1e300, 0.0, 0.0, 1e300, 0.0, 1e300]),
        ];
        let odd = [
            blob([0.2, 0.3, 0.1], [0.0; 6]),                           // a point
            blob([0.0, 0.0, 0.0], [-0.01, 0.0, 0.0, -0.02, 0.0, 0.0]), // negative variances
            blob([0.1, 0.1, 0.1], [0.01, 0.5, 0.5, 0.01, 0.5, 0.01]),  // not PSD
            Blob {
                weight: nan,
                ..blob([0.0; 3], [0.01, 0.0, 0.0, 0.01, 0.0, 0.01])
            },
            Blob {
                weight: -3.0,
                ..blob([0.0; 3], [0.01, 0.0, 0.0, 0.01, 0.0, 0.01])
            },
        ];
        let all: Vec<Blob> = bad.iter().chain(odd.iter()).cloned().collect();
        for plane in [Plane::Xy, Plane::Xz, Plane::Yz] {
            for sigma in [1.0, 0.0, -2.0, nan, inf, 1e9] {
                for (w, h) in [(480, 480), (0, 0), (u32::MAX, 10)] {
                    let p = SpatiogramPicture {
                        title: "odd",
                        blobs: &all,
                        legend: None,
                        plane,
                        sigma,
                        width_px: w,
                        height_px: h,
                    };
                    let s = spatiogram_svg(&p);
                    assert_svg(&s);
                    assert_eq!(tags(&s, "ellipse").len(), odd.len(), "{plane:?} {sigma}");
                    if w == 480 {
                        assert!(s.contains(&format!("{} blobs, {} skipped", odd.len(), bad.len())));
                    }
                    for e in tags(&s, "ellipse") {
                        assert!(attr(&e, "rx") >= MIN_RADIUS_PX && attr(&e, "ry") >= MIN_RADIUS_PX);
                    }
                }
            }
        }
        // A lone point blob still gets a view and a visible dot.
        let s = draw(&odd[..1], Plane::Xy);
        assert_eq!(attr(&tags(&s, "ellipse")[0], "rx"), MIN_RADIUS_PX);
        // Nothing drawable at all.
        let s = draw(&bad, Plane::Xz);
        assert!(s.contains("no blobs to draw"));
        assert!(draw(&[], Plane::Yz).contains("no blobs to draw"));
    }

    #[test]
    fn bigger_ellipses_are_drawn_first_and_opacity_follows_weight() {
        let small = Blob {
            colour: [1, 1, 1],
            weight: 1.0,
            ..blob([0.0; 3], [0.001, 0.0, 0.0, 0.001, 0.0, 0.001])
        };
        let big = Blob {
            colour: [2, 2, 2],
            weight: 0.0,
            ..blob([0.0; 3], [0.1, 0.0, 0.0, 0.1, 0.0, 0.1])
        };
        let mid = Blob {
            colour: [3, 3, 3],
            weight: 0.5,
            ..blob([0.0; 3], [0.01, 0.0, 0.0, 0.01, 0.0, 0.01])
        };
        let s = draw(&[small, big, mid], Plane::Xy);
        let e = tags(&s, "ellipse");
        let fills: Vec<_> = e.iter().map(|a| get(a, "fill").unwrap()).collect();
        assert_eq!(fills, ["#020202", "#030303", "#010101"]);
        let op: Vec<_> = e.iter().map(|a| attr(a, "fill-opacity")).collect();
        assert_eq!(op, [0.15, 0.53, 0.9]);
        assert!(e.iter().all(|a| get(a, "stroke") == Some("#010101")
            || get(a, "stroke").unwrap() == "#000000"
            || get(a, "stroke").unwrap() == "#020202"));
    }

    #[test]
    fn stroke_is_a_darker_shade_of_the_fill() {
        let s = draw(
            &[Blob {
                colour: [200, 100, 50],
                ..blob([0.0; 3], [0.01, 0.0, 0.0, 0.01, 0.0, 0.01])
            }],
            Plane::Xy,
        );
        let e = &tags(&s, "ellipse")[0];
        assert_eq!(
            (get(e, "fill").unwrap(), get(e, "stroke").unwrap()),
            ("#c86432", "#783c1e")
        );
    }

    #[test]
    fn user_text_is_escaped() {
        let nasty = "R1 <script>&amp; \"q\" 'a'\u{1}\u{7}\n";
        let s = spatiogram_svg(&SpatiogramPicture::new(nasty, &[], Plane::Xy));
        assert_svg(&s);
        assert!(
            s.contains("R1 &lt;script&gt;&amp;amp; &quot;q&quot; &apos;a&apos;\u{fffd}\u{fffd} ")
        );
        assert!(!s.contains("<script"));
        let labels = vec![nasty.to_string(), "<&>".to_string()];
        let values = vec![vec![1.0, 0.5], vec![0.5, 1.0]];
        let m = similarity_matrix_svg(&MatrixPicture {
            title: nasty,
            labels: &labels,
            values: &values,
            cell_px: 40,
        });
        assert_svg(&m);
        assert!(!m.contains("<script") && !m.contains("<&>"));
        assert_eq!(texts(&m, "rowlabel")[1].1, "&lt;&amp;&gt;");
        assert_eq!(texts(&m, "collabel")[1].1, "&lt;&amp;&gt;");
        assert_eq!(esc("a&b<c>d\"e'f"), "a&amp;b&lt;c&gt;d&quot;e&apos;f");
    }

    #[test]
    fn long_labels_are_clipped_by_characters() {
        let labels = vec!["é".repeat(40), "x".into()];
        let values = vec![vec![1.0, 0.2], vec![0.2, 1.0]];
        let m = similarity_matrix_svg(&MatrixPicture {
            title: "t",
            labels: &labels,
            values: &values,
            cell_px: 30,
        });
        assert_svg(&m);
        assert_eq!(
            texts(&m, "rowlabel")[0].1,
            format!("{}\u{2026}", "é".repeat(MAX_LABEL_CHARS - 1))
        );
    }

    fn matrix(labels: &[String], values: &[Vec<f64>]) -> String {
        let s = similarity_matrix_svg(&MatrixPicture {
            title: "sim",
            labels,
            values,
            cell_px: 40,
        });
        assert_svg(&s);
        s
    }

    fn cell_texts(s: &str) -> Vec<String> {
        let g = &s[s.find("<g class=\"cells\"").unwrap()..];
        let g = &g[..g.find("</g>").unwrap()];
        g.match_indices("<text ")
            .map(|(k, _)| {
                let t = &g[k..];
                t[t.find('>').unwrap() + 1..t.find("</text>").unwrap()].to_string()
            })
            .collect()
    }

    #[test]
    fn empty_matrix_says_no_landmarks() {
        let s = matrix(&[], &[]);
        assert!(s.contains(">no landmarks</text>"));
        assert!(tags(&s, "rect")
            .iter()
            .all(|r| get(r, "class") != Some("cell")));
        // Rows without values are no landmarks either, but malformed.
        let s = matrix(&[], &[vec![], vec![]]);
        assert!(s.contains(">no landmarks</text>") && s.contains("malformed matrix"));
    }

    #[test]
    fn one_by_one_matrix() {
        let s = matrix(&["only".into()], &[vec![0.421]]);
        assert_eq!(cell_texts(&s), ["0.42"]);
        let cells: Vec<_> = tags(&s, "rect")
            .into_iter()
            .filter(|r| get(r, "class") == Some("cell"))
            .collect();
        assert_eq!(cells.len(), 1);
        assert_eq!(get(&cells[0], "fill"), Some(hex(viridis(0.421)).as_str()));
        assert_eq!(texts(&s, "rowlabel")[0].1, "only");
    }

    #[test]
    fn values_are_clamped_and_non_finite_cells_are_grey_dashes() {
        let v = vec![
            vec![1.7, -0.3, f64::NAN],
            vec![0.5, 1.0, f64::INFINITY],
            vec![0.0, 0.25, 1.0],
        ];
        let s = matrix(&["a".into(), "b".into(), "c".into()], &v);
        assert_eq!(
            cell_texts(&s),
            ["1.00", "0.00", "\u{2013}", "0.50", "1.00", "\u{2013}", "0.00", "0.25", "1.00"]
        );
        let fills: Vec<String> = tags(&s, "rect")
            .iter()
            .filter(|r| get(r, "class") == Some("cell"))
            .map(|r| get(r, "fill").unwrap().to_string())
            .collect();
        assert_eq!(fills[0], "#fde725");
        assert_eq!(fills[1], "#440154");
        assert_eq!(fills[2], hex(NAN_FILL));
        assert_eq!(fills[5], hex(NAN_FILL));
    }

    #[test]
    fn cell_text_contrasts_with_its_background() {
        let s = matrix(&["a".into(), "b".into()], &[vec![1.0, 0.0], vec![0.0, 1.0]]);
        let g = &s[s.find("<g class=\"cells\"").unwrap()..];
        let colours: Vec<_> = tags(g, "text")
            .iter()
            .take(2)
            .map(|t| get(t, "fill").unwrap().to_string())
            .collect();
        assert_eq!(
            colours,
            ["#000000", "#ffffff"],
            "yellow cell gets black text, purple gets white"
        );
    }

    #[test]
    fn malformed_matrix_draws_its_square_part_with_a_note() {
        let ragged = vec![vec![1.0, 0.5, 0.2], vec![0.5, 1.0], vec![0.2, 0.3, 1.0]];
        let s = matrix(&["a".into(), "b".into(), "c".into()], &ragged);
        assert_eq!(cell_texts(&s), ["1.00", "0.50", "0.50", "1.00"]);
        assert!(s.contains("showing the top-left 2\u{d7}2"));
        // Too wide rows: the square part is still all there.
        let wide = vec![vec![1.0, 0.1, 9.0], vec![0.1, 1.0, 9.0]];
        let s = matrix(&[], &wide);
        assert_eq!(cell_texts(&s), ["1.00", "0.10", "0.10", "1.00"]);
        assert_eq!(
            texts(&s, "rowlabel")
                .iter()
                .map(|t| t.1.as_str())
                .collect::<Vec<_>>(),
            ["#1", "#2"]
        );
        // Label count mismatch is noted and filled in.
        let s = matrix(&["a".into()], &[vec![1.0, 0.2], vec![0.2, 1.0]]);
        assert!(s.contains("1 labels for 2 rows"));
        assert_eq!(texts(&s, "collabel")[1].1, "#2");
    }

    #[test]
    fn huge_matrix_is_capped() {
        let n = MAX_MATRIX_N + 5;
        let v = vec![vec![0.5; n]; n];
        let s = similarity_matrix_svg(&MatrixPicture {
            title: "big",
            labels: &[],
            values: &v,
            cell_px: 8,
        });
        assert!(s.contains(&format!(
            "showing the first {MAX_MATRIX_N} of {n} landmarks"
        )));
        assert_eq!(texts(&s, "rowlabel").len(), MAX_MATRIX_N);
        assert!(cell_texts(&s).is_empty(), "8 px cells carry no numbers");
    }

    #[test]
    fn output_is_deterministic() {
        let b: Vec<Blob> = (0..20)
            .map(|i| {
                let t = f64::from(i);
                Blob {
                    label: format!("bin {i}"),
                    colour: [i as u8 * 12, 40, 200],
                    weight: t / 20.0,
                    mean: [t.sin(), t.cos(), 0.1 * t],
                    cov: [0.01 * (1.0 + t), 0.001, 0.0, 0.02, 0.003, 0.01],
                }
            })
            .collect();
        let p = SpatiogramPicture::new("d", &b, Plane::Xz);
        assert_eq!(spatiogram_svg(&p), spatiogram_svg(&p));
        let labels: Vec<String> = (0..5).map(|i| format!("L{i}")).collect();
        let v: Vec<Vec<f64>> = (0..5)
            .map(|i| (0..5).map(|j| 1.0 / (1.0 + f64::from(i + j))).collect())
            .collect();
        let m = MatrixPicture {
            title: "d",
            labels: &labels,
            values: &v,
            cell_px: 30,
        };
        assert_eq!(similarity_matrix_svg(&m), similarity_matrix_svg(&m));
    }

    /// A spatiogram whose every channel has one bin per given (bin, n).
    fn one_gaussian_per_bin(
        scheme: &str,
        bins: [&[(u16, f64)]; 3],
    ) -> crate::spatiogram::Spatiogram {
        let channels: Vec<serde_json::Value> = ["r", "g", if scheme.starts_with("rgYn") { "Yn" } else { "Y" }]
            .iter()
            .zip(bins)
            .map(|(name, bins)| {
                let bins: Vec<serde_json::Value> = bins
                    .iter()
                    .map(|(index, n)| serde_json::json!({"index": index, "n": n, "components": [
                        {"weight": 1.0, "mean": [0.0, 0.5, 0.0], "cov": [0.01, 0.0, 0.0, 0.02, 0.0, 0.01]}]}))
                    .collect();
                serde_json::json!({"name": name, "bins": bins})
            })
            .collect();
        let pb: crate::wire::pb::Spatiogram = serde_json::from_value(
            serde_json::json!({"scheme": scheme, "points": 100, "channels": channels}),
        )
        .unwrap();
        crate::wire::spatiogram_from_pb("s", &pb).unwrap()
    }

    #[test]
    fn rgy_inverts_to_the_colour_it_came_from() {
        for (r, g, b) in [
            (200u8, 30u8, 40u8),
            (20, 60, 220),
            (90, 160, 70),
            (128, 128, 128),
        ] {
            let [cr, cg, y] = crate::spatiogram::rgy_of_rgb(r, g, b);
            assert_eq!(rgb_of_rgy(cr, cg, y), [r, g, b]);
        }
        // too bright to display: toward the grey of its luma, hue and luma kept
        let [r, g, b] = rgb_of_rgy(0.8, 0.1, 200.0);
        assert!(r == 255 && g == b && g < 200, "{:?}", [r, g, b]);
        let luma = 0.299 * f64::from(r) + 0.587 * f64::from(g) + 0.114 * f64::from(b);
        assert!((luma - 200.0).abs() < 1.0, "{luma}");
        // odd input never panics and stays in range
        for (r, g, y) in [
            (f64::NAN, 0.5, 100.0),
            (2.0, 2.0, 1e9),
            (-1.0, -1.0, -5.0),
            (0.0, 0.0, 0.0),
        ] {
            let _ = rgb_of_rgy(r, g, y);
        }
    }

    #[test]
    fn bins_are_drawn_in_the_colour_they_stand_for() {
        // A blue landmark: low r, low g. Every bin, of every channel, draws blue.
        let blue = one_gaussian_per_bin(
            "rgY32",
            [&[(1, 0.6), (2, 0.4)], &[(3, 1.0)], &[(8, 0.7), (20, 0.3)]],
        );
        let blobs = spatiogram_blobs(&blue);
        assert_eq!(blobs.len(), 5);
        for b in &blobs {
            let [r, g, bl] = b.colour;
            assert!(bl > r && bl > g, "{} drawn {:?}", b.label, b.colour);
        }
        // Y bins: the landmark's chromaticity at that luma, darker below brighter
        let y: Vec<[u8; 3]> = blobs[3..].iter().map(|b| b.colour).collect();
        assert!(y[0][0] < y[1][0] && y[0][1] < y[1][1], "{y:?}");
        assert_eq!(blobs[0].label, "r 0.03\u{2013}0.06");
        assert_eq!(blobs[3].label, "Y 64\u{2013}72");
        // a red bin of the r channel is red, a neutral one grey
        let p = Palette::of(&blue);
        let [r, g, b] = p.colour(0, 28);
        assert!(r > 200 && g < 100 && b < 100, "{:?}", [r, g, b]);
        // Relative luma (rgYn): grey levels, the median a mid grey.
        let rel = one_gaussian_per_bin("rgYn10", [&[(2, 1.0)], &[(3, 1.0)], &[(3, 0.5), (9, 0.5)]]);
        let p = Palette::of(&rel);
        let grey = p.colour(2, 3); // 0.75..1.0 of the median
        assert!(
            grey[0] == grey[1] && grey[1] == grey[2] && (100..=128).contains(&grey[0]),
            "{grey:?}"
        );
        assert_eq!(p.colour(2, 9), [255, 255, 255]);
        // out-of-range bins and channels: clamped, never a panic
        assert_eq!(p.colour(0, 500), p.colour(0, 9));
        let _ = p.colour(7, 0);
    }

    #[test]
    fn the_picture_has_a_legend_of_every_bin() {
        let h = one_gaussian_per_bin("rgYn8", [&[(1, 1.0)], &[(2, 1.0)], &[(3, 0.5), (4, 0.5)]]);
        let s = spatiogram_picture("legend", &h, Plane::Xz);
        assert_svg(&s);
        let swatches = tags(&s, "rect")
            .into_iter()
            .filter(|a| get(a, "class") == Some("swatch"))
            .collect::<Vec<_>>();
        assert_eq!(swatches.len(), 3 * 8, "one swatch per bin and channel");
        let outlined = swatches
            .iter()
            .filter(|a| get(a, "stroke").is_some())
            .count();
        assert_eq!(outlined, 4, "the occupied bins");
        let names: Vec<String> = texts(&s, "legend-name")
            .into_iter()
            .map(|(_, t)| t)
            .collect();
        assert_eq!(
            names,
            ["r (red share)", "g (green share)", "Yn (luma / median)"]
        );
        assert!(
            s.contains(">x (m)</text>") && s.contains(">z (m)</text>"),
            "axes in metres"
        );
        // the legend is below the plot: the picture is taller than the plot's 480 px
        let root = &tags(&s, "svg")[0];
        assert!(attr(root, "height") > 480.0);
        assert!(
            s.contains("<title>r 0.12\u{2013}0.25: weight"),
            "tooltips say what a blob is"
        );
    }

    #[test]
    fn nice_ticks() {
        assert_eq!(nice_step(1.0, 10.0), 0.1);
        assert_eq!(nice_step(1.0, 5.0), 0.2);
        assert_eq!(nice_step(2.0, 5.0), 0.5);
        assert_eq!(nice_step(7.0, 7.0), 1.0);
        assert_eq!(nice_step(0.03, 5.0), 0.01);
        let t: Vec<String> = ticks(-0.45, 0.3, 0.2).into_iter().map(|t| t.1).collect();
        assert_eq!(t, ["-0.4", "-0.2", "0.0", "0.2"]);
        let t: Vec<String> = ticks(-1e-12, 2.0, 1.0).into_iter().map(|t| t.1).collect();
        assert_eq!(t, ["0", "1", "2"]);
    }

    #[test]
    fn numbers_are_short_and_finite() {
        let f = |v: f64| N(v).to_string();
        assert_eq!(
            [
                f(1.0),
                f(100.0),
                f(-0.001),
                f(2.345),
                f(0.1),
                f(f64::NAN),
                f(-12.5)
            ],
            ["1", "100", "0", "2.35", "0.1", "0", "-12.5"]
        );
        assert_eq!(N3(0.12345).to_string(), "0.123");
    }

    #[test]
    fn plane_parses_query_values() {
        assert_eq!(Plane::parse("xy"), Some(Plane::Xy));
        assert_eq!(Plane::parse("XZ"), Some(Plane::Xz));
        assert_eq!(Plane::parse("zy"), Some(Plane::Yz));
        assert_eq!(Plane::parse("xx"), None);
    }
}
