//! A RON value from the command line, read into the JSON view `--set` edits: `1.5`, `"text"`,
//! `true`, `[1, 2]`, `(a: 1, b: 2)` (a struct: an object), `(1, 2)` (a tuple: a list),
//! `Variant` (a string), `Variant(a: 1)` and `Variant(1)` (externally tagged, as serde writes
//! enums), `Some(x)` (as `x`) and `None` (as `null`). Non-finite numbers have no JSON form and
//! are refused with a message saying so.

use serde_json::{Map, Number, Value};

/// Parse `text` as one RON value.
pub fn parse(text: &str) -> Result<Value, String> {
    let mut p = Parser {
        s: text.as_bytes(),
        pos: 0,
    };
    let v = p.value()?;
    p.skip_ws();
    if p.pos != p.s.len() {
        return Err(format!("unexpected `{}` after the value", p.rest()));
    }
    Ok(v)
}

struct Parser<'a> {
    s: &'a [u8],
    pos: usize,
}

impl Parser<'_> {
    fn rest(&self) -> String {
        String::from_utf8_lossy(&self.s[self.pos..])
            .chars()
            .take(20)
            .collect()
    }

    fn skip_ws(&mut self) {
        while self.s.get(self.pos).is_some_and(u8::is_ascii_whitespace) {
            self.pos += 1;
        }
    }

    fn peek(&mut self) -> Option<u8> {
        self.skip_ws();
        self.s.get(self.pos).copied()
    }

    fn eat(&mut self, c: u8) -> bool {
        if self.peek() == Some(c) {
            self.pos += 1;
            true
        } else {
            false
        }
    }

    fn word(&mut self) -> String {
        let start = self.pos;
        while self
            .s
            .get(self.pos)
            .is_some_and(|c| c.is_ascii_alphanumeric() || *c == b'_')
        {
            self.pos += 1;
        }
        String::from_utf8_lossy(&self.s[start..self.pos]).into_owned()
    }

    fn value(&mut self) -> Result<Value, String> {
        match self.peek() {
            None => Err("a value is missing".into()),
            Some(b'"') => self.string().map(Value::String),
            Some(b'[') => {
                self.pos += 1;
                self.items(b']').map(Value::Array)
            }
            Some(b'(') => {
                self.pos += 1;
                self.group()
            }
            Some(c) if c.is_ascii_digit() || c == b'-' || c == b'+' || c == b'.' => self.number(),
            Some(c) if c.is_ascii_alphabetic() || c == b'_' => {
                let word = self.word();
                match word.as_str() {
                    "true" => Ok(Value::Bool(true)),
                    "false" => Ok(Value::Bool(false)),
                    "None" if self.peek() != Some(b'(') => Ok(Value::Null),
                    "inf" | "NaN" => Err("--set takes finite numbers only".into()),
                    "Some" if self.eat(b'(') => {
                        let v = self.value()?;
                        self.eat(b',');
                        if self.eat(b')') {
                            Ok(v)
                        } else {
                            Err(format!(
                                "expected `)` closing Some, found `{}`",
                                self.rest()
                            ))
                        }
                    }
                    _ if self.eat(b'(') => {
                        let inner = self.group()?;
                        let inner = match inner {
                            Value::Array(mut items) if items.len() == 1 => items.remove(0),
                            other => other,
                        };
                        Ok(Value::Object(Map::from_iter([(word, inner)])))
                    }
                    _ => Ok(Value::String(word)),
                }
            }
            Some(_) => Err(format!("cannot read `{}` as a value", self.rest())),
        }
    }

    fn string(&mut self) -> Result<String, String> {
        self.pos += 1;
        let mut out = String::new();
        let mut chars = std::str::from_utf8(&self.s[self.pos..])
            .map_err(|_| "the string is not UTF-8".to_string())?
            .char_indices();
        while let Some((k, c)) = chars.next() {
            match c {
                '"' => {
                    self.pos += k + 1;
                    return Ok(out);
                }
                '\\' => match chars.next() {
                    Some((_, 'n')) => out.push('\n'),
                    Some((_, e)) => out.push(e),
                    None => break,
                },
                c => out.push(c),
            }
        }
        Err("a string is not closed".into())
    }

    fn number(&mut self) -> Result<Value, String> {
        let start = self.pos;
        while self
            .s
            .get(self.pos)
            .is_some_and(|c| c.is_ascii_alphanumeric() || b".+-_".contains(c))
        {
            self.pos += 1;
        }
        let text = String::from_utf8_lossy(&self.s[start..self.pos]).replace('_', "");
        if let Ok(i) = text.parse::<i64>() {
            return Ok(Value::Number(i.into()));
        }
        if let Ok(u) = text.parse::<u64>() {
            return Ok(Value::Number(u.into()));
        }
        match text.parse::<f64>() {
            Ok(f) => Number::from_f64(f)
                .map(Value::Number)
                .ok_or_else(|| "--set takes finite numbers only".to_string()),
            Err(_) => Err(format!("`{text}` is not a number")),
        }
    }

    /// Values up to `close`, comma-separated (a trailing comma allowed).
    fn items(&mut self, close: u8) -> Result<Vec<Value>, String> {
        let mut out = Vec::new();
        loop {
            if self.eat(close) {
                return Ok(out);
            }
            out.push(self.value()?);
            if !self.eat(b',') && self.peek() != Some(close) {
                return Err(format!(
                    "expected `,` or `{}`, found `{}`",
                    close as char,
                    self.rest()
                ));
            }
        }
    }

    /// After `(`: named fields (an object) or a tuple (a list).
    fn group(&mut self) -> Result<Value, String> {
        let save = self.pos;
        self.skip_ws();
        let name = self.word();
        let named = !name.is_empty() && self.peek() == Some(b':');
        self.pos = save;
        if !named {
            return self.items(b')').map(Value::Array);
        }
        let mut map = Map::new();
        loop {
            if self.eat(b')') {
                return Ok(Value::Object(map));
            }
            self.skip_ws();
            let key = self.word();
            if key.is_empty() || !self.eat(b':') {
                return Err(format!("expected `name: value`, found `{}`", self.rest()));
            }
            map.insert(key, self.value()?);
            if !self.eat(b',') && self.peek() != Some(b')') {
                return Err(format!("expected `,` or `)`, found `{}`", self.rest()));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn ron_values_read_as_serde_writes_them_in_json() {
        let cases = [
            ("0.5", json!(0.5)),
            ("-3", json!(-3)),
            ("1e-3", json!(0.001)),
            ("true", json!(true)),
            ("\"a \\\"b\\\"\"", json!("a \"b\"")),
            ("[0.0, 1.0,]", json!([0.0, 1.0])),
            ("None", json!(null)),
            ("Some(0.1)", json!(0.1)),
            ("Regular", json!("Regular")),
            (
                "Relative(alpha: 0.0025)",
                json!({"Relative": {"alpha": 0.0025}}),
            ),
            ("Fixed(0.01)", json!({"Fixed": 0.01})),
            ("Some((constant: 1.0))", json!({"constant": 1.0})),
            ("(-1.3, 1.3, -1.3, 1.3)", json!([-1.3, 1.3, -1.3, 1.3])),
            (
                "[(mass: 1.0, position: [0.0, 0.0], softening: 0.1)]",
                json!([{"mass": 1.0, "position": [0.0, 0.0], "softening": 0.1}]),
            ),
            ("Rk2(courant: 0.2)", json!({"Rk2": {"courant": 0.2}})),
        ];
        for (text, expect) in cases {
            assert_eq!(parse(text), Ok(expect), "{text}");
        }
    }

    #[test]
    fn bad_values_say_what_is_wrong() {
        assert!(parse("inf").unwrap_err().contains("finite numbers only"));
        assert!(parse("1e999").unwrap_err().contains("finite numbers only"));
        assert!(parse("(a: 1").is_err());
        assert!(parse("[1 2]").unwrap_err().contains("expected `,`"));
        assert!(parse("1.0 x").unwrap_err().contains("after the value"));
        assert!(parse("\"open").unwrap_err().contains("not closed"));
    }
}
