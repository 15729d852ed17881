//! The expression language of profiles: a region's density, pressure, internal energy and
//! velocity given as functions of the position, evaluated once per particle at set-up.
//!
//! Numbers are `f64` throughout (`1/2` is 0.5; `1e-3` and `2.5E+4` are numbers).
//! Precedence, loosest first: `||`; `&&`; comparisons `< <= > >= == !=` (1 for true, 0 for
//! false); `+ -`; `* /`; unary `- + !`; `^` (right-associative, binding tighter than unary
//! minus: `-r^2` is `-(r^2)`, as in written mathematics). Functions: `sin cos tan asin acos
//! atan sinh cosh tanh exp ln log10 sqrt cbrt abs floor ceil sign` of one argument, `atan2
//! min max pow` of two, and `if(condition, then, else)`, which evaluates only the branch it
//! takes (so `if(r > 0, ln(r), 0)` is finite at `r = 0`). Constants `pi` and `e`.
//!
//! Hand-written rather than taken from a crate: of the expression crates on crates.io,
//! evalexpr is AGPL-3.0 from version 12 and divides integers (`1/2` is 0), exmex reads
//! `-r^2` as `(-r)^2` and refuses `1e-3`, meval and fasteval are no longer maintained.

use std::fmt;

/// An expression as a message quotes it: at most 60 characters.
pub fn clipped(text: &str) -> String {
    if text.chars().count() <= 60 {
        return text.to_string();
    }
    let head: String = text.chars().take(57).collect();
    format!("{head}...")
}

/// A parse error: what was expected, and where (a character offset into the text).
#[derive(Clone, Debug, PartialEq)]
pub struct ParseError {
    pub at: usize,
    pub message: String,
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "at character {}: {}", self.at + 1, self.message)
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Binary {
    Or,
    And,
    Less,
    LessEq,
    Greater,
    GreaterEq,
    Equal,
    NotEqual,
    Add,
    Sub,
    Mul,
    Div,
    Pow,
}

impl Binary {
    fn apply(self, a: f64, b: f64) -> f64 {
        let truth = |c: bool| if c { 1.0 } else { 0.0 };
        match self {
            Binary::Or => truth(a != 0.0 || b != 0.0),
            Binary::And => truth(a != 0.0 && b != 0.0),
            Binary::Less => truth(a < b),
            Binary::LessEq => truth(a <= b),
            Binary::Greater => truth(a > b),
            Binary::GreaterEq => truth(a >= b),
            Binary::Equal => truth(a == b),
            Binary::NotEqual => truth(a != b),
            Binary::Add => a + b,
            Binary::Sub => a - b,
            Binary::Mul => a * b,
            Binary::Div => a / b,
            Binary::Pow => a.powf(b),
        }
    }
}

type Function1 = fn(f64) -> f64;
type Function2 = fn(f64, f64) -> f64;

const UNARY: [(&str, Function1); 17] = [
    ("sin", f64::sin),
    ("cos", f64::cos),
    ("tan", f64::tan),
    ("asin", f64::asin),
    ("acos", f64::acos),
    ("atan", f64::atan),
    ("sinh", f64::sinh),
    ("cosh", f64::cosh),
    ("tanh", f64::tanh),
    ("exp", f64::exp),
    ("ln", f64::ln),
    ("log10", f64::log10),
    ("sqrt", f64::sqrt),
    ("cbrt", f64::cbrt),
    ("abs", f64::abs),
    ("floor", f64::floor),
    ("ceil", f64::ceil),
];

const BINARY: [(&str, Function2); 4] = [
    ("atan2", f64::atan2),
    ("min", f64::min),
    ("max", f64::max),
    ("pow", f64::powf),
];

fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

#[derive(Clone, Debug)]
enum Node {
    Number(f64),
    Variable(usize),
    Negate(Box<Node>),
    Not(Box<Node>),
    Binary(Binary, Box<Node>, Box<Node>),
    Unary(Function1, Box<Node>),
    Call2(Function2, Box<Node>, Box<Node>),
    If(Box<Node>, Box<Node>, Box<Node>),
}

impl Node {
    fn eval(&self, vars: &[f64]) -> f64 {
        match self {
            Node::Number(v) => *v,
            Node::Variable(k) => vars[*k],
            Node::Negate(a) => -a.eval(vars),
            Node::Not(a) => {
                if a.eval(vars) == 0.0 {
                    1.0
                } else {
                    0.0
                }
            }
            Node::Binary(op, a, b) => op.apply(a.eval(vars), b.eval(vars)),
            Node::Unary(f, a) => f(a.eval(vars)),
            Node::Call2(f, a, b) => f(a.eval(vars), b.eval(vars)),
            Node::If(c, a, b) => {
                if c.eval(vars) != 0.0 {
                    a.eval(vars)
                } else {
                    b.eval(vars)
                }
            }
        }
    }
}

/// A parsed expression whose variables are slots of the slice [`Expression::eval`] takes.
#[derive(Clone, Debug)]
pub struct Expression {
    root: Node,
    /// The slots the expression reads.
    pub uses: Vec<usize>,
}

impl Expression {
    /// Parse `text`; `slot` gives the slot of a variable name, `None` for an unknown one.
    pub fn parse(text: &str, slot: &dyn Fn(&str) -> Option<usize>) -> Result<Self, ParseError> {
        // A bound on the tree's size and depth (a chain of 2000 sums is 2000 levels deep).
        if text.len() > MAX_LENGTH {
            return Err(ParseError {
                at: 0,
                message: format!("longer than {MAX_LENGTH} characters"),
            });
        }
        let mut p = Parser {
            text,
            pos: 0,
            slot,
            uses: Vec::new(),
            depth: 0,
        };
        let root = p.or()?;
        p.skip_space();
        if p.pos < text.len() {
            return Err(p.error(format!("unexpected `{}`", p.rest_token())));
        }
        let mut uses = p.uses;
        uses.sort_unstable();
        uses.dedup();
        Ok(Expression { root, uses })
    }

    pub fn eval(&self, vars: &[f64]) -> f64 {
        self.root.eval(vars)
    }
}

struct Parser<'a> {
    text: &'a str,
    pos: usize,
    slot: &'a dyn Fn(&str) -> Option<usize>,
    uses: Vec<usize>,
    /// Open brackets, calls and unary operators: bounded, so that no input overflows the stack.
    depth: usize,
}

/// Deepest nesting an expression may have.
const MAX_DEPTH: usize = 200;
/// Longest expression.
const MAX_LENGTH: usize = 4000;

impl Parser<'_> {
    fn error(&self, message: String) -> ParseError {
        ParseError {
            at: self.pos,
            message,
        }
    }

    fn rest(&self) -> &str {
        &self.text[self.pos..]
    }

    fn rest_token(&self) -> String {
        self.rest().chars().take(12).collect()
    }

    fn skip_space(&mut self) {
        let trimmed = self.rest().trim_start();
        self.pos = self.text.len() - trimmed.len();
    }

    /// Consume `token` if it comes next.
    fn eat(&mut self, token: &str) -> bool {
        self.skip_space();
        if self.rest().starts_with(token) {
            self.pos += token.len();
            true
        } else {
            false
        }
    }

    fn expect(&mut self, token: &str) -> Result<(), ParseError> {
        if self.eat(token) {
            Ok(())
        } else if self.pos >= self.text.len() {
            Err(self.error(format!("expected `{token}`, found the end")))
        } else {
            Err(self.error(format!("expected `{token}`, found `{}`", self.rest_token())))
        }
    }

    /// Go one level deeper, or refuse.
    fn deeper(&mut self) -> Result<(), ParseError> {
        self.depth += 1;
        if self.depth > MAX_DEPTH {
            return Err(self.error(format!("nested more than {MAX_DEPTH} levels deep")));
        }
        Ok(())
    }

    fn or(&mut self) -> Result<Node, ParseError> {
        self.deeper()?;
        let node = self.or_inner();
        self.depth -= 1;
        node
    }

    fn or_inner(&mut self) -> Result<Node, ParseError> {
        let mut a = self.and()?;
        while self.eat("||") {
            a = Node::Binary(Binary::Or, Box::new(a), Box::new(self.and()?));
        }
        Ok(a)
    }

    fn and(&mut self) -> Result<Node, ParseError> {
        let mut a = self.comparison()?;
        while self.eat("&&") {
            a = Node::Binary(Binary::And, Box::new(a), Box::new(self.comparison()?));
        }
        Ok(a)
    }

    fn comparison(&mut self) -> Result<Node, ParseError> {
        let a = self.sum()?;
        for (token, op) in [
            ("<=", Binary::LessEq),
            (">=", Binary::GreaterEq),
            ("==", Binary::Equal),
            ("!=", Binary::NotEqual),
            ("<", Binary::Less),
            (">", Binary::Greater),
        ] {
            if self.eat(token) {
                return Ok(Node::Binary(op, Box::new(a), Box::new(self.sum()?)));
            }
        }
        Ok(a)
    }

    fn sum(&mut self) -> Result<Node, ParseError> {
        let mut a = self.product()?;
        loop {
            let op = if self.eat("+") {
                Binary::Add
            } else if self.eat("-") {
                Binary::Sub
            } else {
                return Ok(a);
            };
            a = Node::Binary(op, Box::new(a), Box::new(self.product()?));
        }
    }

    fn product(&mut self) -> Result<Node, ParseError> {
        let mut a = self.unary()?;
        loop {
            let op = if self.eat("*") {
                Binary::Mul
            } else if self.eat("/") {
                Binary::Div
            } else {
                return Ok(a);
            };
            a = Node::Binary(op, Box::new(a), Box::new(self.unary()?));
        }
    }

    fn unary(&mut self) -> Result<Node, ParseError> {
        self.deeper()?;
        let node = self.unary_inner();
        self.depth -= 1;
        node
    }

    fn unary_inner(&mut self) -> Result<Node, ParseError> {
        if self.eat("-") {
            return Ok(Node::Negate(Box::new(self.unary()?)));
        }
        if self.eat("+") {
            return self.unary();
        }
        self.skip_space();
        if self.rest().starts_with('!') && !self.rest().starts_with("!=") {
            self.pos += 1;
            return Ok(Node::Not(Box::new(self.unary()?)));
        }
        self.power()
    }

    fn power(&mut self) -> Result<Node, ParseError> {
        let base = self.primary()?;
        if self.eat("^") {
            // Right-associative, and the exponent may carry its own sign: 2^-1.
            return Ok(Node::Binary(
                Binary::Pow,
                Box::new(base),
                Box::new(self.unary()?),
            ));
        }
        Ok(base)
    }

    fn primary(&mut self) -> Result<Node, ParseError> {
        self.skip_space();
        let start = self.pos;
        let Some(c) = self.rest().chars().next() else {
            return Err(self.error("expected a number, a name or `(`, found the end".into()));
        };
        if c == '(' {
            self.pos += 1;
            let inner = self.or()?;
            self.expect(")")?;
            return Ok(inner);
        }
        if c.is_ascii_digit() || c == '.' {
            return self.number();
        }
        if !(c.is_ascii_alphabetic() || c == '_') {
            return Err(self.error(format!(
                "expected a number, a name or `(`, found `{}`",
                self.rest_token()
            )));
        }
        let len = self
            .rest()
            .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
            .unwrap_or(self.rest().len());
        let name = &self.text[start..start + len];
        self.pos += len;
        if self.eat("(") {
            return self.call(name, start);
        }
        match name {
            "pi" => return Ok(Node::Number(std::f64::consts::PI)),
            "e" => return Ok(Node::Number(std::f64::consts::E)),
            _ => {}
        }
        match (self.slot)(name) {
            Some(k) => {
                self.uses.push(k);
                Ok(Node::Variable(k))
            }
            None => Err(ParseError {
                at: start,
                message: format!("unknown name `{name}`"),
            }),
        }
    }

    fn arguments(&mut self, name: &str, n: usize, start: usize) -> Result<Vec<Node>, ParseError> {
        let mut args = vec![self.or()?];
        while self.eat(",") {
            args.push(self.or()?);
        }
        self.expect(")")?;
        if args.len() != n {
            return Err(ParseError {
                at: start,
                message: format!("{name} takes {n} arguments, got {}", args.len()),
            });
        }
        Ok(args)
    }

    fn call(&mut self, name: &str, start: usize) -> Result<Node, ParseError> {
        let boxed = |args: Vec<Node>| args.into_iter().map(Box::new).collect::<Vec<_>>();
        if name == "if" {
            let mut a = boxed(self.arguments(name, 3, start)?).into_iter();
            let (c, t, f) = (a.next(), a.next(), a.next());
            return Ok(Node::If(c.unwrap(), t.unwrap(), f.unwrap()));
        }
        if name == "sign" {
            let mut a = boxed(self.arguments(name, 1, start)?).into_iter();
            return Ok(Node::Unary(sign, a.next().unwrap()));
        }
        if let Some((_, f)) = UNARY.iter().find(|(n, _)| *n == name) {
            let mut a = boxed(self.arguments(name, 1, start)?).into_iter();
            return Ok(Node::Unary(*f, a.next().unwrap()));
        }
        if let Some((_, f)) = BINARY.iter().find(|(n, _)| *n == name) {
            let mut a = boxed(self.arguments(name, 2, start)?).into_iter();
            let (x, y) = (a.next().unwrap(), a.next().unwrap());
            return Ok(Node::Call2(*f, x, y));
        }
        Err(ParseError {
            at: start,
            message: format!("unknown function `{name}`"),
        })
    }

    fn number(&mut self) -> Result<Node, ParseError> {
        let start = self.pos;
        let bytes = self.text.as_bytes();
        let mut end = start;
        let digits = |end: &mut usize| {
            while *end < bytes.len() && bytes[*end].is_ascii_digit() {
                *end += 1;
            }
        };
        digits(&mut end);
        if end < bytes.len() && bytes[end] == b'.' {
            end += 1;
            digits(&mut end);
        }
        if end < bytes.len() && (bytes[end] == b'e' || bytes[end] == b'E') {
            let mut exp = end + 1;
            if exp < bytes.len() && (bytes[exp] == b'+' || bytes[exp] == b'-') {
                exp += 1;
            }
            if exp < bytes.len() && bytes[exp].is_ascii_digit() {
                digits(&mut exp);
                end = exp;
            }
        }
        let literal = &self.text[start..end];
        self.pos = end;
        literal.parse().map(Node::Number).map_err(|_| ParseError {
            at: start,
            message: format!("`{literal}` is not a number"),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn eval(text: &str, r: f64) -> f64 {
        let e = Expression::parse(text, &|n| (n == "r").then_some(0)).unwrap();
        e.eval(&[r])
    }

    fn error(text: &str) -> String {
        Expression::parse(text, &|n| (n == "r").then_some(0))
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn arithmetic_follows_written_mathematics() {
        assert_eq!(eval("1/2*r", 3.0), 1.5);
        assert_eq!(eval("-r^2", 3.0), -9.0);
        assert_eq!(eval("2^-1", 0.0), 0.5);
        assert_eq!(eval("2^3^2", 0.0), 512.0);
        assert_eq!(eval("8/2/2", 0.0), 2.0);
        assert_eq!(eval("2 - 1 - 1", 0.0), 0.0);
        assert_eq!(eval("1e-3 * r + 2.5E+1", 2.0), 25.002);
        assert_eq!(eval(" ( 1 + r ) * 2 ", 1.0), 4.0);
        assert_eq!(eval("-(-r)", 2.0), 2.0);
    }

    #[test]
    fn functions_constants_and_comparisons() {
        assert!((eval("sin(pi/2) + ln(e)", 0.0) - 2.0).abs() < 1e-15);
        assert_eq!(eval("atan2(1, 1) * 4", 0.0), std::f64::consts::PI);
        assert_eq!(eval("min(r, 2) + max(r, 2)", 1.0), 3.0);
        assert_eq!(eval("pow(r, 3)", 2.0), 8.0);
        assert_eq!(eval("sign(-r) + abs(-r)", 2.0), 1.0);
        assert_eq!(eval("r < 1", 0.5), 1.0);
        assert_eq!(eval("r >= 1 || r < 0", 0.5), 0.0);
        assert_eq!(eval("r > 0 && r != 1", 0.5), 1.0);
        assert_eq!(eval("!(r == 0.5)", 0.5), 0.0);
    }

    #[test]
    fn if_evaluates_only_the_branch_it_takes() {
        let gresho = "if(r < 0.2, 5*r, if(r < 0.4, 2 - 5*r, 0))";
        assert_eq!(eval(gresho, 0.1), 0.5);
        assert_eq!(eval(gresho, 0.3), 0.5);
        assert_eq!(eval(gresho, 0.5), 0.0);
        assert_eq!(eval("if(r > 0, ln(r), 7)", 0.0), 7.0);
    }

    #[test]
    fn errors_say_where_and_what() {
        assert_eq!(error("2 * q"), "at character 5: unknown name `q`");
        assert_eq!(error("foo(r)"), "at character 1: unknown function `foo`");
        assert_eq!(
            error("(r + 1"),
            "at character 7: expected `)`, found the end"
        );
        assert_eq!(
            error("r +"),
            "at character 4: expected a number, a name or `(`, found the end"
        );
        assert_eq!(error("r r"), "at character 3: unexpected `r`");
        assert_eq!(
            error("atan2(r)"),
            "at character 1: atan2 takes 2 arguments, got 1"
        );
        assert_eq!(error("r # 2"), "at character 3: unexpected `# 2`");
        assert!(error(&"r+".repeat(3000)).contains("longer than 4000 characters"));
        let chain = format!("{}r", "r+".repeat(1999));
        assert_eq!(eval(&chain, 1.0), 2000.0);
        let deep = format!("{}r{}", "(".repeat(1000), ")".repeat(1000));
        assert!(error(&deep).contains("nested more than 200 levels deep"));
        assert!(error(&"-".repeat(1000)).contains("nested more than 200 levels deep"));
        assert_eq!(
            eval(&format!("{}r{}", "(".repeat(50), ")".repeat(50)), 2.0),
            2.0
        );
    }

    #[test]
    fn variables_are_recorded_once() {
        let e = Expression::parse("x * y + x", &|n| match n {
            "x" => Some(0),
            "y" => Some(3),
            _ => None,
        })
        .unwrap();
        assert_eq!(e.uses, vec![0, 3]);
        assert_eq!(e.eval(&[2.0, 0.0, 0.0, 5.0]), 12.0);
    }
}
