//! The expressions of a campaign file (`${range_m * cosd(angle_deg)}`, constraints):
//! arithmetic on the parameters in f64, with the usual precedence, comparisons and
//! logic giving 1 or 0, and a few functions. Parsed once into a tree, evaluated per run.
//!
//! Hand-written rather than taken from a crate: the MIT/Apache evaluators we tried
//! either divide integer literals as integers (`7/2 = 3`), bind `||` tighter than `>`
//! (`x > 3 || y > 2` false for x = 6), or are AGPL. A campaign's numbers are physical
//! quantities; this grammar has one number type and C's precedence, and names the
//! column of every error.

use std::fmt;

/// An error in an expression, with the byte offset in the expression's text.
#[derive(Debug, Clone, PartialEq)]
pub struct ExprError {
    /// Byte offset of the offending token in the expression.
    pub at: usize,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for ExprError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} (at column {})", self.message, self.at + 1)
    }
}

/// A parsed expression; variables are indices into the slice given to [`Expr::eval`].
#[derive(Debug, Clone)]
pub struct Expr {
    node: Node,
    text: String,
}

#[derive(Debug, Clone)]
enum Node {
    Num(f64),
    Var(usize),
    Neg(Box<Node>),
    Not(Box<Node>),
    Bin(BinOp, Box<Node>, Box<Node>),
    Call(Func, Vec<Node>),
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum BinOp {
    Or,
    And,
    Eq,
    Ne,
    Lt,
    Le,
    Gt,
    Ge,
    Add,
    Sub,
    Mul,
    Div,
    Rem,
    Pow,
}

/// The functions an expression may call, with their arity.
#[derive(Debug, Clone, Copy)]
enum Func {
    Unary(fn(f64) -> f64),
    Binary(fn(f64, f64) -> f64),
    If,
    Clamp,
}

/// The function names, for the error that lists them.
const FUNCTIONS: &str = "sin cos tan asin acos atan atan2 sind cosd tand rad deg sqrt abs \
                         exp ln log10 floor ceil round min max hypot clamp if";

fn function(name: &str) -> Option<Func> {
    use Func::{Binary, Unary};
    Some(match name {
        "sin" => Unary(f64::sin),
        "cos" => Unary(f64::cos),
        "tan" => Unary(f64::tan),
        "asin" => Unary(f64::asin),
        "acos" => Unary(f64::acos),
        "atan" => Unary(f64::atan),
        // Degrees, since every angle in a scene is in degrees.
        "sind" => Unary(|x| x.to_radians().sin()),
        "cosd" => Unary(|x| x.to_radians().cos()),
        "tand" => Unary(|x| x.to_radians().tan()),
        "rad" => Unary(f64::to_radians),
        "deg" => Unary(f64::to_degrees),
        "sqrt" => Unary(f64::sqrt),
        "abs" => Unary(f64::abs),
        "exp" => Unary(f64::exp),
        "ln" => Unary(f64::ln),
        "log10" => Unary(f64::log10),
        "floor" => Unary(f64::floor),
        "ceil" => Unary(f64::ceil),
        "round" => Unary(f64::round),
        "atan2" => Binary(f64::atan2),
        "min" => Binary(f64::min),
        "max" => Binary(f64::max),
        "hypot" => Binary(f64::hypot),
        "if" => Func::If,
        "clamp" => Func::Clamp,
        _ => return None,
    })
}

impl Func {
    fn arity(self) -> usize {
        match self {
            Func::Unary(_) => 1,
            Func::Binary(_) => 2,
            Func::If | Func::Clamp => 3,
        }
    }
}

impl Expr {
    /// Parses `text`; `var` maps a name to its variable index, or `None` if unknown
    /// (then the error lists `known`).
    pub fn parse(
        text: &str,
        var: &dyn Fn(&str) -> Option<usize>,
        known: &[&str],
    ) -> Result<Expr, ExprError> {
        let tokens = lex(text)?;
        let mut p = Parser {
            tokens: &tokens,
            pos: 0,
            var,
            known,
            end: text.len(),
        };
        let node = p.or()?;
        if let Some(t) = p.tokens.get(p.pos) {
            return Err(ExprError {
                at: t.at,
                message: format!("unexpected {} after a complete expression", t.kind),
            });
        }
        Ok(Expr {
            node,
            text: text.to_string(),
        })
    }

    /// The expression as written.
    pub fn text(&self) -> &str {
        &self.text
    }

    /// The value with the variables `vars` (indexed as parsed); an error if it is not
    /// a finite number (`1/0`, `sqrt(-1)`).
    pub fn eval(&self, vars: &[f64]) -> Result<f64, String> {
        let x = eval(&self.node, vars);
        if x.is_finite() {
            Ok(x)
        } else {
            Err(format!("`{}` is {x}, not a finite number", self.text))
        }
    }
}

fn truth(x: f64) -> bool {
    x != 0.0 && !x.is_nan()
}

fn flag(b: bool) -> f64 {
    if b { 1.0 } else { 0.0 }
}

fn eval(n: &Node, vars: &[f64]) -> f64 {
    match n {
        Node::Num(x) => *x,
        Node::Var(i) => vars.get(*i).copied().unwrap_or(f64::NAN),
        Node::Neg(a) => -eval(a, vars),
        Node::Not(a) => flag(!truth(eval(a, vars))),
        Node::Bin(op, a, b) => {
            let x = eval(a, vars);
            // Short-circuit, as a reader of `a || b` expects.
            match op {
                BinOp::Or if truth(x) => return 1.0,
                BinOp::And if !truth(x) => return 0.0,
                _ => {}
            }
            let y = eval(b, vars);
            match op {
                BinOp::Or | BinOp::And => flag(truth(y)),
                BinOp::Eq => flag(x == y),
                BinOp::Ne => flag(x != y),
                BinOp::Lt => flag(x < y),
                BinOp::Le => flag(x <= y),
                BinOp::Gt => flag(x > y),
                BinOp::Ge => flag(x >= y),
                BinOp::Add => x + y,
                BinOp::Sub => x - y,
                BinOp::Mul => x * y,
                BinOp::Div => x / y,
                BinOp::Rem => x % y,
                BinOp::Pow => x.powf(y),
            }
        }
        Node::Call(f, args) => {
            let a = |k: usize| args.get(k).map_or(f64::NAN, |n| eval(n, vars));
            match f {
                Func::Unary(g) => g(a(0)),
                Func::Binary(g) => g(a(0), a(1)),
                Func::If => {
                    if truth(a(0)) {
                        a(1)
                    } else {
                        a(2)
                    }
                }
                Func::Clamp => {
                    let (x, lo, hi) = (a(0), a(1), a(2));
                    if lo <= hi { x.clamp(lo, hi) } else { f64::NAN }
                }
            }
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
enum Kind {
    Num(f64),
    Ident(String),
    Op(&'static str),
}

impl fmt::Display for Kind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Kind::Num(x) => write!(f, "number {x}"),
            Kind::Ident(s) => write!(f, "name `{s}`"),
            Kind::Op(s) => write!(f, "`{s}`"),
        }
    }
}

#[derive(Debug, Clone)]
struct Token {
    kind: Kind,
    at: usize,
}

/// Operators, longest first so `<=` is not read as `<` `=`.
const OPS: [&str; 19] = [
    "&&", "||", "==", "!=", "<=", ">=", "<", ">", "+", "-", "*", "/", "%", "^", "(", ")", ",", "!",
    "**",
];

fn lex(text: &str) -> Result<Vec<Token>, ExprError> {
    let bytes = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        let c = bytes[i];
        if c.is_ascii_whitespace() {
            i += 1;
        } else if c.is_ascii_digit()
            || (c == b'.' && bytes.get(i + 1).is_some_and(u8::is_ascii_digit))
        {
            let start = i;
            while i < bytes.len() && (bytes[i].is_ascii_digit() || bytes[i] == b'.') {
                i += 1;
            }
            // An exponent: 1e-3, 2.5E6.
            if i < bytes.len() && (bytes[i] == b'e' || bytes[i] == b'E') {
                let mut j = i + 1;
                if j < bytes.len() && (bytes[j] == b'+' || bytes[j] == b'-') {
                    j += 1;
                }
                if j < bytes.len() && bytes[j].is_ascii_digit() {
                    i = j;
                    while i < bytes.len() && bytes[i].is_ascii_digit() {
                        i += 1;
                    }
                }
            }
            let s = &text[start..i];
            let x: f64 = s.parse().map_err(|_| ExprError {
                at: start,
                message: format!("`{s}` is not a number"),
            })?;
            out.push(Token {
                kind: Kind::Num(x),
                at: start,
            });
        } else if c.is_ascii_alphabetic() || c == b'_' {
            let start = i;
            while i < bytes.len() && (bytes[i].is_ascii_alphanumeric() || bytes[i] == b'_') {
                i += 1;
            }
            out.push(Token {
                kind: Kind::Ident(text[start..i].to_string()),
                at: start,
            });
        } else {
            // `**` is read as `^` (Python's power), listed last so `*` wins only alone.
            let rest = &text[i..];
            let op = ["**"]
                .into_iter()
                .chain(OPS)
                .find(|op| rest.starts_with(op))
                .ok_or_else(|| ExprError {
                    at: i,
                    message: format!(
                        "unexpected character `{}` (expressions use numbers, parameter \
                         names, + - * / % ^, comparisons, && || ! and functions)",
                        rest.chars().next().unwrap_or('?')
                    ),
                })?;
            out.push(Token {
                kind: Kind::Op(if op == "**" { "^" } else { op }),
                at: i,
            });
            i += op.len();
        }
    }
    Ok(out)
}

struct Parser<'a> {
    tokens: &'a [Token],
    pos: usize,
    var: &'a dyn Fn(&str) -> Option<usize>,
    known: &'a [&'a str],
    end: usize,
}

impl Parser<'_> {
    fn peek_op(&self) -> Option<&'static str> {
        match self.tokens.get(self.pos) {
            Some(Token {
                kind: Kind::Op(op), ..
            }) => Some(op),
            _ => None,
        }
    }

    fn here(&self) -> usize {
        self.tokens.get(self.pos).map_or(self.end, |t| t.at)
    }

    fn expect(&mut self, op: &str) -> Result<(), ExprError> {
        if self.peek_op() == Some(op) {
            self.pos += 1;
            Ok(())
        } else {
            Err(ExprError {
                at: self.here(),
                message: match self.tokens.get(self.pos) {
                    Some(t) => format!("expected `{op}`, found {}", t.kind),
                    None => format!("expected `{op}`, found the end"),
                },
            })
        }
    }

    /// One left-associative precedence level over `next`.
    fn level(
        &mut self,
        ops: &[(&str, BinOp)],
        next: fn(&mut Self) -> Result<Node, ExprError>,
    ) -> Result<Node, ExprError> {
        let mut lhs = next(self)?;
        while let Some(op) = self.peek_op() {
            let Some(&(_, bin)) = ops.iter().find(|(o, _)| *o == op) else {
                break;
            };
            self.pos += 1;
            let rhs = next(self)?;
            lhs = Node::Bin(bin, Box::new(lhs), Box::new(rhs));
        }
        Ok(lhs)
    }

    fn or(&mut self) -> Result<Node, ExprError> {
        self.level(&[("||", BinOp::Or)], Self::and)
    }
    fn and(&mut self) -> Result<Node, ExprError> {
        self.level(&[("&&", BinOp::And)], Self::comparison)
    }
    fn comparison(&mut self) -> Result<Node, ExprError> {
        self.level(
            &[
                ("==", BinOp::Eq),
                ("!=", BinOp::Ne),
                ("<", BinOp::Lt),
                ("<=", BinOp::Le),
                (">", BinOp::Gt),
                (">=", BinOp::Ge),
            ],
            Self::additive,
        )
    }
    fn additive(&mut self) -> Result<Node, ExprError> {
        self.level(
            &[("+", BinOp::Add), ("-", BinOp::Sub)],
            Self::multiplicative,
        )
    }
    fn multiplicative(&mut self) -> Result<Node, ExprError> {
        self.level(
            &[("*", BinOp::Mul), ("/", BinOp::Div), ("%", BinOp::Rem)],
            Self::unary,
        )
    }
    fn unary(&mut self) -> Result<Node, ExprError> {
        match self.peek_op() {
            Some("-") => {
                self.pos += 1;
                Ok(Node::Neg(Box::new(self.unary()?)))
            }
            Some("+") => {
                self.pos += 1;
                self.unary()
            }
            Some("!") => {
                self.pos += 1;
                Ok(Node::Not(Box::new(self.unary()?)))
            }
            _ => self.power(),
        }
    }
    /// `a ^ b`, right-associative, binding tighter than a unary minus on its left
    /// (`-2^2 = -4`, as in mathematics and Python).
    fn power(&mut self) -> Result<Node, ExprError> {
        let base = self.primary()?;
        if self.peek_op() == Some("^") {
            self.pos += 1;
            let exp = self.unary()?;
            return Ok(Node::Bin(BinOp::Pow, Box::new(base), Box::new(exp)));
        }
        Ok(base)
    }
    fn primary(&mut self) -> Result<Node, ExprError> {
        let at = self.here();
        let Some(t) = self.tokens.get(self.pos) else {
            return Err(ExprError {
                at,
                message: "expected a value, found the end".into(),
            });
        };
        self.pos += 1;
        match &t.kind {
            Kind::Num(x) => Ok(Node::Num(*x)),
            Kind::Op("(") => {
                let inner = self.or()?;
                self.expect(")")?;
                Ok(inner)
            }
            Kind::Ident(name) if self.peek_op() == Some("(") => {
                let f = function(name).ok_or_else(|| ExprError {
                    at,
                    message: format!("unknown function `{name}` (functions: {FUNCTIONS})"),
                })?;
                self.pos += 1;
                let mut args = Vec::new();
                if self.peek_op() != Some(")") {
                    args.push(self.or()?);
                    while self.peek_op() == Some(",") {
                        self.pos += 1;
                        args.push(self.or()?);
                    }
                }
                self.expect(")")?;
                if args.len() != f.arity() {
                    return Err(ExprError {
                        at,
                        message: format!(
                            "`{name}` takes {} argument(s), got {}",
                            f.arity(),
                            args.len()
                        ),
                    });
                }
                Ok(Node::Call(f, args))
            }
            Kind::Ident(name) => match name.as_str() {
                "pi" | "PI" => Ok(Node::Num(std::f64::consts::PI)),
                "true" => Ok(Node::Num(1.0)),
                "false" => Ok(Node::Num(0.0)),
                _ => (self.var)(name).map(Node::Var).ok_or_else(|| ExprError {
                    at,
                    message: if self.known.is_empty() {
                        format!("unknown name `{name}` (this campaign has no parameters)")
                    } else {
                        format!(
                            "unknown parameter `{name}` (parameters: {})",
                            self.known.join(", ")
                        )
                    },
                }),
            },
            other => Err(ExprError {
                at,
                message: format!("expected a value, found {other}"),
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn value(text: &str, x: f64, y: f64) -> Result<f64, String> {
        let names = ["x", "y"];
        let var = |n: &str| names.iter().position(|k| *k == n);
        Expr::parse(text, &var, &names)
            .map_err(|e| e.to_string())?
            .eval(&[x, y])
    }

    #[test]
    fn precedence_and_semantics_are_those_a_physicist_expects() {
        let cases = [
            ("7/2", 3.5),
            ("x > 3 || y > 2", 1.0),
            ("x > 3 && y < 2", 1.0),
            ("1 + 2 * 3", 7.0),
            ("(1 + 2) * 3", 9.0),
            ("-2^2", -4.0),
            ("2^3^2", 512.0),
            ("2**3", 8.0),
            ("x % 4", 2.0),
            ("if(x >= 6, 115200, 9600)", 115200.0),
            ("!(x == 6)", 0.0),
            ("x != 6 || !0", 1.0),
            ("sind(30)", 0.5),
            ("hypot(3, 4)", 5.0),
            ("max(x, y) - min(x, y)", 4.5),
            ("clamp(x, 0, 5)", 5.0),
            ("1e-3 * 12", 0.012),
            ("2.5E1", 25.0),
            ("deg(pi)", 180.0),
        ];
        for (text, want) in cases {
            let got = value(text, 6.0, 1.5).unwrap_or(f64::NAN);
            assert!((got - want).abs() < 1e-12, "{text}: {got} != {want}");
        }
    }

    #[test]
    fn errors_name_the_column_and_what_was_expected() {
        let err = |t: &str| value(t, 1.0, 1.0).err().unwrap_or_default();
        assert!(err("x +").contains("found the end"), "{}", err("x +"));
        assert!(err("z * 2").contains("unknown parameter `z` (parameters: x, y)"));
        assert!(err("z * 2").contains("column 1"));
        assert!(err("x * foo(2)").contains("unknown function `foo`"));
        assert!(err("x * foo(2)").contains("column 5"));
        assert!(err("min(1)").contains("takes 2 argument(s), got 1"));
        assert!(err("(x + 1").contains("expected `)`"));
        assert!(err("x $ 1").contains("unexpected character `$`"));
        assert!(err("x 1").contains("after a complete expression"));
        assert!(err("1/0").contains("not a finite number"));
        assert!(err("sqrt(-1)").contains("not a finite number"));
        assert!(err("").contains("expected a value"));
    }
}
