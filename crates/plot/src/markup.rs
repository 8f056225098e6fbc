//! Subscripts in labels: `F_{hx}` in a label is drawn as F with a lowered, smaller "hx".
//!
//! plotters writes a label as one SVG `<text>` (escaped). A label's `_{…}` becomes two
//! private-use marker characters around the subscript ([`to_markers`]); after the SVG is
//! written, [`subscripts_to_svg`] turns each marked run into a `<tspan>` lowered by
//! `dy` (which every SVG renderer supports, unlike `baseline-shift`) and the text after
//! it into a `<tspan>` raised back (a space after a subscript becomes a `dx` shift:
//! librsvg drops a space that starts a `<tspan>`).

/// Starts a subscript in a label given to plotters.
pub const SUB_START: char = '\u{E000}';
/// Ends a subscript.
pub const SUB_END: char = '\u{E001}';

/// `_{…}` → marker, text, marker.
pub fn to_markers(label: &str) -> String {
    let mut out = String::with_capacity(label.len());
    let mut rest = label;
    while let Some(i) = rest.find("_{") {
        let (head, tail) = rest.split_at(i);
        out.push_str(head);
        let body = tail.get(2..).unwrap_or("");
        match body.find('}') {
            Some(j) => {
                out.push(SUB_START);
                out.push_str(body.get(..j).unwrap_or(""));
                out.push(SUB_END);
                rest = body.get(j + 1..).unwrap_or("");
            }
            None => {
                out.push_str(tail);
                rest = "";
            }
        }
    }
    out.push_str(rest);
    out
}

/// Characters a label shows (markup left out; a subscript counts ¾).
pub fn visible_len(label: &str) -> usize {
    let m = to_markers(label);
    let mut n = 0.0f64;
    let mut sub = false;
    for c in m.chars() {
        match c {
            SUB_START => sub = true,
            SUB_END => sub = false,
            // combining marks (the dot of θ̇) take no width
            '\u{0300}'..='\u{036F}' => {}
            _ => n += if sub { 0.75 } else { 1.0 },
        }
    }
    n.ceil() as usize
}

/// Split `text` at spaces into lines of at most `width` visible characters (a longer
/// word gets a line of its own).
pub fn wrap(text: &str, width: usize) -> Vec<String> {
    let mut lines = Vec::new();
    let mut line = String::new();
    for word in text.split(' ') {
        let would = visible_len(&line) + usize::from(!line.is_empty()) + visible_len(word);
        if !line.is_empty() && would > width {
            lines.push(std::mem::take(&mut line));
        }
        if !line.is_empty() {
            line.push(' ');
        }
        line.push_str(word);
    }
    if !line.is_empty() {
        lines.push(line);
    }
    lines
}

/// `e` in superscript digits: −3 → "⁻³".
pub fn superscript(e: i32) -> String {
    const DIGITS: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    let mut s = String::new();
    if e < 0 {
        s.push('⁻');
    }
    for d in e.unsigned_abs().to_string().bytes() {
        s.push(
            DIGITS
                .get(usize::from(d.wrapping_sub(b'0')))
                .copied()
                .unwrap_or('?'),
        );
    }
    s
}

/// A number's shortest text with its exponent as a power of ten: `-1e-6` → `−10⁻⁶`,
/// `2.5e7` → `2.5·10⁷`, `0.01` → `0.01`.
pub fn sci(text: &str) -> String {
    let Some((m, e)) = text.split_once('e') else {
        return text.replace('-', "−");
    };
    let p = e.parse::<i32>().map_or_else(|_| e.to_string(), superscript);
    match m {
        "1" => format!("10{p}"),
        "-1" => format!("−10{p}"),
        _ => format!("{}·10{p}", m.replace('-', "−")),
    }
}

/// Turn the markers in an SVG's text into `<tspan>`s: the subscript lowered by 0.3 of
/// its (¾-size) em, the text after it raised by as much.
pub fn subscripts_to_svg(svg: &str) -> String {
    const OPEN: &str = r#"<tspan dy="0.3em" font-size="75%">"#;
    const BACK: &str = r#"</tspan><tspan dy="-0.225em">"#;
    const BACK_SPACED: &str = r#"</tspan><tspan dy="-0.225em" dx="0.3em">"#;
    let mut out = String::with_capacity(svg.len() + 256);
    let mut raised = false;
    let mut rest = svg;
    while let Some(i) = rest.find([SUB_START, SUB_END, '<']) {
        let (head, tail) = rest.split_at(i);
        out.push_str(head);
        let mut chars = tail.chars();
        match chars.next() {
            Some(SUB_START) => {
                if raised {
                    out.push_str("</tspan>");
                    raised = false;
                }
                out.push_str(OPEN);
            }
            Some(SUB_END) => {
                // a space that starts a tspan is dropped by some renderers (librsvg):
                // it becomes a shift instead
                if chars.as_str().starts_with(' ') {
                    out.push_str(BACK_SPACED);
                    chars.next();
                } else {
                    out.push_str(BACK);
                }
                raised = true;
            }
            _ => {
                if raised && tail.starts_with("</text>") {
                    out.push_str("</tspan>");
                    raised = false;
                }
                out.push('<');
            }
        }
        rest = chars.as_str();
    }
    out.push_str(rest);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn powers_of_ten() {
        assert_eq!(sci("-1e-6"), "−10⁻⁶");
        assert_eq!(sci("2.5e7"), "2.5·10⁷");
        assert_eq!(sci("1e0"), "10⁰");
        assert_eq!(sci("0.01"), "0.01");
        assert_eq!(sci("-0.5"), "−0.5");
    }

    #[test]
    fn subscripts_become_tspans() {
        let m = to_markers("F_{hx} and τ′_{vec2} [N]");
        assert_eq!(m, "F\u{E000}hx\u{E001} and τ′\u{E000}vec2\u{E001} [N]");
        let svg = format!("<svg><text x=\"1\">\n{m}\n</text><text>plain</text></svg>");
        let out = subscripts_to_svg(&svg);
        assert_eq!(
            out,
            "<svg><text x=\"1\">\nF<tspan dy=\"0.3em\" font-size=\"75%\">hx</tspan><tspan dy=\"-0.225em\" dx=\"0.3em\">and τ′</tspan><tspan dy=\"0.3em\" font-size=\"75%\">vec2</tspan><tspan dy=\"-0.225em\" dx=\"0.3em\">[N]\n</tspan></text><text>plain</text></svg>"
        );
        assert_eq!(visible_len("F_{hx}"), 3);
        assert_eq!(visible_len("θ̇"), 1);
        assert_eq!(to_markers("a_{b"), "a_{b");
    }

    #[test]
    fn wrapping_and_powers() {
        assert_eq!(wrap("aa bb cc", 5), vec!["aa bb", "cc"]);
        assert_eq!(superscript(-6), "⁻⁶");
        assert_eq!(superscript(3), "³");
    }
}
