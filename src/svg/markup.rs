//! Writing SVG by hand: escaped text, clipped labels, and numbers printed short
//! and always finite, so every picture is well-formed and deterministic.

use std::fmt::{self, Write as _};

/// `<line>` from (x1, y1) to (x2, y2) with extra attributes.
pub(super) fn line(o: &mut String, [x1, y1, x2, y2]: [f64; 4], attrs: &str) {
    let [x1, y1, x2, y2] = [x1, y1, x2, y2].map(N);
    let _ = writeln!(
        o,
        r#"<line x1="{x1}" y1="{y1}" x2="{x2}" y2="{y2}" {attrs}/>"#
    );
}

/// `<text>` at (x, y); `content` is escaped here, `attrs` is trusted markup.
pub(super) fn text(o: &mut String, x: f64, y: f64, attrs: &str, content: &str) {
    let _ = writeln!(
        o,
        r#"<text x="{}" y="{}" {attrs}>{}</text>"#,
        N(x),
        N(y),
        esc(content)
    );
}

pub(super) fn open_svg(o: &mut String, w: f64, h: f64) {
    let (w, h) = (N(w), N(h));
    let _ = writeln!(o, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        o,
        r#"<svg xmlns="http://www.w3.org/2000/svg" version="1.1" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="DejaVu Sans, Arial, Helvetica, sans-serif">"#
    );
    let _ = writeln!(o, r##"<rect width="{w}" height="{h}" fill="#ffffff"/>"##);
}

/// Bold title (clipped to the picture width) and an optional grey caption line under it.
pub(super) fn title_and_caption(o: &mut String, title: &str, caption: &str, x: f64, w: f64) {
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

pub(super) fn write_notes(o: &mut String, notes: &[String], y0: f64) {
    for (k, note) in notes.iter().enumerate() {
        let attrs = r##"class="note" font-size="11" fill="#b00020""##;
        text(o, 10.0, y0 + 12.0 + 16.0 * k as f64, attrs, note);
    }
}

/// Escape text for XML content and attribute values. Characters XML 1.0 forbids even when
/// escaped (C0 controls other than whitespace, U+FFFE/U+FFFF) become U+FFFD; tab/newline/CR
/// become spaces since a label is one line.
pub(super) fn esc(s: &str) -> String {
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
pub(super) fn clip(s: &str, max: usize) -> String {
    if s.chars().count() <= max {
        s.to_string()
    } else {
        let mut t: String = s.chars().take(max.saturating_sub(1)).collect();
        t.push('\u{2026}');
        t
    }
}

pub(super) fn hex(c: [u8; 3]) -> String {
    format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2])
}

/// A coordinate printed with at most 2 decimals, trailing zeros trimmed, never "-0" or "NaN".
pub(super) struct N(pub(super) f64);
/// Same with 3 decimals (tooltips).
pub(super) struct N3(pub(super) f64);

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

#[cfg(test)]
mod tests {
    use super::*;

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
}
