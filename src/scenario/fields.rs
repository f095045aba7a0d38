//! The one way to override fields of a scenario, used by sweeps, figures
//! and the study: fields named by their dotted path (`walls.speed`,
//! `forcing[1].amplitude`, `observables[2].mu_c`), values as RON text
//! ([`ron_value`] of a typed value), set in order on the scenario rendered
//! with every default filled in ([`crate::LoadedScenario::resolved_ron`],
//! so every field of the format is present and can be set, defaulted or
//! not): the span of the field's value is found and the new value spliced
//! in, the text parsed and rendered again; [`set_fields`] then validates
//! the result like a scenario file.

use super::{LoadedScenario, Scenario, ron_options};
use crate::error::{GrainsError, Position};
use serde::Serialize;
use std::ops::Range;

/// Why one field could not be set.
#[derive(Debug, Clone, PartialEq)]
pub enum SetError {
    /// The path does not exist in the scenario (what exists there).
    Path(String),
    /// The value does not fit the field's type (the parser's message).
    Type(String),
}

impl SetError {
    /// The message of a [`GrainsError::Invalid`] on the field set to `value`.
    pub fn message(&self, value: &str) -> String {
        match self {
            SetError::Path(m) => format!("unknown field: {m}"),
            SetError::Type(m) => format!("the value `{value}` does not fit this field: {m}"),
        }
    }
}

/// The RON of a scenario with every default filled in (the text a field
/// is set in, and a run folder's `scenario.ron`).
pub fn render(s: &Scenario) -> String {
    ron_options()
        .to_string_pretty(s, ron::ser::PrettyConfig::default())
        .expect("a scenario always serialises")
}

/// [`render`] with the fields a resolved scenario leaves out at their
/// defaults (the walls' profile fields) written too: the text that
/// assignments are spliced into, where every field must be found.
pub fn render_every_field(s: &Scenario) -> String {
    super::types::with_every_field(|| render(s))
}

/// The RON text of a value, as [`render`] writes it: the value of an
/// assignment built from a typed value (a number, `None`, a name, a list
/// of observables…).
pub fn ron_value<T: Serialize + ?Sized>(v: &T) -> String {
    ron_options()
        .to_string(v)
        .expect("a scenario value always serialises")
}

/// Splice `value` into the resolved scenario text `text` at `field`, parse,
/// and render again (so that the next assignment finds every field filled
/// in).
pub fn set_field(text: &str, field: &str, value: &str) -> Result<String, SetError> {
    Ok(render_every_field(&parse_set(text, field, value)?))
}

fn parse_set(text: &str, field: &str, value: &str) -> Result<Scenario, SetError> {
    let t = replace_value(text, field, value).map_err(SetError::Path)?;
    ron_options()
        .from_str(&t)
        .map_err(|e| SetError::Type(e.code.to_string()))
}

/// The scenario `base` with the fields `assignments` (dotted path, RON
/// value) set in order (later assignments win), not validated: for a
/// caller that needs the derived numbers of an intermediate scenario.
/// An error names the assignment that failed.
pub fn with_fields<S: AsRef<str>>(
    base: &Scenario,
    assignments: &[(S, S)],
) -> Result<Scenario, (usize, SetError)> {
    let mut s = base.clone();
    let mut text = render_every_field(base);
    for (k, (field, value)) in assignments.iter().enumerate() {
        s = parse_set(&text, field.as_ref(), value.as_ref()).map_err(|e| (k, e))?;
        text = render_every_field(&s);
    }
    Ok(s)
}

/// Set fields of a scenario by dotted path, values as RON text, in order
/// (later assignments win); the result is validated like a scenario file
/// named `origin`. Errors name the field; they carry no file position (a
/// sweep file positions them itself).
pub fn set_fields<S: AsRef<str>>(
    base: &LoadedScenario,
    assignments: &[(S, S)],
    origin: &str,
) -> Result<LoadedScenario, GrainsError> {
    let s = with_fields(&base.scenario, assignments).map_err(|(k, e)| {
        let (field, value) = &assignments[k];
        GrainsError::Invalid {
            origin: origin.to_string(),
            field: field.as_ref().to_string(),
            position: Position::default(),
            message: e.message(value.as_ref()),
        }
    })?;
    LoadedScenario::from_str(&render(&s), origin)
}

/// A command-line assignment `FIELD=VALUE` (`--set run.strain=2.0`): the
/// dotted field path and the RON value, split at the first `=`.
pub fn parse_assignment(s: &str) -> Result<(String, String), String> {
    match s.split_once('=') {
        Some((f, v)) if !f.trim().is_empty() && !v.trim().is_empty() => {
            Ok((f.trim().to_string(), v.trim().to_string()))
        }
        _ => Err(format!(
            "`{s}`: give FIELD=VALUE, a dotted field path and a RON value, e.g. run.strain=2.0"
        )),
    }
}

/// One step of a field path.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Seg {
    /// A struct field or map key.
    Key(String),
    /// An element of a list (or of a tuple).
    Index(usize),
}

/// Split `a.b[2].c` into its steps; an error message for a malformed path.
pub fn parse_path(path: &str) -> Result<Vec<Seg>, String> {
    let bad = |why: &str| {
        format!(
            "malformed field path `{path}` ({why}); expected e.g. `walls.speed` or `forcing[1].amplitude`"
        )
    };
    let b = path.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    let mut need_key = true;
    while i < b.len() {
        match b[i] {
            b'[' => {
                if out.is_empty() {
                    return Err(bad("an index needs a field before it"));
                }
                let close = path[i..]
                    .find(']')
                    .map(|k| i + k)
                    .ok_or_else(|| bad("`[` without `]`"))?;
                let n = path[i + 1..close]
                    .trim()
                    .parse::<usize>()
                    .map_err(|_| bad("the index must be a number >= 0"))?;
                out.push(Seg::Index(n));
                i = close + 1;
                need_key = false;
            }
            b'.' => {
                if need_key {
                    return Err(bad("empty field name"));
                }
                need_key = true;
                i += 1;
            }
            c if c.is_ascii_alphabetic() || c == b'_' => {
                if !need_key {
                    return Err(bad("a `.` must separate field names"));
                }
                let start = i;
                while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_') {
                    i += 1;
                }
                out.push(Seg::Key(path[start..i].to_string()));
                need_key = false;
            }
            _ => return Err(bad("unexpected character")),
        }
    }
    if out.is_empty() || need_key {
        return Err(bad("empty field name"));
    }
    Ok(out)
}

/// One entry of a bracketed RON value: an optional key and the value's span.
struct Entry {
    key: Option<String>,
    value: Range<usize>,
}

fn trim(s: &[u8], mut r: Range<usize>) -> Range<usize> {
    while r.start < r.end && s[r.start].is_ascii_whitespace() {
        r.start += 1;
    }
    while r.end > r.start && s[r.end - 1].is_ascii_whitespace() {
        r.end -= 1;
    }
    r
}

/// Index just past the string or char literal that starts at `i`.
fn skip_literal(s: &[u8], mut i: usize) -> usize {
    let q = s[i];
    i += 1;
    while i < s.len() && s[i] != q {
        if s[i] == b'\\' {
            i += 1;
        }
        i += 1;
    }
    i + 1
}

/// Index just past the comment that starts at `i` (`//` or `/* */`), or `i`
/// if none starts there.
fn skip_comment(s: &[u8], i: usize) -> usize {
    match (s.get(i), s.get(i + 1)) {
        (Some(b'/'), Some(b'/')) => {
            let mut j = i;
            while j < s.len() && s[j] != b'\n' {
                j += 1;
            }
            j
        }
        (Some(b'/'), Some(b'*')) => {
            let mut j = i + 2;
            while j + 1 < s.len() && !(s[j] == b'*' && s[j + 1] == b'/') {
                j += 1;
            }
            (j + 2).min(s.len())
        }
        _ => i,
    }
}

/// The top-level entries of the bracket opening at `open`.
fn children(s: &[u8], open: usize) -> Result<Vec<Entry>, String> {
    let mut out = Vec::new();
    let mut i = open + 1;
    let mut depth = 0usize;
    let mut start = i;
    let mut colon: Option<usize> = None;
    let mut push = |start: usize, end: usize, colon: Option<usize>| {
        let whole = trim(s, start..end);
        if whole.is_empty() {
            return;
        }
        match colon {
            Some(c) => {
                // the key is the last token before the colon (comments may precede it)
                let mut k = trim(s, start..c);
                let mut j = k.start;
                while j < k.end {
                    let after = skip_comment(s, j);
                    if after > j {
                        k.start = after;
                        j = after;
                    } else {
                        j += 1;
                    }
                }
                let k = trim(s, k);
                let key = String::from_utf8_lossy(&s[k]).trim_matches('"').to_string();
                out.push(Entry {
                    key: Some(key),
                    value: trim(s, c + 1..end),
                });
            }
            None => out.push(Entry {
                key: None,
                value: whole,
            }),
        }
    };
    while i < s.len() {
        match s[i] {
            b'"' | b'\'' => {
                i = skip_literal(s, i);
                continue;
            }
            b'/' if matches!(s.get(i + 1), Some(b'/') | Some(b'*')) => {
                i = skip_comment(s, i);
                continue;
            }
            b'(' | b'[' | b'{' => depth += 1,
            b')' | b']' | b'}' => {
                if depth == 0 {
                    push(start, i, colon);
                    return Ok(out);
                }
                depth -= 1;
            }
            b',' if depth == 0 => {
                push(start, i, colon);
                start = i + 1;
                colon = None;
            }
            b':' if depth == 0 && colon.is_none() => colon = Some(i),
            _ => {}
        }
        i += 1;
    }
    Err("unbalanced brackets".into())
}

/// The bracket a value opens (`(`, `[` or `{`, after an optional struct or
/// variant name) and its offset; `None` for a plain value.
fn opening(s: &[u8], r: &Range<usize>) -> Option<(u8, usize)> {
    let mut i = r.start;
    while i < r.end && (s[i].is_ascii_alphanumeric() || s[i] == b'_') {
        i += 1;
    }
    while i < r.end && s[i].is_ascii_whitespace() {
        i += 1;
    }
    match s.get(i) {
        Some(&c @ (b'(' | b'[' | b'{')) if i < r.end => Some((c, i)),
        _ => None,
    }
}

fn snippet(src: &str, r: &Range<usize>) -> String {
    let t: String = src[r.clone()]
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ");
    if t.chars().count() > 40 {
        format!("{}…", t.chars().take(40).collect::<String>())
    } else {
        t
    }
}

/// The byte span of the value of the field `path` in `src`, or a message
/// saying which step of the path does not exist (and what exists there).
pub fn value_span(src: &str, path: &str) -> Result<Range<usize>, String> {
    let segs = parse_path(path)?;
    let s = src.as_bytes();
    let mut cur = trim(s, 0..s.len());
    let mut walked = String::new();
    for seg in segs {
        let what = if walked.is_empty() {
            "the scenario".to_string()
        } else {
            format!("`{walked}`")
        };
        let open = opening(s, &cur);
        match &seg {
            Seg::Key(k) => {
                let Some((b, at)) = open.filter(|(b, _)| *b != b'[') else {
                    return Err(if open.is_some() {
                        format!("{what} is a list: select an element, e.g. `{walked}[0].{k}`")
                    } else {
                        format!(
                            "{what} is the plain value `{}`: it has no field `{k}`",
                            snippet(src, &cur)
                        )
                    });
                };
                let entries = children(s, at)?;
                match entries
                    .iter()
                    .find(|e| e.key.as_deref() == Some(k.as_str()))
                {
                    Some(e) => cur = e.value.clone(),
                    None => {
                        let keys: Vec<String> =
                            entries.iter().filter_map(|e| e.key.clone()).collect();
                        return Err(if keys.is_empty() || b == b'{' && keys.is_empty() {
                            format!("{what} (`{}`) has no field `{k}`", snippet(src, &cur))
                        } else {
                            format!(
                                "{what} has no field `{k}` (its fields: {})",
                                keys.join(", ")
                            )
                        });
                    }
                }
                if !walked.is_empty() {
                    walked.push('.');
                }
                walked.push_str(k);
            }
            Seg::Index(n) => {
                let Some((_, at)) = open.filter(|(b, _)| *b == b'[' || *b == b'(') else {
                    return Err(format!(
                        "{what} is `{}`, not a list: it has no element [{n}]",
                        snippet(src, &cur)
                    ));
                };
                let entries = children(s, at)?;
                if entries.iter().any(|e| e.key.is_some()) {
                    return Err(format!(
                        "{what} is a struct, not a list: it has no element [{n}]"
                    ));
                }
                match entries.get(*n) {
                    Some(e) => cur = e.value.clone(),
                    None => {
                        return Err(format!(
                            "{what} has {} element{}: index [{n}] is out of range",
                            entries.len(),
                            if entries.len() == 1 { "" } else { "s" }
                        ));
                    }
                }
                walked.push_str(&format!("[{n}]"));
            }
        }
    }
    Ok(cur)
}

/// `src` with the value of the field `path` replaced by `value`.
pub fn replace_value(src: &str, path: &str, value: &str) -> Result<String, String> {
    let r = value_span(src, path)?;
    let mut out = String::with_capacity(src.len() + value.len());
    out.push_str(&src[..r.start]);
    out.push_str(value);
    out.push_str(&src[r.end..]);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    const SRC: &str = "(\n    name: \"a:b, (c)\",\n    walls: (\n        speed: 0.5,\n        pressure_steps: [],\n    ),\n    forcing: [\n        BufferLayers(amplitude: 0.25, thickness: 5.0),\n        MicroRheometer(\n            amplitude: 0.08, // comment, with: colon\n            half_height: 5.0,\n        ),\n    ],\n    mu_c: None,\n    params: {\"k\": 1},\n)";

    #[test]
    fn spans() {
        let at = |p: &str| &SRC[value_span(SRC, p).unwrap()];
        assert_eq!(at("name"), "\"a:b, (c)\"");
        assert_eq!(at("walls.speed"), "0.5");
        assert_eq!(at("walls.pressure_steps"), "[]");
        assert_eq!(at("forcing[1].amplitude"), "0.08");
        assert_eq!(at("forcing[1].half_height"), "5.0");
        assert_eq!(
            at("forcing[0]"),
            "BufferLayers(amplitude: 0.25, thickness: 5.0)"
        );
        assert_eq!(at("mu_c"), "None");
        assert_eq!(at("params.k"), "1");
    }

    #[test]
    fn errors_say_what_exists() {
        let e = value_span(SRC, "walls.sped").unwrap_err();
        assert!(
            e.contains("no field `sped`") && e.contains("speed, pressure_steps"),
            "{e}"
        );
        let e = value_span(SRC, "forcing[2].amplitude").unwrap_err();
        assert!(e.contains("2 elements"), "{e}");
        let e = value_span(SRC, "walls.speed.x").unwrap_err();
        assert!(e.contains("plain value `0.5`"), "{e}");
        let e = value_span(SRC, "forcing.amplitude").unwrap_err();
        assert!(e.contains("is a list"), "{e}");
        assert!(parse_path("walls..speed").is_err());
        assert!(parse_path("[1]").is_err());
        assert!(parse_path("forcing[x]").is_err());
        assert!(parse_path("").is_err());
    }

    #[test]
    fn replaces() {
        let t = replace_value(SRC, "forcing[1].amplitude", "0.3").unwrap();
        assert!(t.contains("amplitude: 0.3, // comment"));
        assert_eq!(&t[value_span(&t, "forcing[1].half_height").unwrap()], "5.0");
    }
}
