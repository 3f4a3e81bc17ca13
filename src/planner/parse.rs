//! The PDDL reader: a `nom` tokenizer builds S-expressions with spans (iteratively, with a
//! depth cap, so hostile input cannot overflow the stack), then a structural pass turns them
//! into the [`ast`](super::ast). Keywords and names are case-insensitive and stored lower-case.
//!
//! May depend on: `planner::ast`, `planner::error` (diagnostics), `planner::span`; `nom`.

use super::ast::*;
use super::error::Diag;
use super::span::Span;
use nom::bytes::complete::{take_till, take_while, take_while1};
use nom::{IResult, Parser};

/// Deepest nesting accepted; deeper input is an error, not a stack overflow.
const MAX_DEPTH: usize = 200;

type R<T> = Result<T, Diag>;

/// An S-expression with its span.
#[derive(Debug)]
pub(crate) enum Sx<'a> {
    Atom(&'a str, Span),
    List(Vec<Sx<'a>>, Span),
}

impl<'a> Sx<'a> {
    fn span(&self) -> Span {
        match self {
            Sx::Atom(_, s) | Sx::List(_, s) => *s,
        }
    }
    fn describe(&self) -> String {
        match self {
            Sx::Atom(t, _) => format!("`{t}`"),
            Sx::List(items, _) => match items.first() {
                Some(Sx::Atom(t, _)) => format!("`({t}`"),
                _ => "`(`".to_string(),
            },
        }
    }
    fn atom(&self) -> Option<&'a str> {
        match self {
            Sx::Atom(t, _) => Some(t),
            Sx::List(..) => None,
        }
    }
    fn is_kw(&self, kw: &str) -> bool {
        self.atom().is_some_and(|t| t.eq_ignore_ascii_case(kw))
    }
}

fn ws(i: &str) -> IResult<&str, &str> {
    take_while(|c: char| c.is_whitespace()).parse(i)
}

fn comment(i: &str) -> IResult<&str, &str> {
    take_till(|c: char| c == '\n').parse(i)
}

/// A name, keyword, variable or number. A `?` inside a word starts a new one, as in Fast
/// Downward's lexer, so `(aircraft?a)` reads as `(aircraft ?a)`.
fn word(i: &str) -> IResult<&str, &str> {
    let stop = |c: char| c.is_whitespace() || c == '(' || c == ')' || c == ';';
    if let Some(rest) = i.strip_prefix('?') {
        let (r, w) = take_while(move |c: char| !stop(c) && c != '?').parse(rest)?;
        return Ok((r, &i[..w.len() + 1]));
    }
    take_while1(move |c: char| !stop(c) && c != '?').parse(i)
}

fn skip_trivia(mut i: &str) -> &str {
    loop {
        if let Ok((rest, _)) = ws(i) {
            i = rest;
        }
        if i.starts_with(';') {
            if let Ok((rest, _)) = comment(i) {
                i = rest;
            }
        } else {
            return i;
        }
    }
}

/// Reads all top-level S-expressions of `src`.
pub(crate) fn read_sexprs(src: &str) -> R<Vec<Sx<'_>>> {
    let mut stack: Vec<(usize, Vec<Sx<'_>>)> = Vec::new();
    let mut top = Vec::new();
    let mut i = src;
    loop {
        i = skip_trivia(i);
        let off = src.len() - i.len();
        if i.is_empty() {
            break;
        }
        if let Some(rest) = i.strip_prefix('(') {
            if stack.len() >= MAX_DEPTH {
                return Err(Diag::new(
                    Span::new(off, off + 1),
                    format!("nesting deeper than {MAX_DEPTH} levels"),
                ));
            }
            stack.push((off, Vec::new()));
            i = rest;
        } else if let Some(rest) = i.strip_prefix(')') {
            let Some((open, items)) = stack.pop() else {
                return Err(Diag::new(
                    Span::new(off, off + 1),
                    "unexpected `)` with no matching `(`",
                ));
            };
            let sx = Sx::List(items, Span::new(open, off + 1));
            match stack.last_mut() {
                Some((_, v)) => v.push(sx),
                None => top.push(sx),
            }
            i = rest;
        } else {
            let (rest, t) =
                word(i).map_err(|_| Diag::new(Span::new(off, off + 1), "unreadable character"))?;
            let sx = Sx::Atom(t, Span::new(off, off + t.len()));
            match stack.last_mut() {
                Some((_, v)) => v.push(sx),
                None => top.push(sx),
            }
            i = rest;
        }
    }
    if let Some((open, _)) = stack.last() {
        let end = src.len();
        return Err(Diag::expected(Span::new(end, end), "`)`", "end of file")
            .label(Span::new(*open, open + 1), "this `(` is never closed"));
    }
    Ok(top)
}

/// A cursor over the items of one list.
struct Cur<'b, 'a> {
    items: &'b [Sx<'a>],
    pos: usize,
    close: Span,
}

impl<'b, 'a> Cur<'b, 'a> {
    fn new(items: &'b [Sx<'a>], list_span: Span) -> Self {
        let end = list_span.end as usize;
        Cur {
            items,
            pos: 0,
            close: Span::new(end.saturating_sub(1), end),
        }
    }
    fn next(&mut self, what: &str) -> R<&'b Sx<'a>> {
        match self.items.get(self.pos) {
            Some(s) => {
                self.pos += 1;
                Ok(s)
            }
            None => Err(Diag::expected(self.close, what, "`)`")),
        }
    }
    fn peek(&self) -> Option<&'b Sx<'a>> {
        self.items.get(self.pos)
    }
    fn rest(&mut self) -> &'b [Sx<'a>] {
        let r = &self.items[self.pos.min(self.items.len())..];
        self.pos = self.items.len();
        r
    }
    fn done(&self) -> R<()> {
        match self.items.get(self.pos) {
            None => Ok(()),
            Some(s) => Err(Diag::expected(s.span(), "`)`", &s.describe())),
        }
    }
}

fn list<'b, 'a>(sx: &'b Sx<'a>, what: &str) -> R<Cur<'b, 'a>> {
    match sx {
        Sx::List(items, span) => Ok(Cur::new(items, *span)),
        Sx::Atom(t, span) => Err(Diag::expected(*span, what, &format!("`{t}`"))),
    }
}

fn keyword(sx: &Sx<'_>, kw: &str) -> R<()> {
    if sx.is_kw(kw) {
        Ok(())
    } else {
        Err(Diag::expected(
            sx.span(),
            &format!("`{kw}`"),
            &sx.describe(),
        ))
    }
}

fn name(sx: &Sx<'_>, what: &str) -> R<Ident> {
    match sx {
        Sx::Atom(t, span) if !t.starts_with('?') && !t.starts_with(':') => Ok(Ident {
            name: t.to_ascii_lowercase(),
            span: *span,
        }),
        _ => Err(Diag::expected(sx.span(), what, &sx.describe())),
    }
}

fn variable(sx: &Sx<'_>) -> R<Ident> {
    match sx {
        Sx::Atom(t, span) if t.len() > 1 && t.starts_with('?') => Ok(Ident {
            name: t[1..].to_ascii_lowercase(),
            span: *span,
        }),
        _ => Err(Diag::expected(
            sx.span(),
            "a variable `?name`",
            &sx.describe(),
        )),
    }
}

fn type_ref(sx: &Sx<'_>) -> R<TypeRef> {
    match sx {
        Sx::Atom(..) => Ok(TypeRef::Named(name(sx, "a type name")?)),
        Sx::List(_, _) => {
            let mut c = list(sx, "a type")?;
            keyword(c.next("`either`")?, "either")?;
            let mut ts = Vec::new();
            for t in c.rest() {
                ts.push(name(t, "a type name")?);
            }
            if ts.is_empty() {
                return Err(Diag::expected(c.close, "a type name", "`)`"));
            }
            Ok(TypeRef::Either(ts))
        }
    }
}

/// `a b - t c - (either u v) d` (names or `?variables`).
fn typed_list(items: &[Sx<'_>], vars: bool) -> R<Vec<Typed>> {
    let mut out = Vec::new();
    let mut pending: Vec<Ident> = Vec::new();
    let mut i = 0;
    while i < items.len() {
        let sx = &items[i];
        if sx.is_kw("-") {
            let Some(t) = items.get(i + 1) else {
                let e = sx.span().end as usize;
                return Err(Diag::expected(
                    Span::new(e, e + 1),
                    "a type after `-`",
                    "`)`",
                ));
            };
            if pending.is_empty() {
                return Err(Diag::new(sx.span(), "`-` with no names before it"));
            }
            let ty = type_ref(t)?;
            for n in pending.drain(..) {
                out.push(Typed {
                    name: n,
                    ty: ty.clone(),
                });
            }
            i += 2;
            continue;
        }
        let n = if vars {
            variable(sx)?
        } else {
            name(sx, "a name")?
        };
        pending.push(n);
        i += 1;
    }
    for n in pending {
        out.push(Typed {
            name: n,
            ty: TypeRef::object(),
        });
    }
    Ok(out)
}

fn term(sx: &Sx<'_>) -> R<Term> {
    match sx {
        Sx::Atom(t, _) if t.starts_with('?') => Ok(Term::Var(variable(sx)?)),
        Sx::Atom(..) => Ok(Term::Const(name(sx, "a term")?)),
        Sx::List(..) => Err(Diag::new(
            sx.span(),
            "not supported: function terms as arguments",
        )),
    }
}

fn atom_of(items: &[Sx<'_>], span: Span) -> R<Atom> {
    let mut c = Cur::new(items, span);
    let predicate = name(c.next("a predicate name")?, "a predicate name")?;
    let mut args = Vec::new();
    for a in c.rest() {
        args.push(term(a)?);
    }
    Ok(Atom {
        predicate,
        args,
        span,
    })
}

fn atom(sx: &Sx<'_>) -> R<Atom> {
    match sx {
        Sx::List(items, span) => atom_of(items, *span),
        Sx::Atom(t, span) => Err(Diag::expected(*span, "an atom `(...)`", &format!("`{t}`"))),
    }
}

fn one_more<'b, 'a>(c: &mut Cur<'b, 'a>, what: &str) -> R<&'b Sx<'a>> {
    let s = c.next(what)?;
    c.done()?;
    Ok(s)
}

/// A keyword form `(head ...)` (`what` names it in errors, `head_what` its head): a cursor
/// after the head, the items, the span and the lower-case head; `None` for `()`.
type Form<'b, 'a> = (Cur<'b, 'a>, &'b [Sx<'a>], Span, String);

fn form<'b, 'a>(sx: &'b Sx<'a>, what: &str, head_what: &str) -> R<Option<Form<'b, 'a>>> {
    let Sx::List(items, span) = sx else {
        return Err(Diag::expected(sx.span(), what, &sx.describe()));
    };
    let mut c = Cur::new(items, *span);
    let Some(head) = c.peek() else {
        return Ok(None);
    };
    let Some(h) = head.atom() else {
        return Err(Diag::expected(head.span(), head_what, "`(`"));
    };
    c.pos = 1;
    Ok(Some((c, items, *span, h.to_ascii_lowercase())))
}

/// A variable list `(?x - t ...)`, the next item of `c`.
fn var_list(c: &mut Cur<'_, '_>) -> R<Vec<Typed>> {
    let vars = c.next("a variable list `(?x - t)`")?;
    let Sx::List(vitems, _) = vars else {
        return Err(Diag::expected(
            vars.span(),
            "a variable list `(?x - t)`",
            &vars.describe(),
        ));
    };
    typed_list(vitems, true)
}

fn condition(sx: &Sx<'_>) -> R<Condition> {
    let Some((mut c, items, span, h)) =
        form(sx, "a condition `(...)`", "a predicate or connective")?
    else {
        return Ok(Condition::And(Vec::new()));
    };
    match h.as_str() {
        "and" | "or" => {
            let parts = c.rest().iter().map(condition).collect::<R<Vec<_>>>()?;
            Ok(if h == "and" {
                Condition::And(parts)
            } else {
                Condition::Or(parts)
            })
        }
        "not" => {
            let inner = one_more(&mut c, "a condition")?;
            Ok(Condition::Not(Box::new(condition(inner)?)))
        }
        "imply" => {
            let a = condition(c.next("a condition")?)?;
            let b = condition(one_more(&mut c, "a condition")?)?;
            Ok(Condition::Imply(Box::new(a), Box::new(b)))
        }
        "exists" | "forall" => {
            let vars = var_list(&mut c)?;
            let body = condition(one_more(&mut c, "a condition")?)?;
            Ok(if h == "exists" {
                Condition::Exists(vars, Box::new(body))
            } else {
                Condition::Forall(vars, Box::new(body))
            })
        }
        "=" => {
            let a = c.next("a term")?;
            let b = one_more(&mut c, "a term")?;
            if matches!(a, Sx::List(..)) || matches!(b, Sx::List(..)) {
                return Err(Diag::new(span, "not supported: numeric comparisons"));
            }
            Ok(Condition::Equal(term(a)?, term(b)?))
        }
        "<" | ">" | "<=" | ">=" => Err(Diag::new(span, "not supported: numeric comparisons")),
        "preference" => Err(Diag::new(span, "not supported: preferences")),
        _ => Ok(Condition::Atom(atom_of(items, span)?)),
    }
}

fn num_expr(sx: &Sx<'_>) -> R<NumExpr> {
    match sx {
        Sx::Atom(t, span) => t
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .map(NumExpr::Number)
            .ok_or_else(|| Diag::expected(*span, "a number or `(function ...)`", &sx.describe())),
        Sx::List(items, span) => {
            if let Some(h) = items.first().and_then(|h| h.atom())
                && matches!(h, "+" | "-" | "*" | "/")
            {
                return Err(Diag::new(*span, "not supported: arithmetic expressions"));
            }
            Ok(NumExpr::Fluent(atom_of(items, *span)?))
        }
    }
}

fn effect(sx: &Sx<'_>) -> R<Effect> {
    let Some((mut c, items, span, h)) =
        form(sx, "an effect `(...)`", "a predicate or effect keyword")?
    else {
        return Ok(Effect::And(Vec::new()));
    };
    match h.as_str() {
        "and" => Ok(Effect::And(
            c.rest().iter().map(effect).collect::<R<Vec<_>>>()?,
        )),
        "not" => Ok(Effect::Delete(atom(one_more(&mut c, "an atom")?)?)),
        "forall" => {
            let vars = var_list(&mut c)?;
            let body = effect(one_more(&mut c, "an effect")?)?;
            Ok(Effect::Forall(vars, Box::new(body)))
        }
        "when" => {
            let cond = condition(c.next("a condition")?)?;
            let body = effect(one_more(&mut c, "an effect")?)?;
            Ok(Effect::When(cond, Box::new(body)))
        }
        "increase" => {
            let target = atom(c.next("a function term such as `(total-cost)`")?)?;
            let value = num_expr(one_more(&mut c, "a number or `(function ...)`")?)?;
            Ok(Effect::Increase(target, value))
        }
        "decrease" | "assign" | "scale-up" | "scale-down" => Err(Diag::new(
            span,
            format!("not supported: numeric effect `{h}` (only `increase` of the total cost)"),
        )),
        _ => Ok(Effect::Add(atom_of(items, span)?)),
    }
}

/// The requirement flags shelfbot knows.
pub(crate) const REQUIREMENTS: &[&str] = &[
    "strips",
    "typing",
    "negative-preconditions",
    "disjunctive-preconditions",
    "equality",
    "existential-preconditions",
    "universal-preconditions",
    "quantified-preconditions",
    "conditional-effects",
    "adl",
    "derived-predicates",
    "action-costs",
    "fluents",
    "numeric-fluents",
];

/// Requirements whose features shelfbot does not plan with. Declaring one is a warning (the
/// feature itself is an error where the domain uses it: a `:durative-action`, a preference,
/// a timed initial literal, `:constraints`, an object fluent).
pub(crate) const UNSUPPORTED_REQUIREMENTS: &[&str] = &[
    "durative-actions",
    "duration-inequalities",
    "continuous-effects",
    "timed-initial-literals",
    "preferences",
    "constraints",
    "object-fluents",
];

/// The requirement flags, lower-cased, without the colon, each with its span. Unknown and
/// unsupported flags are kept: `check` warns about them (a flag alone changes no meaning).
fn requirements(c: &mut Cur<'_, '_>) -> R<Vec<Ident>> {
    let mut out = Vec::new();
    for r in c.rest() {
        let Some(t) = r.atom().filter(|t| t.starts_with(':')) else {
            return Err(Diag::expected(
                r.span(),
                "a requirement such as `:strips`",
                &r.describe(),
            ));
        };
        out.push(Ident {
            name: t[1..].to_ascii_lowercase(),
            span: r.span(),
        });
    }
    Ok(out)
}

fn predicate_decl(sx: &Sx<'_>) -> R<PredicateDecl> {
    let mut c = list(sx, "a predicate declaration `(name ?x - t)`")?;
    let name = name(c.next("a predicate name")?, "a predicate name")?;
    let params = typed_list(c.rest(), true)?;
    Ok(PredicateDecl { name, params })
}

fn action(c: &mut Cur<'_, '_>, span: Span) -> R<Action> {
    let name = name(c.next("an action name")?, "an action name")?;
    let mut a = Action {
        name,
        params: Vec::new(),
        precondition: None,
        effect: None,
        span,
    };
    while let Some(k) = c.peek() {
        c.pos += 1;
        let key = k.atom().map(|t| t.to_ascii_lowercase());
        match key.as_deref() {
            Some(":parameters") => {
                let v = c.next("a parameter list `(?x - t)`")?;
                let Sx::List(items, _) = v else {
                    return Err(Diag::expected(
                        v.span(),
                        "a parameter list `(?x - t)`",
                        &v.describe(),
                    ));
                };
                a.params = typed_list(items, true)?;
            }
            Some(":precondition") => {
                let v = c.next("a precondition")?;
                a.precondition = Some(condition(v)?);
            }
            Some(":effect") => {
                let v = c.next("an effect")?;
                a.effect = Some(effect(v)?);
            }
            _ => {
                return Err(Diag::expected(
                    k.span(),
                    "`:parameters`, `:precondition` or `:effect`",
                    &k.describe(),
                ))
            }
        }
    }
    Ok(a)
}

fn header<'b, 'a>(top: &'b [Sx<'a>], kind: &str) -> R<(Cur<'b, 'a>, Ident)> {
    let Some(first) = top.first() else {
        return Err(Diag::expected(Span::new(0, 0), "`(define`", "end of file"));
    };
    if let Some(extra) = top.get(1) {
        return Err(Diag::new(
            extra.span(),
            format!(
                "unexpected {} after the {kind} definition",
                extra.describe()
            ),
        ));
    }
    let mut c = list(first, "`(define`")?;
    keyword(c.next("`define`")?, "define")?;
    let h = c.next(&format!("`({kind} NAME)`"))?;
    let mut hc = list(h, &format!("`({kind} NAME)`"))?;
    keyword(hc.next(&format!("`{kind}`"))?, kind)?;
    let n = name(
        hc.next(&format!("a {kind} name"))?,
        &format!("a {kind} name"),
    )?;
    hc.done()?;
    Ok((c, n))
}

fn section_head<'b, 'a>(sx: &'b Sx<'a>) -> R<(Cur<'b, 'a>, String, Span)> {
    let mut c = list(sx, "a section `(:keyword ...)`")?;
    let k = c.next("a section keyword")?;
    let Some(t) = k.atom().filter(|t| t.starts_with(':')) else {
        return Err(Diag::expected(
            k.span(),
            "a section keyword such as `:action`",
            &k.describe(),
        ));
    };
    Ok((c, t.to_ascii_lowercase(), k.span()))
}

/// Parses a domain's syntax (no meaning checks).
/// One condition on its own (a goal template): exactly one S-expression.
pub(crate) fn condition_text(src: &str) -> R<Condition> {
    let top = read_sexprs(src)?;
    match top.as_slice() {
        [one] => condition(one),
        [] => Err(Diag::expected(
            Span::new(src.len(), src.len()),
            "a condition `(...)`",
            "nothing",
        )),
        [_, second, ..] => Err(Diag::new(
            second.span(),
            "expected one condition, found a second one",
        )),
    }
}

pub(crate) fn domain(src: &str) -> R<Domain> {
    let top = read_sexprs(src)?;
    let (mut c, dname) = header(&top, "domain")?;
    let mut d = Domain {
        name: dname.name,
        ..Domain::default()
    };
    for s in c.rest() {
        let (mut sc, key, kspan) = section_head(s)?;
        match key.as_str() {
            ":requirements" => d.requirements.extend(requirements(&mut sc)?),
            ":types" => d.types.extend(typed_list(sc.rest(), false)?),
            ":constants" => d.constants.extend(typed_list(sc.rest(), false)?),
            ":predicates" => {
                for p in sc.rest() {
                    d.predicates.push(predicate_decl(p)?);
                }
            }
            ":functions" => {
                let items = sc.rest();
                let mut i = 0;
                while i < items.len() {
                    if items[i].is_kw("-") {
                        match items.get(i + 1) {
                            Some(t) if t.is_kw("number") => {}
                            Some(t) => {
                                return Err(Diag::new(
                                    t.span(),
                                    "not supported: object fluents (functions must be `- number`)",
                                ))
                            }
                            None => {
                                return Err(Diag::expected(sc.close, "`number` after `-`", "`)`"))
                            }
                        }
                        i += 2;
                        continue;
                    }
                    d.functions.push(predicate_decl(&items[i])?);
                    i += 1;
                }
            }
            ":action" => d.actions.push(action(&mut sc, s.span())?),
            ":derived" => {
                let head = predicate_decl(sc.next("a derived predicate `(name ?x - t)`")?)?;
                let body = condition(one_more(&mut sc, "a condition")?)?;
                d.derived.push(Derived { head, body });
            }
            ":durative-action" => {
                return Err(Diag::new(kspan, "not supported: durative actions"));
            }
            ":constraints" => return Err(Diag::new(kspan, "not supported: constraints")),
            _ => {
                return Err(Diag::expected(
                    kspan,
                    "a domain section (`:requirements`, `:types`, `:constants`, `:predicates`, `:functions`, `:action`, `:derived`)",
                    &format!("`{key}`"),
                ))
            }
        }
    }
    Ok(d)
}

/// Parses a problem's syntax (no meaning checks).
pub(crate) fn problem(src: &str) -> R<Problem> {
    let top = read_sexprs(src)?;
    let (mut c, pname) = header(&top, "problem")?;
    let mut p = Problem {
        name: pname.name,
        ..Problem::default()
    };
    let mut seen_domain = false;
    for s in c.rest() {
        let (mut sc, key, kspan) = section_head(s)?;
        match key.as_str() {
            ":domain" => {
                p.domain = name(one_more(&mut sc, "a domain name")?, "a domain name")?.name;
                seen_domain = true;
            }
            ":requirements" => p.requirements.extend(requirements(&mut sc)?),
            ":objects" => p.objects.extend(typed_list(sc.rest(), false)?),
            ":init" => {
                for e in sc.rest() {
                    let mut ec = list(e, "an initial fact `(p a b)`")?;
                    let Some(h) = ec.peek() else {
                        return Err(Diag::expected(e.span(), "an initial fact `(p a b)`", "`()`"));
                    };
                    if h.is_kw("=") {
                        ec.pos = 1;
                        let f = atom(ec.next("a function term `(f a b)`")?)?;
                        let v = one_more(&mut ec, "a number")?;
                        let NumExpr::Number(v) = num_expr(v)? else {
                            return Err(Diag::expected(v.span(), "a number", &v.describe()));
                        };
                        if f.args.iter().any(|t| matches!(t, Term::Var(_))) {
                            return Err(Diag::new(f.span, "variables are not allowed in `:init`"));
                        }
                        p.init.push(InitEntry::Assign(f, v));
                    } else if h.is_kw("not") {
                        // Closed world: a negative initial literal states what is already so.
                        ec.pos = 1;
                        atom(one_more(&mut ec, "an atom")?)?;
                    } else if h.is_kw("at")
                        && ec.items.len() == 3
                        && matches!(ec.items[2], Sx::List(..))
                        && ec.items[1].atom().is_some_and(|t| t.parse::<f64>().is_ok())
                    {
                        // `(at 10 (p a))`; `(at 1)` is the fact `at` of an object named `1`
                        return Err(Diag::new(e.span(), "not supported: timed initial literals"));
                    } else {
                        let a = atom(e)?;
                        if let Some(Term::Var(v)) = a.args.iter().find(|t| matches!(t, Term::Var(_))) {
                            return Err(Diag::new(v.span, "variables are not allowed in `:init`"));
                        }
                        p.init.push(InitEntry::Atom(a));
                    }
                }
            }
            ":goal" => p.goal = Some(condition(one_more(&mut sc, "a goal condition")?)?),
            ":metric" => {
                let dir = sc.next("`minimize`")?;
                if dir.is_kw("maximize") {
                    return Err(Diag::new(dir.span(), "not supported: `maximize` metrics"));
                }
                keyword(dir, "minimize")?;
                p.metric = Some(Metric::Minimize(num_expr(one_more(&mut sc, "a metric expression")?)?));
            }
            ":length" => {}
            ":constraints" => return Err(Diag::new(kspan, "not supported: constraints")),
            _ => {
                return Err(Diag::expected(
                    kspan,
                    "a problem section (`:domain`, `:requirements`, `:objects`, `:init`, `:goal`, `:metric`)",
                    &format!("`{key}`"),
                ))
            }
        }
    }
    if !seen_domain {
        return Err(Diag::expected(c.close, "a `(:domain NAME)` section", "`)`"));
    }
    Ok(p)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sexprs_have_spans() {
        let src = "(a (b c)) ; x\n(d)";
        let t = read_sexprs(src).unwrap();
        assert_eq!(t.len(), 2);
        assert_eq!(t[1].span(), Span::new(14, 17));
    }

    #[test]
    fn unclosed_paren_points_at_eof() {
        let e = read_sexprs("(a (b c)").unwrap_err();
        assert_eq!(e.span, Span::new(8, 8));
        assert_eq!(e.labels[0].0, Span::new(0, 1));
    }

    #[test]
    fn deep_nesting_is_an_error() {
        let src = "(".repeat(10_000);
        assert!(read_sexprs(&src).unwrap_err().message.contains("nesting"));
    }
}
