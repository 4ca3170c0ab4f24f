//! The lexical layer of PDDL: s-expressions with source positions. Names are case-insensitive (lower-cased
//! here), `;` starts a comment that runs to the end of the line, CR/LF and tabs are whitespace, and `)(` needs
//! no space; `?` starts a new token (`(at?x?y)` is `at ?x ?y`). Nesting is bounded so hostile input cannot overflow the stack.

use super::{PddlError, Pos};

/// Deepest nesting accepted (real domains stay below 20).
const MAX_DEPTH: usize = 256;

/// An s-expression: an atom (lower-cased) or a parenthesised list.
#[derive(Clone, Debug, PartialEq)]
pub enum SExpr {
    Atom(String, Pos),
    List(Vec<SExpr>, Pos),
}

impl SExpr {
    pub fn pos(&self) -> Pos {
        match self {
            SExpr::Atom(_, p) | SExpr::List(_, p) => *p,
        }
    }

    pub fn atom(&self) -> Option<&str> {
        match self {
            SExpr::Atom(s, _) => Some(s),
            SExpr::List(..) => None,
        }
    }

    pub fn list(&self) -> Option<&[SExpr]> {
        match self {
            SExpr::List(v, _) => Some(v),
            SExpr::Atom(..) => None,
        }
    }

    /// A short description for "expected ..., found ..." messages.
    pub fn describe(&self) -> String {
        match self {
            SExpr::Atom(s, _) => format!("`{s}`"),
            SExpr::List(v, _) => match v.first().and_then(|h| h.atom()) {
                Some(h) => format!("a list starting with `{h}`"),
                None if v.is_empty() => "an empty list `()`".to_string(),
                None => "a list".to_string(),
            },
        }
    }
}

/// Reads every top-level s-expression of a text.
pub fn parse(text: &str, file: &str) -> Result<Vec<SExpr>, PddlError> {
    let mut stack: Vec<(Vec<SExpr>, Pos)> = Vec::new();
    let mut top = Vec::new();
    let mut line = 1u32;
    let mut col = 1u32;
    let mut chars = text.chars().peekable();
    let err = |pos: Pos, msg: String| PddlError::at(file, pos, msg);
    while let Some(&c) = chars.peek() {
        let pos = Pos { line, col };
        match c {
            '\n' => {
                chars.next();
                line += 1;
                col = 1;
            }
            c if c.is_whitespace() => {
                chars.next();
                col += 1;
            }
            ';' => {
                while let Some(&c) = chars.peek() {
                    if c == '\n' {
                        break;
                    }
                    chars.next();
                }
            }
            '(' => {
                chars.next();
                col += 1;
                if stack.len() >= MAX_DEPTH {
                    return Err(err(pos, format!("nesting deeper than {MAX_DEPTH} levels")));
                }
                stack.push((Vec::new(), pos));
            }
            ')' => {
                chars.next();
                col += 1;
                let (items, start) =
                    stack.pop().ok_or_else(|| err(pos, "unbalanced `)`: no `(` is open here".into()))?;
                let e = SExpr::List(items, start);
                match stack.last_mut() {
                    Some((parent, _)) => parent.push(e),
                    None => top.push(e),
                }
            }
            _ => {
                let mut s = String::new();
                while let Some(&c) = chars.peek() {
                    // `?` starts a token (PDDL's lexical rules: `(at?x)` is `at` then `?x`).
                    if c.is_whitespace() || c == '(' || c == ')' || c == ';' || (c == '?' && !s.is_empty()) {
                        break;
                    }
                    if c.is_control() {
                        return Err(err(Pos { line, col }, format!("unexpected control character {:?}", c)));
                    }
                    s.extend(c.to_lowercase());
                    chars.next();
                    col += 1;
                }
                let e = SExpr::Atom(s, pos);
                match stack.last_mut() {
                    Some((parent, _)) => parent.push(e),
                    None => top.push(e),
                }
            }
        }
    }
    if let Some((_, start)) = stack.last() {
        return Err(err(*start, format!("this `(` is never closed (the file ends at line {line})")));
    }
    Ok(top)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_lists_comments_and_crlf() {
        let t = "(define (domain X) ; comment\r\n  (:predicates (p ?x )(q)))";
        let v = parse(t, "t").unwrap();
        assert_eq!(v.len(), 1);
        let l = v[0].list().unwrap();
        assert_eq!(l[0].atom(), Some("define"));
        assert_eq!(l[1].list().unwrap()[1].atom(), Some("x"));
        let preds = l[2].list().unwrap();
        assert_eq!(preds.len(), 3);
        assert_eq!(preds[2].pos(), Pos { line: 2, col: 23 });
    }

    #[test]
    fn a_question_mark_starts_a_token() {
        let v = parse("(aircraft?a ?b?c)", "t").unwrap();
        let words: Vec<_> = v[0].list().unwrap().iter().map(|e| e.atom().unwrap().to_string()).collect();
        assert_eq!(words, ["aircraft", "?a", "?b", "?c"]);
    }

    #[test]
    fn reports_unbalanced() {
        assert!(parse("(a (b)", "t").unwrap_err().to_string().contains("never closed"));
        assert!(parse("(a))", "t").unwrap_err().to_string().contains("1:4"));
        let deep = "(".repeat(10_000);
        assert!(parse(&deep, "t").unwrap_err().to_string().contains("nesting"));
    }
}
