//! A parser for polynomial expressions written as text, e.g. `-1.49*a^3 + 0.92*q`.
//!
//! Grammar: `expr := term (('+'|'-') term)*`, `term := unary (('*'|'/') unary)*`,
//! `unary := ('+'|'-') unary | power`, `power := atom ('^' integer)?`,
//! `atom := number | name | '(' expr ')'`. Division is allowed only by a constant.
//! Names resolve to variables or to named constants (model parameters). Numbers accept
//! `1`, `1.5`, `.5`, `2.41e-4`. Errors carry the character position of the offending input.

use crate::poly::Poly;
use std::collections::HashMap;
use std::fmt;

/// What a name in an expression stands for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Symbol {
    /// Variable with this index.
    Var(usize),
    /// A named constant.
    Const(f64),
}

/// The names an expression may use.
#[derive(Clone, Debug, Default)]
pub struct Scope {
    nvars: usize,
    symbols: HashMap<String, Symbol>,
}

impl Scope {
    /// A scope whose variables are `names` (index = position).
    pub fn with_vars(names: &[&str]) -> Scope {
        let mut s = Scope {
            nvars: names.len(),
            symbols: HashMap::new(),
        };
        for (i, n) in names.iter().enumerate() {
            s.symbols.insert(n.to_string(), Symbol::Var(i));
        }
        s
    }

    /// Adds a named constant (a model parameter).
    pub fn constant(mut self, name: &str, value: f64) -> Scope {
        self.symbols.insert(name.to_string(), Symbol::Const(value));
        self
    }

    /// What `name` stands for, if anything.
    pub fn lookup(&self, name: &str) -> Option<Symbol> {
        self.symbols.get(name).copied()
    }

    /// Number of variables.
    pub fn nvars(&self) -> usize {
        self.nvars
    }
}

/// A parse failure at character `pos` (0-based) of `input`.
#[derive(Clone, Debug, PartialEq)]
pub struct ParseError {
    /// The expression text.
    pub input: String,
    /// Character offset of the offending input.
    pub pos: usize,
    /// What was expected or found.
    pub message: String,
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "{} at character {}", self.message, self.pos + 1)?;
        writeln!(f, "  {}", self.input)?;
        write!(f, "  {}^", " ".repeat(self.pos))
    }
}

impl std::error::Error for ParseError {}

/// The deepest nesting of parentheses, signs and function calls an expression may have:
/// the parsers recurse once per level, so a deeper one is refused rather than allowed to
/// exhaust the stack.
pub const MAX_NESTING: usize = 64;

/// The error for an expression nested deeper than [`MAX_NESTING`] at character `pos`.
pub(crate) fn too_deep(input: &str, pos: usize) -> ParseError {
    ParseError {
        input: input.to_string(),
        pos,
        message: format!(
            "the expression is nested more than {MAX_NESTING} levels deep (parentheses, signs and function calls)"
        ),
    }
}

/// Parses `input` into a polynomial over the scope's variables.
pub fn parse_poly(input: &str, scope: &Scope) -> Result<Poly, ParseError> {
    let mut p = Parser {
        chars: input.chars().collect(),
        pos: 0,
        depth: 0,
        input,
        scope,
    };
    let e = p.expr()?;
    p.skip_ws();
    if p.pos < p.chars.len() {
        return Err(p.err(format!("unexpected '{}'", p.chars[p.pos])));
    }
    Ok(e)
}

struct Parser<'a> {
    chars: Vec<char>,
    pos: usize,
    /// Current nesting depth (see [`MAX_NESTING`]).
    depth: usize,
    input: &'a str,
    scope: &'a Scope,
}

impl Parser<'_> {
    fn err(&self, message: String) -> ParseError {
        ParseError {
            input: self.input.to_string(),
            pos: self.pos.min(self.chars.len()),
            message,
        }
    }

    fn skip_ws(&mut self) {
        while self.pos < self.chars.len() && self.chars[self.pos].is_whitespace() {
            self.pos += 1;
        }
    }

    fn peek(&mut self) -> Option<char> {
        self.skip_ws();
        self.chars.get(self.pos).copied()
    }

    fn expr(&mut self) -> Result<Poly, ParseError> {
        let mut acc = self.term()?;
        while let Some(c) = self.peek() {
            match c {
                '+' => {
                    self.pos += 1;
                    acc = &acc + &self.term()?;
                }
                '-' => {
                    self.pos += 1;
                    acc = &acc - &self.term()?;
                }
                _ => break,
            }
        }
        Ok(acc)
    }

    fn term(&mut self) -> Result<Poly, ParseError> {
        let mut acc = self.unary()?;
        while let Some(c) = self.peek() {
            match c {
                '*' => {
                    self.pos += 1;
                    acc = &acc * &self.unary()?;
                }
                '/' => {
                    self.pos += 1;
                    self.skip_ws();
                    let at = self.pos;
                    let d = self.unary()?;
                    if d.degree() > 0 || d.len() > 1 {
                        self.pos = at;
                        return Err(self.err("division is only allowed by a constant".into()));
                    }
                    let c = d.coeff(crate::mono::Mono::ONE);
                    if c == 0.0 {
                        self.pos = at;
                        return Err(self.err("division by zero".into()));
                    }
                    acc = acc.scale(1.0 / c);
                }
                _ => break,
            }
        }
        Ok(acc)
    }

    fn unary(&mut self) -> Result<Poly, ParseError> {
        if self.depth >= MAX_NESTING {
            return Err(too_deep(self.input, self.pos.min(self.chars.len())));
        }
        self.depth += 1;
        let r = self.signed();
        self.depth -= 1;
        r
    }

    fn signed(&mut self) -> Result<Poly, ParseError> {
        match self.peek() {
            Some('-') => {
                self.pos += 1;
                Ok(-&self.unary()?)
            }
            Some('+') => {
                self.pos += 1;
                self.unary()
            }
            _ => self.power(),
        }
    }

    fn power(&mut self) -> Result<Poly, ParseError> {
        let base = self.atom()?;
        if self.peek() == Some('^') {
            self.pos += 1;
            self.skip_ws();
            let start = self.pos;
            while self.pos < self.chars.len() && self.chars[self.pos].is_ascii_digit() {
                self.pos += 1;
            }
            if start == self.pos {
                return Err(self.err("expected a non-negative integer exponent after '^'".into()));
            }
            let s: String = self.chars[start..self.pos].iter().collect();
            let k: u32 = s.parse().map_err(|_| {
                let mut e = self.err(format!("exponent '{s}' is too large"));
                e.pos = start;
                e
            })?;
            if k > 64 {
                let mut e = self.err(format!("exponent {k} is too large (at most 64)"));
                e.pos = start;
                return Err(e);
            }
            return Ok(base.pow(k));
        }
        Ok(base)
    }

    fn atom(&mut self) -> Result<Poly, ParseError> {
        let n = self.scope.nvars;
        match self.peek() {
            None => {
                Err(self.err("unexpected end of expression; expected a number, name or '('".into()))
            }
            Some('(') => {
                self.pos += 1;
                let e = self.expr()?;
                if self.peek() != Some(')') {
                    return Err(self.err("expected ')'".into()));
                }
                self.pos += 1;
                Ok(e)
            }
            Some(c) if c.is_ascii_digit() || c == '.' => {
                let start = self.pos;
                while self.pos < self.chars.len()
                    && (self.chars[self.pos].is_ascii_digit() || self.chars[self.pos] == '.')
                {
                    self.pos += 1;
                }
                if self.pos < self.chars.len()
                    && (self.chars[self.pos] == 'e' || self.chars[self.pos] == 'E')
                {
                    let save = self.pos;
                    self.pos += 1;
                    if self.pos < self.chars.len()
                        && (self.chars[self.pos] == '+' || self.chars[self.pos] == '-')
                    {
                        self.pos += 1;
                    }
                    let digits = self.pos;
                    while self.pos < self.chars.len() && self.chars[self.pos].is_ascii_digit() {
                        self.pos += 1;
                    }
                    if digits == self.pos {
                        self.pos = save;
                    }
                }
                let s: String = self.chars[start..self.pos].iter().collect();
                s.parse::<f64>().map(|v| Poly::constant(n, v)).map_err(|_| {
                    let mut e = self.err(format!("malformed number '{s}'"));
                    e.pos = start;
                    e
                })
            }
            Some(c) if c.is_alphabetic() || c == '_' => {
                let start = self.pos;
                while self.pos < self.chars.len()
                    && (self.chars[self.pos].is_alphanumeric() || self.chars[self.pos] == '_')
                {
                    self.pos += 1;
                }
                let name: String = self.chars[start..self.pos].iter().collect();
                match self.scope.symbols.get(&name) {
                    Some(Symbol::Var(i)) => Ok(Poly::var(n, *i)),
                    Some(Symbol::Const(v)) => Ok(Poly::constant(n, *v)),
                    None => {
                        let mut known: Vec<&String> = self.scope.symbols.keys().collect();
                        known.sort();
                        let mut e = self.err(format!(
                            "unknown name '{name}' (known: {})",
                            known
                                .iter()
                                .map(|s| s.as_str())
                                .collect::<Vec<_>>()
                                .join(", ")
                        ));
                        e.pos = start;
                        Err(e)
                    }
                }
            }
            Some(c) => Err(self.err(format!("unexpected '{c}'; expected a number, name or '('"))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mono::Mono;

    #[test]
    fn parses_paper_style() {
        let s = Scope::with_vars(&["a", "q"]);
        let p = parse_poly("-1.49*a^3 + 0.92*q - 2.41e-4 * a*q + 3", &s).unwrap();
        assert_eq!(p.coeff(Mono::from_exponents(&[3, 0])), -1.49);
        assert_eq!(p.coeff(Mono::from_exponents(&[1, 1])), -2.41e-4);
        assert_eq!(p.coeff(Mono::ONE), 3.0);
        // -a^2 is -(a^2); parentheses and division by constants work.
        let q = parse_poly("-a^2 + (a + q)^2 / 2", &s).unwrap();
        assert_eq!(q.coeff(Mono::from_exponents(&[2, 0])), -0.5);
        assert_eq!(q.coeff(Mono::from_exponents(&[1, 1])), 1.0);
    }

    #[test]
    fn constants_from_scope() {
        let s = Scope::with_vars(&["x"]).constant("k", 2.0);
        let p = parse_poly("k*x^2", &s).unwrap();
        assert_eq!(p.coeff(Mono::from_exponents(&[2])), 2.0);
    }

    #[test]
    fn errors_point_at_character() {
        let s = Scope::with_vars(&["a", "q"]);
        let e = parse_poly("1.5*a + 2*z", &s).unwrap_err();
        assert_eq!(e.pos, 10);
        assert!(e.message.contains("unknown name 'z'"));
        let e = parse_poly("a + * q", &s).unwrap_err();
        assert_eq!(e.pos, 4);
        let e = parse_poly("(a + q", &s).unwrap_err();
        assert!(e.message.contains("expected ')'"));
        let e = parse_poly("a / q", &s).unwrap_err();
        assert!(e.message.contains("constant"));
        assert_eq!(e.pos, 4);
        let e = parse_poly("a^x", &s).unwrap_err();
        assert_eq!(e.pos, 2);
        let shown = e.to_string();
        assert!(shown.contains("  a^x\n    ^"), "{shown}");
    }

    #[test]
    fn exact_printing_round_trips() {
        let s = Scope::with_vars(&["a", "q"]);
        let p = parse_poly("-1.492063704793301*a^3 + 0.1/3*q + 1e-300", &s).unwrap();
        let back = parse_poly(&p.to_string_exact(&["a", "q"]), &s).unwrap();
        assert_eq!(p, back);
    }
}
