//! Expressions with elementary functions, for model files whose field is not a polynomial
//! (`field = "exact"`): `-sin(theta) - 0.5*q`, `(T*cos(alpha) - D)/m`, `1/V`.
//!
//! Grammar: `expr := term (('+'|'-') term)*`, `term := unary (('*'|'/') unary)*`,
//! `unary := ('+'|'-') unary | power`, `power := atom ('^' '-'? integer)?`,
//! `atom := number | name | name '(' expr ')' | '(' expr ')'`. Functions: [`FUNCTIONS`].
//! Names resolve to states (physical values) or named constants. Every expression is
//! evaluated in floats (simulation) and in interval Taylor series (the expansion); a
//! division or function that has no finite enclosure over a box names its own text.

use crate::interval::Iv;
use crate::nonpoly::{ExactField, FieldError};
use crate::parse::{too_deep, ParseError, Scope, Symbol, MAX_NESTING};
use crate::series::Series;

/// The functions an expression may call.
pub const FUNCTIONS: [&str; 7] = ["sin", "cos", "tan", "exp", "ln", "sqrt", "atan"];

#[derive(Clone, Copy, Debug, PartialEq)]
enum Func {
    Sin,
    Cos,
    Tan,
    Exp,
    Ln,
    Sqrt,
    Atan,
}

#[derive(Clone, Debug, PartialEq)]
enum Node {
    Num(f64),
    Var(usize),
    Neg(Box<Expr>),
    Add(Box<Expr>, Box<Expr>),
    Sub(Box<Expr>, Box<Expr>),
    Mul(Box<Expr>, Box<Expr>),
    Div(Box<Expr>, Box<Expr>),
    Pow(Box<Expr>, i32),
    Call(Func, Box<Expr>),
}

/// A parsed expression; `text` is its own source text (for error messages).
#[derive(Clone, Debug, PartialEq)]
pub struct Expr {
    node: Node,
    text: String,
}

impl Expr {
    /// The value at `x` (physical states).
    pub fn eval(&self, x: &[f64]) -> f64 {
        match &self.node {
            Node::Num(v) => *v,
            Node::Var(i) => x[*i],
            Node::Neg(a) => -a.eval(x),
            Node::Add(a, b) => a.eval(x) + b.eval(x),
            Node::Sub(a, b) => a.eval(x) - b.eval(x),
            Node::Mul(a, b) => a.eval(x) * b.eval(x),
            Node::Div(a, b) => a.eval(x) / b.eval(x),
            Node::Pow(a, k) => a.eval(x).powi(*k),
            Node::Call(f, a) => {
                let v = a.eval(x);
                match f {
                    Func::Sin => v.sin(),
                    Func::Cos => v.cos(),
                    Func::Tan => v.tan(),
                    Func::Exp => v.exp(),
                    Func::Ln => v.ln(),
                    Func::Sqrt => v.sqrt(),
                    Func::Atan => v.atan(),
                }
            }
        }
    }

    /// The series over `x` (series variables in physical states).
    pub fn eval_series(&self, x: &[Series]) -> Result<Series, FieldError> {
        let fail = |reason| FieldError {
            term: self.text.clone(),
            reason,
        };
        Ok(match &self.node {
            Node::Num(v) => Series::constant(x[0].basis(), Iv::point(*v)),
            Node::Var(i) => x[*i].clone(),
            Node::Neg(a) => a.eval_series(x)?.neg(),
            Node::Add(a, b) => a.eval_series(x)?.add(&b.eval_series(x)?),
            Node::Sub(a, b) => a.eval_series(x)?.sub(&b.eval_series(x)?),
            Node::Mul(a, b) => a.eval_series(x)?.mul(&b.eval_series(x)?),
            Node::Div(a, b) => {
                let d = b.eval_series(x)?.recip().map_err(fail)?;
                a.eval_series(x)?.mul(&d)
            }
            Node::Pow(a, k) => {
                let base = a.eval_series(x)?;
                let p = base.powi(k.unsigned_abs());
                if *k < 0 {
                    p.recip().map_err(fail)?
                } else {
                    p
                }
            }
            Node::Call(f, a) => {
                let v = a.eval_series(x)?;
                match f {
                    Func::Sin => v.sin(),
                    Func::Cos => v.cos(),
                    Func::Tan => v.sin().mul(&v.cos().recip().map_err(fail)?),
                    Func::Exp => v.exp(),
                    Func::Ln => v.ln().map_err(fail)?,
                    Func::Sqrt => v.sqrt().map_err(fail)?,
                    Func::Atan => v.atan(),
                }
            }
        })
    }
}

/// Parses `input` over the scope's variables and constants.
pub fn parse_expr(input: &str, scope: &Scope) -> Result<Expr, ParseError> {
    let length = input.chars().count();
    if length > MAX_EXPR_CHARS {
        return Err(ParseError {
            input: input.chars().take(60).collect::<String>() + " ...",
            pos: 0,
            message: format!(
                "the expression has {length} characters; at most {MAX_EXPR_CHARS} are accepted"
            ),
        });
    }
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
        return Err(p.error("unexpected character"));
    }
    Ok(e)
}

/// The longest expression (in characters) an exact field may have: every node keeps its own
/// text for error messages, and the evaluation recurses along the tree.
pub const MAX_EXPR_CHARS: usize = 4096;

struct Parser<'a> {
    chars: Vec<char>,
    pos: usize,
    /// Current nesting depth (see [`MAX_NESTING`]).
    depth: usize,
    input: &'a str,
    scope: &'a Scope,
}

impl Parser<'_> {
    fn error(&self, message: &str) -> ParseError {
        ParseError {
            input: self.input.to_string(),
            pos: self.pos,
            message: message.to_string(),
        }
    }

    fn skip_ws(&mut self) {
        while self.chars.get(self.pos).is_some_and(|c| c.is_whitespace()) {
            self.pos += 1;
        }
    }

    fn peek(&mut self) -> Option<char> {
        self.skip_ws();
        self.chars.get(self.pos).copied()
    }

    fn text(&self, start: usize) -> String {
        self.chars[start..self.pos]
            .iter()
            .collect::<String>()
            .trim()
            .to_string()
    }

    fn node(&self, node: Node, start: usize) -> Expr {
        Expr {
            node,
            text: self.text(start),
        }
    }

    fn expr(&mut self) -> Result<Expr, ParseError> {
        self.skip_ws();
        let start = self.pos;
        let mut acc = self.term()?;
        while let Some(c @ ('+' | '-')) = self.peek() {
            self.pos += 1;
            let rhs = self.term()?;
            let node = if c == '+' {
                Node::Add(Box::new(acc), Box::new(rhs))
            } else {
                Node::Sub(Box::new(acc), Box::new(rhs))
            };
            acc = self.node(node, start);
        }
        Ok(acc)
    }

    fn term(&mut self) -> Result<Expr, ParseError> {
        self.skip_ws();
        let start = self.pos;
        let mut acc = self.unary()?;
        while let Some(c @ ('*' | '/')) = self.peek() {
            self.pos += 1;
            let rhs = self.unary()?;
            let node = if c == '*' {
                Node::Mul(Box::new(acc), Box::new(rhs))
            } else {
                Node::Div(Box::new(acc), Box::new(rhs))
            };
            acc = self.node(node, start);
        }
        Ok(acc)
    }

    fn unary(&mut self) -> Result<Expr, ParseError> {
        if self.depth >= MAX_NESTING {
            return Err(too_deep(self.input, self.pos));
        }
        self.depth += 1;
        let r = self.signed();
        self.depth -= 1;
        r
    }

    fn signed(&mut self) -> Result<Expr, ParseError> {
        self.skip_ws();
        let start = self.pos;
        match self.peek() {
            Some('-') => {
                self.pos += 1;
                let a = self.unary()?;
                Ok(self.node(Node::Neg(Box::new(a)), start))
            }
            Some('+') => {
                self.pos += 1;
                self.unary()
            }
            _ => self.power(),
        }
    }

    fn power(&mut self) -> Result<Expr, ParseError> {
        self.skip_ws();
        let start = self.pos;
        let base = self.atom()?;
        if self.peek() != Some('^') {
            return Ok(base);
        }
        self.pos += 1;
        self.skip_ws();
        let negative = self.chars.get(self.pos) == Some(&'-');
        if negative {
            self.pos += 1;
        }
        let digits_start = self.pos;
        while self.chars.get(self.pos).is_some_and(|c| c.is_ascii_digit()) {
            self.pos += 1;
        }
        let k: i32 = self
            .text(digits_start)
            .parse()
            .ok()
            .filter(|k: &i32| *k <= 32)
            .ok_or_else(|| self.error("expected an integer exponent of at most 32 after '^'"))?;
        let k = if negative { -k } else { k };
        Ok(self.node(Node::Pow(Box::new(base), k), start))
    }

    fn atom(&mut self) -> Result<Expr, ParseError> {
        self.skip_ws();
        let start = self.pos;
        match self.peek() {
            Some('(') => {
                self.pos += 1;
                let e = self.expr()?;
                if self.peek() != Some(')') {
                    return Err(self.error("expected ')'"));
                }
                self.pos += 1;
                Ok(Expr {
                    node: e.node,
                    text: self.text(start),
                })
            }
            Some(c) if c.is_ascii_digit() || c == '.' => {
                while self
                    .chars
                    .get(self.pos)
                    .is_some_and(|c| c.is_ascii_digit() || *c == '.')
                {
                    self.pos += 1;
                }
                if self
                    .chars
                    .get(self.pos)
                    .is_some_and(|c| *c == 'e' || *c == 'E')
                {
                    self.pos += 1;
                    if self
                        .chars
                        .get(self.pos)
                        .is_some_and(|c| *c == '+' || *c == '-')
                    {
                        self.pos += 1;
                    }
                    while self.chars.get(self.pos).is_some_and(|c| c.is_ascii_digit()) {
                        self.pos += 1;
                    }
                }
                let t = self.text(start);
                let v: f64 = t.parse().map_err(|_| ParseError {
                    input: self.input.to_string(),
                    pos: start,
                    message: format!("'{t}' is not a number"),
                })?;
                Ok(self.node(Node::Num(v), start))
            }
            Some(c) if c.is_alphabetic() || c == '_' => {
                while self
                    .chars
                    .get(self.pos)
                    .is_some_and(|c| c.is_alphanumeric() || *c == '_')
                {
                    self.pos += 1;
                }
                let name = self.text(start);
                if self.peek() == Some('(') {
                    let func = match name.as_str() {
                        "sin" => Func::Sin,
                        "cos" => Func::Cos,
                        "tan" => Func::Tan,
                        "exp" => Func::Exp,
                        "ln" | "log" => Func::Ln,
                        "sqrt" => Func::Sqrt,
                        "atan" => Func::Atan,
                        _ => {
                            return Err(ParseError {
                                input: self.input.to_string(),
                                pos: start,
                                message: format!(
                                    "the function '{name}' is not supported (supported: {})",
                                    FUNCTIONS.join(", ")
                                ),
                            })
                        }
                    };
                    self.pos += 1;
                    let arg = self.expr()?;
                    if self.peek() != Some(')') {
                        return Err(self.error("expected ')' after the function's argument"));
                    }
                    self.pos += 1;
                    return Ok(self.node(Node::Call(func, Box::new(arg)), start));
                }
                match self.scope.lookup(&name) {
                    Some(Symbol::Var(i)) => Ok(self.node(Node::Var(i), start)),
                    Some(Symbol::Const(v)) => Ok(self.node(Node::Num(v), start)),
                    None => Err(ParseError {
                        input: self.input.to_string(),
                        pos: start,
                        message: format!("unknown name '{name}' (not a state or a parameter)"),
                    }),
                }
            }
            _ => Err(self.error("expected a number, a name, a function or '('")),
        }
    }
}

/// A field given by one expression per state (physical coordinates).
#[derive(Clone, Debug)]
pub struct ExprField {
    /// The right-hand sides, in state order.
    pub exprs: Vec<Expr>,
}

impl ExactField for ExprField {
    fn dim(&self) -> usize {
        self.exprs.len()
    }
    fn eval(&self, x: &[f64], dx: &mut [f64]) {
        for (d, e) in dx.iter_mut().zip(&self.exprs) {
            *d = e.eval(x);
        }
    }
    fn eval_series(&self, x: &[Series]) -> Result<Vec<Series>, FieldError> {
        self.exprs.iter().map(|e| e.eval_series(x)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::series::SeriesBasis;

    #[test]
    fn expressions_evaluate_in_floats_and_series_alike() {
        let scope = Scope::with_vars(&["x", "V"]).constant("k", 0.5);
        let e = parse_expr("-sin(x)*k + 2/V - V^-2 + sqrt(V)*atan(x) - exp(-x)", &scope).unwrap();
        let x = [0.3, 2.0];
        let want =
            -(0.3f64.sin()) * 0.5 + 1.0 - 0.25 + 2f64.sqrt() * 0.3f64.atan() - (-0.3f64).exp();
        assert!((e.eval(&x) - want).abs() < 1e-15);
        let b = SeriesBasis::new(2, 2);
        let s = [
            Series::var(&b, 0, Iv::point(0.3)),
            Series::var(&b, 1, Iv::point(2.0)),
        ];
        assert!(e.eval_series(&s).unwrap().value().contains(want));
    }

    #[test]
    fn bad_expressions_name_what_is_wrong() {
        let scope = Scope::with_vars(&["x", "V"]);
        let err = parse_expr("cosh(x)", &scope).unwrap_err();
        assert!(err.message.contains("'cosh' is not supported"), "{err}");
        assert_eq!(err.pos, 0);
        let err = parse_expr("x + y", &scope).unwrap_err();
        assert!(err.message.contains("unknown name 'y'"), "{err}");
        // 1/V over a box through V = 0 names the term.
        let e = parse_expr("x + 1/V", &scope).unwrap();
        let b = SeriesBasis::new(2, 1);
        let s = [
            Series::var(&b, 0, Iv::new(0.0, 1.0)),
            Series::var(&b, 1, Iv::new(-1.0, 1.0)),
        ];
        let fe = e.eval_series(&s).unwrap_err();
        assert_eq!(fe.term, "1/V");
    }
}
