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
//!
//! Rooms: `palette` (the colour a bin stands for, and the legend), `plot` (the
//! projected spatiogram), `matrix` (the similarity heat map), `markup` (the
//! escaped, short-number SVG writing both pictures share).

mod markup;
mod matrix;
mod palette;
mod plot;

#[cfg(test)]
mod check;

pub use matrix::{similarity_matrix_svg, MatrixPicture, MAX_MATRIX_N};
pub use palette::{rgb_of_rgy, Legend, LegendRow, Palette};
pub use plot::{
    spatiogram_blobs, spatiogram_picture, spatiogram_svg, Blob, Plane, SpatiogramPicture,
};

#[cfg(test)]
mod tests {
    use super::*;
    use check::{assert_svg, texts};
    use markup::esc;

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
}
