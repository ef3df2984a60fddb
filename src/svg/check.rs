//! The tests' reading of a picture: a small XML well-formedness checker and
//! attribute and text lookups.

use super::markup::N;

/// Minimal XML well-formedness checker: one root element, balanced and properly nested
/// tags, quoted unique attributes, no raw `<` in text or values, and only known entity
/// references. Enough to catch every way string building can go wrong here.
pub(super) fn check_xml(s: &str) -> Result<(), String> {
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

pub(super) fn assert_svg(s: &str) {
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

pub(super) type Attrs = Vec<(String, String)>;

/// Attributes of every `<name ...>` start tag (values kept escaped).
pub(super) fn tags(s: &str, name: &str) -> Vec<Attrs> {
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

pub(super) fn get<'a>(a: &'a Attrs, key: &str) -> Option<&'a str> {
    a.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str())
}

pub(super) fn attr(a: &Attrs, key: &str) -> f64 {
    get(a, key)
        .unwrap_or_else(|| panic!("no {key} in {a:?}"))
        .parse()
        .unwrap()
}

/// (attributes, content) of each `<text ... class="{class}" ...>content</text>`.
pub(super) fn texts(s: &str, class: &str) -> Vec<(Attrs, String)> {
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

mod tests {
    use super::*;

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
}
