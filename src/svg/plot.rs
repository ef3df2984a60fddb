//! A terrain spatiogram projected on a plane (paper Figs. 1c/d, 2c/d): one
//! ellipse per Gaussian at `sigma` standard deviations, axes in metres with one
//! scale for both, and the legend of its bin colours.

use std::fmt::Write as _;

use super::markup::{esc, hex, line, open_svg, text, title_and_caption, N, N3};
use super::palette::{legend_height, write_legend, Legend, Palette};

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

/// Coordinates (m) beyond this are treated as garbage: such a blob is skipped rather than
/// squashing every other blob into a dot.
const MAX_METRES: f64 = 1.0e6;
/// The view spans at least this much (m) on each axis, so a single point blob still gets axes.
const MIN_SPAN: f64 = 0.1;
/// Smallest ellipse radius drawn (px), so degenerate (zero-variance) blobs stay visible.
const MIN_RADIUS_PX: f64 = 1.0;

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
    use crate::svg::check::{assert_svg, attr, get, tags, texts};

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
    fn plane_parses_query_values() {
        assert_eq!(Plane::parse("xy"), Some(Plane::Xy));
        assert_eq!(Plane::parse("XZ"), Some(Plane::Xz));
        assert_eq!(Plane::parse("zy"), Some(Plane::Yz));
        assert_eq!(Plane::parse("xx"), None);
    }
}
