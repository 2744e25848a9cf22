//! Where a TOML error is: the dotted path of the key it is about (`fluid.0.min`), its
//! line and column, and the line itself with the span underlined. toml's own message
//! gives the line but not the key path, which matters for `[[fluid]]` blocks (every one
//! has a `min`) and for `--set`, whose TOML the user never sees.

use std::ops::Range;
use toml::de::{DeTable, DeValue};

struct Node {
    path: String,
    depth: usize,
    key: Range<usize>,
    value: Range<usize>,
}

fn collect_value(v: &DeValue<'_>, path: &str, depth: usize, out: &mut Vec<Node>) {
    match v {
        DeValue::Table(t) => collect_table(t, path, depth, out),
        DeValue::Array(a) => {
            for (i, e) in a.iter().enumerate() {
                let p = join(path, &i.to_string());
                out.push(Node { path: p.clone(), depth: depth + 1, key: e.span(), value: e.span() });
                collect_value(e.get_ref(), &p, depth + 1, out);
            }
        }
        _ => {}
    }
}

fn collect_table(t: &DeTable<'_>, path: &str, depth: usize, out: &mut Vec<Node>) {
    for (k, v) in t.iter() {
        let p = join(path, k.get_ref());
        out.push(Node { path: p.clone(), depth: depth + 1, key: k.span(), value: v.span() });
        collect_value(v.get_ref(), &p, depth + 1, out);
    }
}

fn join(path: &str, seg: &str) -> String {
    if path.is_empty() {
        seg.to_string()
    } else {
        format!("{path}.{seg}")
    }
}

fn contains(outer: &Range<usize>, inner: &Range<usize>) -> bool {
    outer.start <= inner.start && inner.end <= outer.end
}

/// The dotted path of the key `span` is about in `text`: `Some("")` for the top level,
/// None when it cannot tell. Deserialisation errors carry exactly the span of a key or
/// a value; syntax errors fall inside one, or on the line of one.
pub fn path_of(text: &str, span: &Range<usize>) -> Option<String> {
    let (tree, _) = DeTable::parse_recoverable(text);
    let mut nodes = Vec::new();
    collect_table(tree.get_ref(), "", 0, &mut nodes);
    let deepest = |it: &mut dyn Iterator<Item = &Node>| it.max_by_key(|n| n.depth).map(|n| n.path.clone());
    if let Some(p) = deepest(&mut nodes.iter().filter(|n| n.value == *span)) {
        return Some(p);
    }
    if let Some(p) = deepest(&mut nodes.iter().filter(|n| n.key == *span)) {
        return Some(p);
    }
    if span.start == 0 && span.end == 0 || *span == tree.span() {
        return Some(String::new());
    }
    // Inside a key or value: the smallest that holds it.
    let inside = nodes
        .iter()
        .flat_map(|n| [(n, &n.key), (n, &n.value)])
        .filter(|(_, r)| contains(r, span) && !r.is_empty())
        .min_by_key(|(n, r)| (r.len(), usize::MAX - n.depth));
    if let Some((n, _)) = inside {
        return Some(n.path.clone());
    }
    // A syntax error after a key on the same line (`dx = `, `min = [1.0,`).
    let line_start = text[..floor_boundary(text, span.start)].rfind('\n').map_or(0, |i| i + 1);
    nodes.iter().filter(|n| n.key.start >= line_start && n.key.start <= span.start).max_by_key(|n| n.key.start).map(|n| n.path.clone())
}

fn floor_boundary(text: &str, i: usize) -> usize {
    let mut i = i.min(text.len());
    while !text.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// 1-based line and column (in characters) of byte `at`.
pub fn line_col(text: &str, at: usize) -> (usize, usize) {
    let at = floor_boundary(text, at);
    let before = &text[..at];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    (line, text[line_start..at].chars().count() + 1)
}

/// The line holding `span` with the span underlined (control characters shown as `?`).
fn snippet(text: &str, span: &Range<usize>, line: usize, col: usize) -> String {
    let content = text.split('\n').nth(line - 1).unwrap_or("");
    let shown: String = content.trim_end_matches('\r').chars().map(|c| if c.is_control() && c != '\t' { '?' } else { c }).collect();
    let width = text.get(floor_boundary(text, span.start)..floor_boundary(text, span.end)).map_or(1, |s| s.chars().count()).max(1);
    let width = width.min(shown.chars().count().saturating_sub(col - 1).max(1));
    let gutter = " ".repeat(line.to_string().len());
    format!("{gutter} |\n{line} | {shown}\n{gutter} | {}{}", " ".repeat(col - 1), "^".repeat(width))
}

fn what(path: &str) -> String {
    if path.is_empty() {
        "the top level".into()
    } else {
        format!("`{path}`")
    }
}

/// toml's message, made to speak of what the user wrote: a date-time is not a "map",
/// and an enum's message lists its names.
fn message(text: &str, path: Option<&str>, e: &toml::de::Error) -> String {
    let mut m = e.message().trim_end().to_string();
    if let (Some(path), Some(span)) = (path, e.span()) {
        let (tree, _) = DeTable::parse_recoverable(text);
        let mut nodes = Vec::new();
        collect_table(tree.get_ref(), "", 0, &mut nodes);
        let is_datetime = |n: &&Node| {
            n.path == path
                && text.get(n.value.clone()).is_some_and(|v| toml::de::DeValue::parse(v).is_ok_and(|v| v.get_ref().is_datetime()))
        };
        if nodes.iter().any(|n| n.value == span && is_datetime(&n)) {
            m = m.replace("invalid type: map", "invalid type: date-time");
            if m.contains("$__toml_private_datetime") {
                m = "invalid type: date-time, expected a table".into();
            }
        }
        if m == "wanted string or table" {
            if let Some(names) = enum_names(path) {
                m = format!("expected one of {names}");
            }
        }
        if let Some(hinted) = with_suggestion(path, &m) {
            m = hinted;
        }
    }
    m
}

/// The names an enum-valued key takes: the settings registry's choices, and the tags of
/// the arrays of tables (not registered settings: `settings.rs`).
fn enum_names(path: &str) -> Option<String> {
    let quoted = |c: &[&str]| c.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", ");
    // An element of a list setting (`tank.walls.0`) takes the list's words.
    let key = path.rsplit_once('.').filter(|(_, index)| index.parse::<usize>().is_ok()).map_or(path, |(list, _)| list);
    if let Some(setting) = super::settings::get(key) {
        return match setting.allowed {
            super::settings::Allowed::Choices(c) | super::settings::Allowed::ListOf(c) => Some(quoted(c)),
            _ => None,
        };
    }
    let segs: Vec<&str> = path.split('.').collect();
    let last = *segs.last()?;
    let parent = if segs.len() >= 2 { segs[segs.len() - 2] } else { "" };
    match (parent, last) {
        ("initial", "kind") => Some(quoted(&["rest", "hydrostatic", "uniform", "elliptic-drop"])),
        (_, "shape") => Some(quoted(&["box", "circle"])),
        _ => None,
    }
}

/// toml's "unknown field `gravty`, expected one of ..." with "(did you mean `gravity`?)"
/// after the name, the nearest key in the registry.
fn with_suggestion(path: &str, message: &str) -> Option<String> {
    let rest = message.strip_prefix("unknown field `")?;
    let name = &rest[..rest.find('`')?];
    let near = super::settings::nearest(path)?;
    let said = format!("unknown field `{name}`");
    Some(message.replacen(&said, &format!("{said} (did you mean `{near}`?)"), 1))
}

/// A parse or type error in a scene file: where (key path, line, column), what, and
/// the line itself.
pub fn describe(text: &str, e: &toml::de::Error) -> String {
    if text.trim_start_matches('\u{feff}').trim().is_empty() {
        return "the file is empty: a scene needs at least `name`, `dx`, a [time] table with `end` and `output_every`, and one [[fluid]] block"
            .into();
    }
    let Some(span) = e.span() else { return message(text, None, e) };
    let path = path_of(text, &span);
    let message = message(text, path.as_deref(), e);
    if span == (0..0) && path.as_deref() == Some("") {
        // A missing top-level key: no line to point at.
        return format!("the top level: {message}");
    }
    let (line, col) = line_col(text, span.start);
    let at = match &path {
        Some(p) => format!("{}, ", what(p)),
        None => {
            // A syntax error outside any key the parser kept (a duplicate key, say): quote it.
            let quoted = text.get(span.clone()).filter(|s| !s.trim().is_empty() && s.len() <= 64 && !s.contains('\n'));
            quoted.map(|s| format!("`{}`, ", s.trim())).unwrap_or_default()
        }
    };
    format!("{at}line {line}, column {col}: {message}\n{}", snippet(text, &span, line, col))
}

/// The same for TOML generated from `--set` overrides: the key path only (the user
/// never saw the lines), or None when the error has no place.
pub fn describe_generated(text: &str, e: &toml::de::Error) -> (Option<String>, String) {
    let path = e.span().and_then(|span| path_of(text, &span));
    let message = message(text, path.as_deref(), e);
    match path {
        Some(p) => (Some(p.clone()), format!("{}: {message}", what(&p))),
        None => (None, message),
    }
}
