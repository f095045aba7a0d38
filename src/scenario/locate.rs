//! Finding where a field sits in RON source text, so that validation errors
//! can name a line and column even though serde does not keep spans.

use crate::error::Position;

/// Locate a dotted field path such as `contact.restitution` or
/// `forcing[1].amplitude` in RON source. The first key is a field of the
/// file's top-level struct (a key of the same name nested deeper, inside a
/// zone or a comment, is not it); each later key is searched among the
/// direct children of the previous one's value; `name[k]` skips to the
/// k-th element of a list. Returns a position without line/column when the
/// field is absent (its default was used).
pub fn locate_field(src: &str, path: &str) -> Position {
    let bytes = src.as_bytes();
    let mut from = root_start(bytes);
    let mut last = None;
    for part in path.split('.') {
        let (key, index) = match part.find('[') {
            Some(b) => (
                &part[..b],
                part[b + 1..part.len() - 1].parse::<usize>().ok(),
            ),
            None => (part, None),
        };
        match find_key(src, key, from, true) {
            Some(p) => {
                from = p + key.len();
                last = Some(p);
            }
            None => return Position::default(),
        }
        if let Some(k) = index {
            match nth_list_item(bytes, from, k) {
                Some(p) => {
                    from = p;
                    last = Some(p);
                }
                None => return Position::default(),
            }
        }
    }
    last.map(|p| to_pos(bytes, p)).unwrap_or_default()
}

/// Offset where the top-level value starts: after leading whitespace,
/// comments and `#![enable(…)]` attributes (whose brackets are not the
/// struct's).
fn root_start(b: &[u8]) -> usize {
    let mut i = 0;
    while i < b.len() {
        if b[i].is_ascii_whitespace() {
            i += 1;
        } else if b[i..].starts_with(b"//") {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
        } else if b[i..].starts_with(b"/*") {
            i += 2;
            while i + 1 < b.len() && !(b[i] == b'*' && b[i + 1] == b'/') {
                i += 1;
            }
            i += 2;
        } else if b[i..].starts_with(b"#!") {
            while i < b.len() && b[i] != b']' {
                i += 1;
            }
            i += 1;
        } else {
            break;
        }
    }
    i.min(b.len())
}

fn is_ident(c: u8) -> bool {
    c.is_ascii_alphanumeric() || c == b'_'
}

/// Offset of `key` used as a field name (`key` followed by `:`) at or after
/// `from`, skipping comments and strings. When `nested`, only direct children
/// of the value that follows `from` are considered: the search stops at the
/// closing bracket of that value.
fn find_key(src: &str, key: &str, from: usize, nested: bool) -> Option<usize> {
    let b = src.as_bytes();
    let mut i = from;
    // depth relative to the start; the parent's own bracket is depth 1
    let mut depth = 0i32;
    let mut opened = !nested;
    while i < b.len() {
        match b[i] {
            b'(' | b'[' | b'{' => {
                depth += 1;
                opened = true;
                i += 1;
            }
            b')' | b']' | b'}' => {
                depth -= 1;
                if nested && depth <= 0 {
                    return None;
                }
                i += 1;
            }
            b'/' if i + 1 < b.len() && b[i + 1] == b'/' => {
                while i < b.len() && b[i] != b'\n' {
                    i += 1;
                }
            }
            b'/' if i + 1 < b.len() && b[i + 1] == b'*' => {
                i += 2;
                while i + 1 < b.len() && !(b[i] == b'*' && b[i + 1] == b'/') {
                    i += 1;
                }
                i += 2;
            }
            b'"' => {
                i += 1;
                while i < b.len() && b[i] != b'"' {
                    if b[i] == b'\\' {
                        i += 1;
                    }
                    i += 1;
                }
                i += 1;
            }
            _ => {
                let here = !nested || (opened && depth == 1);
                if here
                    && src[i..].starts_with(key)
                    && (i == 0 || !is_ident(b[i - 1]))
                    && b.get(i + key.len()).is_none_or(|c| !is_ident(*c))
                {
                    let mut j = i + key.len();
                    while j < b.len() && (b[j] == b' ' || b[j] == b'\t') {
                        j += 1;
                    }
                    if b.get(j) == Some(&b':') {
                        return Some(i);
                    }
                }
                i += 1;
            }
        }
    }
    None
}

/// Offset of the k-th top-level element of the list opening after `from`.
fn nth_list_item(b: &[u8], from: usize, k: usize) -> Option<usize> {
    let mut i = from;
    while i < b.len() && b[i] != b'[' {
        i += 1;
    }
    i += 1;
    let mut depth = 0i32;
    let mut item = 0usize;
    let mut at_start = true;
    while i < b.len() {
        let c = b[i];
        if at_start && !c.is_ascii_whitespace() {
            if item == k {
                return Some(i);
            }
            at_start = false;
        }
        match c {
            b'(' | b'[' | b'{' => depth += 1,
            b')' | b'}' => depth -= 1,
            b']' => {
                if depth == 0 {
                    return None;
                }
                depth -= 1
            }
            b',' if depth == 0 => {
                item += 1;
                at_start = true;
            }
            b'/' if b.get(i + 1) == Some(&b'/') => {
                while i < b.len() && b[i] != b'\n' {
                    i += 1;
                }
            }
            _ => {}
        }
        i += 1;
    }
    None
}

fn to_pos(b: &[u8], off: usize) -> Position {
    let mut line = 1;
    let mut col = 1;
    for &c in &b[..off] {
        if c == b'\n' {
            line += 1;
            col = 1;
        } else {
            col += 1;
        }
    }
    Position {
        line: Some(line),
        col: Some(col),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn finds_nested_fields() {
        let src = "(\n  contact: (\n    stiffness: 1e4,\n    restitution: 1.2,\n  ),\n  forcing: [ Zone(amplitude: 1.0), Zone(amplitude: 2.0) ],\n)";
        let p = locate_field(src, "contact.restitution");
        assert_eq!((p.line, p.col), (Some(4), Some(5)));
        let p = locate_field(src, "forcing[1].amplitude");
        assert_eq!(p.line, Some(6));
        assert_eq!(p.col, Some(41));
        assert_eq!(locate_field(src, "contact.friction"), Position::default());
    }

    /// A top-level key is not found nested in another field or a comment
    /// (a fuzzed file with `observables` spliced into a zone located
    /// `observables[2]` inside the zone, found nothing there, and lost its
    /// position); attributes before the struct are skipped.
    #[test]
    fn top_level_keys_are_the_structs_own() {
        let src = "#![enable(implicit_some)]\n// observables: none here\n(\n  forcing: [Zone(observables: [A, B])],\n  observables: [\n    A(every: 1),\n    B(every: 2),\n    C(bin_width: 1.0),\n  ],\n)";
        let p = locate_field(src, "observables[2].bin_width");
        assert_eq!((p.line, p.col), (Some(8), Some(7)));
        let p = locate_field(src, "observables[0]");
        assert_eq!((p.line, p.col), (Some(6), Some(5)));
        assert_eq!(
            locate_field(src, "forcing[0].amplitude"),
            Position::default()
        );
        let p = locate_field(src, "forcing[0].observables");
        assert_eq!(p.line, Some(4));
    }
}
