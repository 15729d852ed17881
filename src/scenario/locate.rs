//! Find where a setting sits in a RON source, so that a semantic error (a negative density,
//! say) can name the line and column as a syntax error does.

pub use crate::problem::{Key, Path};

/// 1-based line and column of the value at `path`, or of the deepest part of it that the
/// source spells out.
pub fn locate(src: &str, path: &Path) -> Option<(usize, usize)> {
    (0..=path.0.len()).rev().find_map(|len| {
        let mut c = Cursor {
            s: src.as_bytes(),
            pos: 0,
        };
        c.find(&path.0[..len]).map(|pos| line_col(src, pos))
    })
}

fn line_col(src: &str, pos: usize) -> (usize, usize) {
    let before = &src[..pos];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

struct Cursor<'a> {
    s: &'a [u8],
    pos: usize,
}

impl Cursor<'_> {
    fn peek(&self) -> Option<u8> {
        self.s.get(self.pos).copied()
    }

    fn skip_ws(&mut self) {
        loop {
            match (self.peek(), self.s.get(self.pos + 1)) {
                (Some(b' ' | b'\t' | b'\n' | b'\r'), _) => self.pos += 1,
                (Some(b'/'), Some(b'/')) => {
                    while self.peek().is_some_and(|c| c != b'\n') {
                        self.pos += 1;
                    }
                }
                (Some(b'/'), Some(b'*')) => {
                    self.pos += 2;
                    while self.pos < self.s.len() && !self.s[self.pos..].starts_with(b"*/") {
                        self.pos += 1;
                    }
                    self.pos = (self.pos + 2).min(self.s.len());
                }
                _ => return,
            }
        }
    }

    fn ident(&mut self) -> &[u8] {
        let start = self.pos;
        while self
            .peek()
            .is_some_and(|c| c.is_ascii_alphanumeric() || c == b'_')
        {
            self.pos += 1;
        }
        &self.s[start..self.pos]
    }

    /// Skip one value, stopping before the `,` or closing bracket that ends it.
    fn skip_value(&mut self) {
        let mut depth = 0usize;
        while let Some(c) = self.peek() {
            match c {
                b'(' | b'[' | b'{' => depth += 1,
                b')' | b']' | b'}' => {
                    if depth == 0 {
                        return;
                    }
                    depth -= 1;
                }
                b',' if depth == 0 => return,
                b'"' => {
                    self.pos += 1;
                    while let Some(c) = self.peek() {
                        self.pos += 1;
                        match c {
                            b'\\' => self.pos += 1,
                            b'"' => break,
                            _ => {}
                        }
                    }
                    continue;
                }
                b'/' if matches!(self.s.get(self.pos + 1), Some(b'/' | b'*')) => {
                    self.skip_ws();
                    continue;
                }
                _ => {}
            }
            self.pos += 1;
        }
    }

    /// Skip `n` comma-separated elements.
    fn skip_elements(&mut self, n: usize) -> Option<()> {
        for _ in 0..n {
            self.skip_ws();
            if matches!(self.peek(), Some(b')' | b']') | None) {
                return None;
            }
            self.skip_value();
            self.skip_ws();
            if self.peek() != Some(b',') {
                return None;
            }
            self.pos += 1;
        }
        self.skip_ws();
        (!matches!(self.peek(), Some(b')' | b']') | None)).then_some(())
    }

    fn find(&mut self, path: &[Key]) -> Option<usize> {
        self.skip_ws();
        let Some(key) = path.first() else {
            return Some(self.pos);
        };
        match self.peek()? {
            b'[' => {
                self.pos += 1;
                let Key::Index(i) = key else { return None };
                self.skip_elements(*i)?;
                self.find(&path[1..])
            }
            b'(' => {
                self.pos += 1;
                self.in_parens(path)
            }
            c if c.is_ascii_alphabetic() || c == b'_' => {
                self.ident();
                self.skip_ws();
                if self.peek() != Some(b'(') {
                    return None;
                }
                self.pos += 1;
                self.in_parens(path)
            }
            _ => None,
        }
    }

    /// Inside `( ... )`: named fields, or a tuple (descended into for a field path, as
    /// `Some(...)` and newtype variants wrap their content).
    fn in_parens(&mut self, path: &[Key]) -> Option<usize> {
        self.skip_ws();
        let save = self.pos;
        let first = self.ident().to_vec();
        self.skip_ws();
        let is_struct = !first.is_empty() && self.peek() == Some(b':');
        self.pos = save;
        if !is_struct {
            return match path[0] {
                Key::Index(i) => {
                    self.skip_elements(i)?;
                    self.find(&path[1..])
                }
                Key::Field(_) => self.find(path),
            };
        }
        let Key::Field(want) = path[0] else {
            return None;
        };
        loop {
            self.skip_ws();
            let name = self.ident().to_vec();
            if name.is_empty() {
                return None;
            }
            self.skip_ws();
            if self.peek() != Some(b':') {
                return None;
            }
            self.pos += 1;
            if name == want.as_bytes() {
                return self.find(&path[1..]);
            }
            self.skip_ws();
            self.skip_value();
            self.skip_ws();
            if self.peek() != Some(b',') {
                return None;
            }
            self.pos += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SRC: &str = "Scenario(\n  name: \"t\", // a comment, with (brackets\n  regions: [\n    (shape: Box(min: [0.0], max: [1.0]), state: (density: 1.0)),\n    (shape: Box(min: [1.0], max: [2.0]), state: (density: -3.0)),\n  ],\n  verify: Some(Riemann(left: (density: 2.0))),\n)";

    #[test]
    fn finds_nested_fields_and_list_items() {
        let p = Path::default()
            .field("regions")
            .index(1)
            .field("state")
            .field("density");
        assert_eq!(p.to_string(), "regions[1].state.density");
        assert_eq!(locate(SRC, &p), Some((5, 59)));
        let q = Path::default()
            .field("regions")
            .index(0)
            .field("shape")
            .field("max");
        assert_eq!(locate(SRC, &q), Some((4, 34)));
    }

    #[test]
    fn looks_through_some_and_variants() {
        let p = Path::default()
            .field("verify")
            .field("left")
            .field("density");
        assert_eq!(locate(SRC, &p), Some((7, 40)));
    }

    #[test]
    fn falls_back_to_the_deepest_part_present() {
        let p = Path::default().field("hydro").field("eta");
        assert_eq!(locate(SRC, &p), Some((1, 1)));
        let q = Path::default().field("regions").index(7);
        assert_eq!(locate(SRC, &q), Some((3, 12)));
    }
}
