//! A landmark similarity matrix as a viridis heat map (paper Figs. 6–8), with
//! labels, a colour bar, and notes for what it could not draw.

use std::f64::consts::FRAC_1_SQRT_2;
use std::fmt::Write as _;

use super::markup::{clip, esc, hex, line, open_svg, text, title_and_caption, write_notes, N};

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

const MAX_LABEL_CHARS: usize = 24;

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::svg::check::{assert_svg, get, tags, texts};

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
}
