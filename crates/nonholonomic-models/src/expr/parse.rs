//! Recursive-descent parser: tokens → nodes of a [`Graph`], with a depth limit.
//!
//! ```text
//! sum      := product (('+' | '-') product)*        left-associative
//! product  := signed (('*' | '/') signed)*          left-associative
//! signed   := ('-' | '+') signed | power            -x^2 = -(x^2)
//! power    := prefix ('^' operand)*                 left-associative: a^b^c = (a^b)^c
//! operand  := ('-' | '+') operand | prefix          2^-x = 2^(-x), sin -x = sin(-x)
//! prefix   := FUNCTION operand | primary            sin x^2 = (sin x)^2
//! primary  := NUMBER | NAME | 'pi' | '(' sum ')'
//! ```

use super::graph::{Bin, Graph, Node};
use super::lex::{Tok, Token, tokens};
use super::{ErrorKind, ExprError, Func, MAX_DEPTH};

struct Parser<'a, R> {
    text: &'a str,
    toks: Vec<Token>,
    pos: usize,
    depth: usize,
    graph: &'a mut Graph,
    resolve: R,
}

/// Parse `text` into `graph`, resolving names (other than functions and `pi`)
/// with `resolve`; returns the node of the whole expression.
pub(crate) fn parse(
    text: &str,
    graph: &mut Graph,
    resolve: impl FnMut(&str) -> Option<u32>,
) -> Result<u32, ExprError> {
    let toks = tokens(text)?;
    if toks.len() == 1 {
        return Err(ExprError::new(text, 0, ErrorKind::Empty));
    }
    let mut p = Parser {
        text,
        toks,
        pos: 0,
        depth: 0,
        graph,
        resolve,
    };
    let root = p.sum()?;
    let t = p.peek();
    match t.tok {
        Tok::End => Ok(root),
        Tok::Close => Err(p.error(t, ErrorKind::Unmatched)),
        _ => Err(p.unexpected(t, "an operator (+ - * / ^) or the end")),
    }
}

impl<R: FnMut(&str) -> Option<u32>> Parser<'_, R> {
    fn peek(&self) -> Token {
        self.toks[self.pos.min(self.toks.len() - 1)]
    }

    fn bump(&mut self) -> Token {
        let t = self.peek();
        if t.tok != Tok::End {
            self.pos += 1;
        }
        t
    }

    fn error(&self, t: Token, kind: ErrorKind) -> ExprError {
        ExprError::new(self.text, t.start, kind)
    }

    fn unexpected(&self, t: Token, expected: &'static str) -> ExprError {
        self.error(
            t,
            ErrorKind::Unexpected {
                found: t.tok.describe(self.text, t.start, t.end),
                expected,
            },
        )
    }

    /// Enter one level of nesting (parenthesis, sign or function).
    fn descend(&mut self, t: Token) -> Result<(), ExprError> {
        self.depth += 1;
        if self.depth > MAX_DEPTH {
            return Err(self.error(t, ErrorKind::TooDeep));
        }
        Ok(())
    }

    fn sum(&mut self) -> Result<u32, ExprError> {
        let mut acc = self.product()?;
        loop {
            let op = match self.peek().tok {
                Tok::Plus => Bin::Add,
                Tok::Minus => Bin::Sub,
                _ => return Ok(acc),
            };
            self.bump();
            let rhs = self.product()?;
            acc = self.graph.push(Node::Bin(op, acc, rhs));
        }
    }

    fn product(&mut self) -> Result<u32, ExprError> {
        let mut acc = self.signed()?;
        loop {
            let op = match self.peek().tok {
                Tok::Star => Bin::Mul,
                Tok::Slash => Bin::Div,
                _ => return Ok(acc),
            };
            self.bump();
            let rhs = self.signed()?;
            acc = self.graph.push(Node::Bin(op, acc, rhs));
        }
    }

    /// A sign applied to what follows: to a whole power (`-x^2 = -(x^2)`),
    /// or, with `power = false`, to one operand (`2^-x`, `sin -x`).
    fn sign(&mut self, power: bool) -> Result<u32, ExprError> {
        let t = self.peek();
        let negate = match t.tok {
            Tok::Minus => true,
            Tok::Plus => false,
            _ if power => return self.power(),
            _ => return self.prefix(),
        };
        self.bump();
        self.descend(t)?;
        let inner = self.sign(power)?;
        self.depth -= 1;
        Ok(if negate {
            self.graph.push(Node::Neg(inner))
        } else {
            inner
        })
    }

    fn signed(&mut self) -> Result<u32, ExprError> {
        self.sign(true)
    }

    fn operand(&mut self) -> Result<u32, ExprError> {
        self.sign(false)
    }

    fn power(&mut self) -> Result<u32, ExprError> {
        let mut acc = self.prefix()?;
        while self.peek().tok == Tok::Caret {
            self.bump();
            let e = self.operand()?;
            acc = self.graph.push(Node::Pow(acc, e));
        }
        Ok(acc)
    }

    fn prefix(&mut self) -> Result<u32, ExprError> {
        let t = self.peek();
        if t.tok == Tok::Name
            && let Some(f) = Func::from_name(&self.text[t.start..t.end])
        {
            self.bump();
            let next = self.peek();
            if matches!(
                next.tok,
                Tok::End | Tok::Close | Tok::Star | Tok::Slash | Tok::Caret
            ) {
                return Err(self.unexpected(next, "the function's argument, e.g. sin(x)"));
            }
            self.descend(t)?;
            let arg = self.operand()?;
            self.depth -= 1;
            return Ok(self.graph.push(Node::Func(f, arg)));
        }
        self.primary()
    }

    fn primary(&mut self) -> Result<u32, ExprError> {
        let t = self.bump();
        match t.tok {
            Tok::Number(v) => Ok(self.graph.push(Node::Const(v))),
            Tok::Name => {
                let name = &self.text[t.start..t.end];
                if name == "pi" {
                    return Ok(self.graph.push(Node::Const(std::f64::consts::PI)));
                }
                let called = self.peek().tok == Tok::Open;
                match (self.resolve)(name) {
                    Some(_) if called => {
                        Err(self.error(t, ErrorKind::NotAFunction(name.to_string())))
                    }
                    Some(id) => Ok(id),
                    None if called => {
                        Err(self.error(t, ErrorKind::UnknownFunction(name.to_string())))
                    }
                    None => Err(self.error(t, ErrorKind::UnknownName(name.to_string()))),
                }
            }
            Tok::Open => {
                self.descend(t)?;
                let inner = self.sum()?;
                let close = self.bump();
                match close.tok {
                    Tok::Close => {}
                    Tok::End => {
                        return Err(self.error(t, ErrorKind::Unclosed));
                    }
                    _ => return Err(self.unexpected(close, "an operator (+ - * / ^) or ')'")),
                }
                self.depth -= 1;
                Ok(inner)
            }
            _ => Err(self.unexpected(t, "a number, a name, a function, '(' or a sign")),
        }
    }
}
