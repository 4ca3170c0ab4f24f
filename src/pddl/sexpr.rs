//! The lexical layer of PDDL: s-expressions with source positions. Names are case-insensitive (lower-cased
//! here), `;` starts a comment that runs to the end of the line, CR/LF and tabs are whitespace, and `)(` needs
//! no space; `?` starts a new token (`(at?x?y)` is `at ?x ?y`). Nesting is bounded so hostile input cannot overflow the stack.

use std::borrow::Cow;

use super::{PddlError, Pos};

/// Deepest nesting accepted (real domains stay below 20).
const MAX_DEPTH: usize = 256;

/// An s-expression: an atom (lower-cased; borrowed from the text when it is lower case there already, as
/// most PDDL is, so reading a file allocates once per list, not once per word) or a parenthesised list.
#[derive(Clone, Debug, PartialEq)]
pub enum SExpr<'a> {
    Atom(Cow<'a, str>, Pos),
    List(Vec<SExpr<'a>>, Pos),
}

impl<'a> SExpr<'a> {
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

    pub fn list(&self) -> Option<&[SExpr<'a>]> {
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
///
/// Written over bytes, with `char` decoding only for non-ASCII text: the parse is part of every `kitchen-sim
/// plan` process, and reading char by char through a peekable iterator cost 4x as much on the kitchen's files.
pub fn parse<'a>(text: &'a str, file: &str) -> Result<Vec<SExpr<'a>>, PddlError> {
    let mut stack: Vec<(Vec<SExpr<'a>>, Pos)> = Vec::new();
    let mut top = Vec::new();
    let mut line = 1u32;
    let mut col = 1u32;
    let bytes = text.as_bytes();
    let err = |pos: Pos, msg: String| PddlError::at(file, pos, msg);
    // The character at byte `i` and its length in bytes.
    let char_at = |i: usize| -> (char, usize) {
        if bytes[i] < 0x80 {
            (bytes[i] as char, 1)
        } else {
            let c = text[i..].chars().next().expect("a char starts here");
            (c, c.len_utf8())
        }
    };
    let mut i = 0;
    while i < bytes.len() {
        let pos = Pos { line, col };
        let (c, n) = char_at(i);
        match c {
            '\n' => {
                i += 1;
                line += 1;
                col = 1;
            }
            c if c.is_whitespace() => {
                i += n;
                col += 1;
            }
            ';' => {
                i = bytes[i..].iter().position(|&b| b == b'\n').map_or(bytes.len(), |k| i + k);
            }
            '(' => {
                i += 1;
                col += 1;
                if stack.len() >= MAX_DEPTH {
                    return Err(err(pos, format!("nesting deeper than {MAX_DEPTH} levels")));
                }
                stack.push((Vec::new(), pos));
            }
            ')' => {
                i += 1;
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
                let start = i;
                while i < bytes.len() {
                    let b = bytes[i];
                    if b < 0x80 {
                        // ASCII, byte by byte (`char::is_whitespace` also counts the vertical tab 0x0b).
                        if b.is_ascii_whitespace() || matches!(b, 0x0b | b'(' | b')' | b';') || (b == b'?' && i > start)
                        {
                            break;
                        }
                        if b.is_ascii_control() {
                            return Err(err(
                                Pos { line, col },
                                format!("unexpected control character {:?}", b as char),
                            ));
                        }
                        i += 1;
                        col += 1;
                        continue;
                    }
                    let (c, n) = char_at(i);
                    // `?` starts a token (PDDL's lexical rules: `(at?x)` is `at` then `?x`).
                    if c.is_whitespace() || c == '(' || c == ')' || c == ';' || (c == '?' && i > start) {
                        break;
                    }
                    if c.is_control() {
                        return Err(err(Pos { line, col }, format!("unexpected control character {:?}", c)));
                    }
                    i += n;
                    col += 1;
                }
                let word = &text[start..i];
                let s = if !word.is_ascii() {
                    Cow::Owned(word.chars().flat_map(char::to_lowercase).collect())
                } else if word.bytes().any(|b| b.is_ascii_uppercase()) {
                    Cow::Owned(word.to_ascii_lowercase())
                } else {
                    Cow::Borrowed(word)
                };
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
    fn non_ascii_names_lower_case_and_count_as_one_column() {
        let v = parse("(ÉTÉ\u{00a0}Ωx ?Σ)", "t").unwrap();
        let l = v[0].list().unwrap();
        let words: Vec<_> = l.iter().map(|e| e.atom().unwrap().to_string()).collect();
        // U+00A0 is whitespace; every character lower-cases on its own (no final-sigma rule).
        assert_eq!(words, ["été", "ωx", "?σ"]);
        assert_eq!(l[1].pos(), Pos { line: 1, col: 6 });
        assert_eq!(l[2].pos(), Pos { line: 1, col: 9 });
        assert!(parse("(a\u{7}b)", "t").unwrap_err().to_string().contains("control character"));
    }

    #[test]
    fn reports_unbalanced() {
        assert!(parse("(a (b)", "t").unwrap_err().to_string().contains("never closed"));
        assert!(parse("(a))", "t").unwrap_err().to_string().contains("1:4"));
        let deep = "(".repeat(10_000);
        assert!(parse(&deep, "t").unwrap_err().to_string().contains("nesting"));
    }
}
