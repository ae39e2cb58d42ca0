//! Reading CommonRoad XML elements with errors that name the element and its position.

use roxmltree::{Document, Node};

use crate::error::InputError;

pub(super) type Res<T> = Result<T, InputError>;

/// A parsed document and the file it came from.
pub(super) struct Xml<'a, 'input> {
    pub file: &'a str,
    pub doc: &'a Document<'input>,
}

impl<'a, 'input> Xml<'a, 'input> {
    /// An error at an element: its path from the root and its position.
    pub fn err(&self, node: Node, message: impl Into<String>) -> InputError {
        let p = self.doc.text_pos_at(node.range().start);
        InputError {
            file: self.file.into(),
            position: Some((p.row as usize, p.col as usize)),
            field: element_path(node),
            message: message.into(),
        }
    }

    pub fn child<'n>(&self, node: Node<'n, 'input>, tag: &str) -> Option<Node<'n, 'input>> {
        node.children().find(|c| c.has_tag_name(tag))
    }

    pub fn children<'n>(&self, node: Node<'n, 'input>, tag: &'n str) -> impl Iterator<Item = Node<'n, 'input>> + 'n {
        node.children().filter(move |c| c.has_tag_name(tag))
    }

    pub fn req<'n>(&self, node: Node<'n, 'input>, tag: &str) -> Res<Node<'n, 'input>> {
        self.child(node, tag).ok_or_else(|| self.err(node, format!("expected a <{tag}> element")))
    }

    pub fn number(&self, node: Node) -> Res<f64> {
        let t = node.text().unwrap_or("").trim();
        match t.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(self.err(node, format!("expected a finite number, found `{t}`"))),
        }
    }

    pub fn num_child(&self, node: Node, tag: &str) -> Res<f64> {
        self.number(self.req(node, tag)?)
    }

    pub fn attr_id(&self, node: Node) -> Res<String> {
        let id = node.attribute("id").ok_or_else(|| self.err(node, "expected an id attribute"))?;
        if id.trim().is_empty() {
            return Err(self.err(node, "expected a non-empty id attribute"));
        }
        Ok(id.trim().to_string())
    }

    /// `<tag><exact>v</exact></tag>` or an interval `<tag><intervalStart/><intervalEnd/></tag>`,
    /// as its bounds; absent = None.
    pub fn interval(&self, node: Node, tag: &str) -> Res<Option<[f64; 2]>> {
        let Some(n) = self.child(node, tag) else { return Ok(None) };
        if let Some(e) = self.child(n, "exact") {
            let v = self.number(e)?;
            return Ok(Some([v, v]));
        }
        if self.child(n, "intervalStart").is_none() && n.text().is_some_and(|t| !t.trim().is_empty()) {
            // A bare value (seen in hand-made files).
            let v = self.number(n)?;
            return Ok(Some([v, v]));
        }
        let (a, b) = (self.num_child(n, "intervalStart")?, self.num_child(n, "intervalEnd")?);
        if a > b {
            return Err(self.err(n, format!("expected intervalStart <= intervalEnd, found {a} > {b}")));
        }
        Ok(Some([a, b]))
    }

    /// A state value: exact, or the middle of its interval.
    pub fn value(&self, node: Node, tag: &str) -> Res<Option<f64>> {
        Ok(self.interval(node, tag)?.map(|[a, b]| 0.5 * (a + b)))
    }

    /// A required state value.
    pub fn req_value(&self, node: Node, tag: &str) -> Res<f64> {
        self.value(node, tag)?.ok_or_else(|| self.err(node, format!("expected a <{tag}> element")))
    }

    pub fn point(&self, node: Node) -> Res<[f64; 2]> {
        Ok([self.num_child(node, "x")?, self.num_child(node, "y")?])
    }

    /// A shape's placement: its `<center>` (default the origin) and `<orientation>` (default 0).
    pub fn placement(&self, shape: Node) -> Res<([f64; 2], f64)> {
        let c = match self.child(shape, "center") {
            Some(c) => self.point(c)?,
            None => [0.0, 0.0],
        };
        let rot = match self.child(shape, "orientation") {
            Some(r) => self.number(r)?,
            None => 0.0,
        };
        Ok((c, rot))
    }

    pub fn points(&self, node: Node) -> Res<Vec<[f64; 2]>> {
        self.children(node, "point").map(|p| self.point(p)).collect()
    }

    /// A time step (an integer; an interval is taken at its start).
    pub fn time_step(&self, node: Node) -> Res<i64> {
        let t = self.req(node, "time")?;
        let [a, _] = self.interval(node, "time")?.ok_or_else(|| self.err(t, "expected a time step"))?;
        if a.fract() != 0.0 || a.abs() > 1e9 {
            return Err(self.err(t, format!("expected an integer time step, found {a}")));
        }
        Ok(a as i64)
    }
}

/// `<lanelet id="31">/<leftBound>`-style path of an element below the root.
pub(super) fn element_path(node: Node) -> String {
    let mut parts: Vec<String> = node
        .ancestors()
        .filter(|n| n.is_element() && n.parent().is_some_and(|p| p.is_element()))
        .map(|n| match n.attribute("id") {
            Some(id) => format!("<{} id=\"{id}\">", n.tag_name().name()),
            None => format!("<{}>", n.tag_name().name()),
        })
        .collect();
    if parts.is_empty() {
        parts.push(format!("<{}>", node.tag_name().name()));
    }
    parts.reverse();
    parts.join("/")
}

/// The deepest element nesting in XML text, counted on its tags (comments, CDATA and processing
/// instructions skipped), to refuse documents too deep to walk before parsing them.
pub(super) fn nesting_depth(text: &str) -> usize {
    let b = text.as_bytes();
    let (mut depth, mut max, mut i) = (0usize, 0usize, 0usize);
    while let Some(off) = b[i..].iter().position(|&c| c == b'<') {
        i += off;
        let rest = &b[i..];
        let skip_to = |pat: &[u8]| rest.windows(pat.len()).position(|w| w == pat).map(|p| p + pat.len());
        let len = if rest.starts_with(b"<!--") {
            skip_to(b"-->")
        } else if rest.starts_with(b"<![CDATA[") {
            skip_to(b"]]>")
        } else {
            rest.iter().position(|&c| c == b'>').map(|p| p + 1)
        };
        let Some(len) = len else { break };
        let tag = &rest[..len];
        if tag.starts_with(b"</") {
            depth = depth.saturating_sub(1);
        } else if !(tag.starts_with(b"<?") || tag.starts_with(b"<!") || tag.ends_with(b"/>")) {
            depth += 1;
            max = max.max(depth);
        }
        i += len;
    }
    max
}
