//! What the colours of a spatiogram picture mean: the colour each bin stands
//! for ([`Palette`]) and the legend of every bin drawn under the plot.

use std::fmt::Write as _;

use super::markup::{hex, text, N};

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
    pub(super) fn describe(&self, name: &str, channel: usize, bin: u16) -> String {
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

pub(super) fn legend_height(legend: Option<&Legend>) -> f64 {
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
pub(super) fn write_legend(o: &mut String, legend: &Legend, x0: f64, width: f64, y0: f64) {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::svg::check::{assert_svg, attr, get, tags, texts};
    use crate::svg::{spatiogram_blobs, spatiogram_picture, Plane};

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
}
