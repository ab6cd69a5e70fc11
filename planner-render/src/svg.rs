//! A tiny SVG writer: one document built as a string, attribute values and text escaped,
//! elements written in the order they are drawn.
//!
//! It is written by hand, not with an XML crate, so that every byte of the output is decided
//! here: the golden files compare bytes.

use std::fmt::Write as _;

use crate::format::num;

/// Text as XML character data, safe in element content and in quoted attribute values.
fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for ch in s.chars() {
        match ch {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c => out.push(c),
        }
    }
    out
}

const STYLE: &str = "
text { font-family: 'DejaVu Sans', Helvetica, Arial, sans-serif; font-size: 12px; fill: #222; }
.title { font-size: 17px; font-weight: bold; }
.subtitle { font-size: 13px; fill: #444; }
.small { font-size: 10px; fill: #666; }
.mono { font-family: 'DejaVu Sans Mono', Menlo, Consolas, monospace; font-size: 11.5px; }
.bg { fill: #ffffff; }
.panel { fill: #fbfbfa; stroke: #d6d6d2; stroke-width: 1; }
.plate { fill: #f2f2ef; stroke: #c9c9c4; stroke-width: 1; }
.grid-pin { fill: none; stroke: #9a9a94; stroke-width: 1; }
.face { stroke: #3c3c3c; stroke-width: 1.2; stroke-linejoin: round; }
.ghost { fill: none; stroke: #7a7a7a; stroke-width: 1.3; stroke-dasharray: 4 3; }
.base-face { fill: none; stroke: #7b3294; stroke-width: 2.2; stroke-dasharray: 7 4; }
.edge-arrow { stroke: #7b3294; fill: #7b3294; stroke-width: 2; }
.pin { stroke: #1e1e1e; stroke-width: 1.2; }
.pin-old { fill: none; stroke-width: 1.6; stroke-dasharray: 3 2; }
.reach { stroke-width: 1.6; }
.foot { stroke: #ffffff; stroke-width: 1; }
.centroid { stroke: #111; stroke-width: 1.6; fill: none; }
.move { stroke: #111; fill: #111; stroke-width: 1.4; }
.axis { stroke: #444; stroke-width: 1; fill: none; }
.tick { stroke-width: 1.5; }
.gridline { stroke: #e2e2de; stroke-width: 0.8; }
.slice { stroke-width: 0.8; stroke-linejoin: round; }
.shadow { fill: #d9d9d4; stroke: none; }
.immobilized { fill: #111; stroke: #fff; stroke-width: 1.5; }
.sinusoid { fill: none; stroke: #333; stroke-width: 1.8; }
.jaw-line { stroke: #0072b2; stroke-width: 1.4; }
.jaw-critical { stroke: #d55e00; stroke-width: 1.2; stroke-dasharray: 5 3; }
.range { stroke: #e69f00; stroke-width: 5; stroke-linecap: round; opacity: 0.8; }
.bar { stroke: none; }
.halo { paint-order: stroke; stroke: #ffffff; stroke-width: 3.5px; stroke-linejoin: round; }
";

/// An SVG document being written.
pub(crate) struct Svg {
    out: String,
}

impl Svg {
    pub(crate) fn new(width: f64, height: f64, title: &str) -> Svg {
        let mut out = String::with_capacity(64 * 1024);
        let _ = write!(
            out,
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" \
             viewBox=\"0 0 {w} {h}\">\n<title>{t}</title>\n<style>{STYLE}</style>\n\
             <rect class=\"bg\" x=\"0\" y=\"0\" width=\"{w}\" height=\"{h}\"/>\n",
            w = num(width),
            h = num(height),
            t = escape(title)
        );
        Svg { out }
    }

    /// `<tag a="v" ...>`, or `<tag .../>` when `close` is set. Attribute values are
    /// escaped here, so callers pass plain text.
    pub(crate) fn tag(&mut self, name: &str, attrs: &[(&str, String)], close: bool) {
        self.out.push('<');
        self.out.push_str(name);
        for (k, v) in attrs {
            let _ = write!(self.out, " {k}=\"{}\"", escape(v));
        }
        self.out.push_str(if close { "/>\n" } else { ">\n" });
    }

    pub(crate) fn open(&mut self, name: &str, attrs: &[(&str, String)]) {
        self.tag(name, attrs, false);
    }

    pub(crate) fn close(&mut self, name: &str) {
        let _ = writeln!(self.out, "</{name}>");
    }

    pub(crate) fn group(&mut self, class: &str, id: Option<&str>) {
        let mut attrs = vec![("class", class.to_string())];
        if let Some(id) = id {
            attrs.push(("id", id.to_string()));
        }
        self.open("g", &attrs);
    }

    pub(crate) fn text(&mut self, x: f64, y: f64, class: &str, anchor: &str, content: &str) {
        let _ = writeln!(
            self.out,
            "<text x=\"{}\" y=\"{}\" class=\"{class}\" text-anchor=\"{anchor}\">{}</text>",
            num(x),
            num(y),
            escape(content)
        );
    }

    pub(crate) fn line(&mut self, a: (f64, f64), b: (f64, f64), class: &str, stroke: Option<&str>) {
        let mut attrs = vec![
            ("x1", num(a.0)),
            ("y1", num(a.1)),
            ("x2", num(b.0)),
            ("y2", num(b.1)),
            ("class", class.to_string()),
        ];
        if let Some(s) = stroke {
            attrs.push(("stroke", s.to_string()));
        }
        self.tag("line", &attrs, true);
    }

    pub(crate) fn circle(&mut self, c: (f64, f64), r: f64, class: &str, fill: Option<&str>) {
        let mut attrs = vec![
            ("cx", num(c.0)),
            ("cy", num(c.1)),
            ("r", num(r)),
            ("class", class.to_string()),
        ];
        if let Some(f) = fill {
            attrs.push(("fill", f.to_string()));
        }
        self.tag("circle", &attrs, true);
    }

    pub(crate) fn rect(&mut self, x: f64, y: f64, w: f64, h: f64, class: &str, fill: Option<&str>) {
        let mut attrs = vec![
            ("x", num(x)),
            ("y", num(y)),
            ("width", num(w.max(0.0))),
            ("height", num(h.max(0.0))),
            ("class", class.to_string()),
        ];
        if let Some(f) = fill {
            attrs.push(("fill", f.to_string()));
        }
        self.tag("rect", &attrs, true);
    }

    /// A closed polygon; `extra` adds attributes (fill, data-*).
    pub(crate) fn polygon(&mut self, pts: &[(f64, f64)], class: &str, extra: &[(&str, String)]) {
        let mut attrs = vec![("points", points(pts)), ("class", class.to_string())];
        attrs.extend(extra.iter().cloned());
        self.tag("polygon", &attrs, true);
    }

    pub(crate) fn polyline(&mut self, pts: &[(f64, f64)], class: &str, extra: &[(&str, String)]) {
        let mut attrs = vec![("points", points(pts)), ("class", class.to_string())];
        attrs.extend(extra.iter().cloned());
        self.tag("polyline", &attrs, true);
    }

    /// A line from `a` to `b` with a filled triangular head at `b`, drawn as plain shapes
    /// so that every renderer shows the same head (markers differ between renderers).
    pub(crate) fn arrow(&mut self, a: (f64, f64), b: (f64, f64), class: &str, head: f64) {
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let len = dx.hypot(dy);
        if len < 1e-9 {
            return;
        }
        let (ux, uy) = (dx / len, dy / len);
        let h = head.min(len * 0.6);
        let base = (b.0 - ux * h, b.1 - uy * h);
        self.line(a, base, class, None);
        let w = h * 0.45;
        let left = (base.0 - uy * w, base.1 + ux * w);
        let right = (base.0 + uy * w, base.1 - ux * w);
        self.polygon(&[b, left, right], class, &[]);
    }

    pub(crate) fn finish(mut self) -> String {
        self.out.push_str("</svg>\n");
        self.out
    }
}

fn points(pts: &[(f64, f64)]) -> String {
    let mut s = String::with_capacity(pts.len() * 14);
    for (i, p) in pts.iter().enumerate() {
        if i > 0 {
            s.push(' ');
        }
        let _ = write!(s, "{},{}", num(p.0), num(p.1));
    }
    s
}

/// `a` blended towards `b` by `t` (0 = a, 1 = b), both `#rrggbb`.
pub(crate) fn mix(a: &str, b: &str, t: f64) -> String {
    let parse = |h: &str| {
        let v = u32::from_str_radix(h.trim_start_matches('#'), 16).unwrap_or(0);
        [(v >> 16) & 255, (v >> 8) & 255, v & 255].map(f64::from)
    };
    let (ca, cb) = (parse(a), parse(b));
    let t = t.clamp(0.0, 1.0);
    let c: Vec<u32> = (0..3)
        .map(|i| (ca[i] + (cb[i] - ca[i]) * t).round() as u32)
        .collect();
    format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escape_text() {
        assert_eq!(escape("a<b & \"c\""), "a&lt;b &amp; &quot;c&quot;");
    }
}
