//! Maps byte offsets and dotted key paths (`crane.max_load_t`, `thrusters[2].diameter_m`) of a
//! TOML document to line and column, so validation errors can point at the offending value.

use crate::error::Position;
use toml::de::{DeTable, DeValue};

/// 1-based line and column of byte offset `offset` in `src`.
pub fn position_of(src: &str, offset: usize) -> Position {
    let offset = offset.min(src.len());
    let before = &src[..offset];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let column = src[line_start..offset].chars().count() + 1;
    Position { line, column }
}

enum Step<'a> {
    Key(&'a str),
    Index(usize),
}

fn parse_path(path: &str) -> Vec<Step<'_>> {
    let mut steps = Vec::new();
    for part in path.split('.') {
        let mut rest = part;
        if let Some(b) = rest.find('[') {
            if b > 0 {
                steps.push(Step::Key(&rest[..b]));
            }
            rest = &rest[b..];
            while let Some(stripped) = rest.strip_prefix('[') {
                let Some(e) = stripped.find(']') else { break };
                if let Ok(i) = stripped[..e].parse() {
                    steps.push(Step::Index(i));
                }
                rest = &stripped[e + 1..];
            }
        } else if !rest.is_empty() {
            steps.push(Step::Key(rest));
        }
    }
    steps
}

/// Position of the value at `path`, or of its deepest existing ancestor, in the TOML text `src`.
/// Returns `None` only when the text does not parse.
pub fn locate_key(src: &str, path: &str) -> Option<Position> {
    let root = DeTable::parse(src).ok()?;
    let mut span = root.span();
    let mut table: Option<&DeTable<'_>> = Some(root.get_ref());
    let mut value: Option<&DeValue<'_>> = None;
    for step in parse_path(path) {
        let next = match (step, table, value) {
            (Step::Key(k), Some(t), _) => t.get(k),
            (Step::Index(i), _, Some(v)) => v.as_array().and_then(|a| a.get(i)),
            _ => None,
        };
        let Some(next) = next else { break };
        span = next.span();
        let v = next.get_ref();
        table = v.as_table();
        value = Some(v);
    }
    Some(position_of(src, span.start))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_nested_keys_and_array_elements() {
        let src = "a = 1\n[b]\nc = 2\nd = [1, 2, 3]\n[[e]]\nf = 1\n[[e]]\nf = 5\n";
        assert_eq!(locate_key(src, "a"), Some(Position { line: 1, column: 5 }));
        assert_eq!(locate_key(src, "b.c"), Some(Position { line: 3, column: 5 }));
        assert_eq!(locate_key(src, "b.d[2]"), Some(Position { line: 4, column: 12 }));
        assert_eq!(locate_key(src, "e[1].f"), Some(Position { line: 8, column: 5 }));
        // A missing key falls back to its parent.
        assert_eq!(locate_key(src, "b.zz").map(|p| p.line), Some(2));
    }
}
