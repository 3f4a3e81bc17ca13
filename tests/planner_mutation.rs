//! Bad input never panics: mutated PDDL (tokens deleted, inserted, swapped; truncation; random
//! bytes) gives either a valid parse or an error located inside the text.

use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed, TestRunner};
use shelfbot::planner::{check_files, parse_domain, parse_problem};

fn corpus() -> Vec<String> {
    let mut out = vec![
        std::fs::read_to_string("domains/retail.pddl").unwrap(),
        std::fs::read_to_string("domains/retail-example.pddl").unwrap(),
    ];
    let dir = std::env::var_os("SHELFBOT_PDDL_DATA")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| {
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/pddl")
        });
    for f in [
        "blocks/domain.pddl",
        "blocks/probBLOCKS-4-0.pddl",
        "miconic-fulladl/domain.pddl",
        "psr-small/p01-domain.pddl",
        "assembly/domain.pddl",
        "elevators-sat08-strips/domain.pddl",
        "elevators-sat08-strips/p01.pddl",
        "schedule/domain.pddl",
    ] {
        if let Ok(s) = std::fs::read_to_string(dir.join(f)) {
            out.push(s);
        }
    }
    out
}

fn tokens(s: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    for c in s.chars() {
        if c == '(' || c == ')' || c.is_whitespace() {
            if !cur.is_empty() {
                out.push(std::mem::take(&mut cur));
            }
            if !c.is_whitespace() {
                out.push(c.to_string());
            }
        } else {
            cur.push(c);
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

#[derive(Debug, Clone)]
enum Mutation {
    Delete(usize),
    Insert(usize, String),
    Swap(usize, usize),
    Truncate(usize),
    Bytes(usize, Vec<u8>),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let word = prop_oneof![
        Just("(".to_string()),
        Just(")".to_string()),
        Just("?x".to_string()),
        Just("-".to_string()),
        Just(":action".to_string()),
        Just("either".to_string()),
        Just("and".to_string()),
        Just("not".to_string()),
        Just("forall".to_string()),
        Just("=".to_string()),
        Just("12.5".to_string()),
        "[a-z]{1,6}",
    ];
    prop_oneof![
        any::<usize>().prop_map(Mutation::Delete),
        (any::<usize>(), word).prop_map(|(i, w)| Mutation::Insert(i, w)),
        (any::<usize>(), any::<usize>()).prop_map(|(i, j)| Mutation::Swap(i, j)),
        any::<usize>().prop_map(Mutation::Truncate),
        (any::<usize>(), proptest::collection::vec(any::<u8>(), 1..8))
            .prop_map(|(i, b)| Mutation::Bytes(i, b)),
    ]
}

fn apply(src: &str, ms: &[Mutation]) -> String {
    let mut toks = tokens(src);
    let mut text: Option<String> = None;
    for m in ms {
        let n = toks.len().max(1);
        match m {
            Mutation::Delete(i) if !toks.is_empty() => {
                toks.remove(i % n);
            }
            Mutation::Insert(i, w) => toks.insert(i % (toks.len() + 1), w.clone()),
            Mutation::Swap(i, j) if !toks.is_empty() => toks.swap(i % n, j % n),
            Mutation::Truncate(i) => toks.truncate(i % n),
            Mutation::Bytes(i, b) => {
                let mut bytes = toks.join(" ").into_bytes();
                let at = i % (bytes.len() + 1);
                bytes.splice(at..at, b.iter().copied());
                text = Some(String::from_utf8_lossy(&bytes).into_owned());
            }
            _ => {}
        }
    }
    text.unwrap_or_else(|| toks.join(" "))
}

#[test]
fn mutated_pddl_never_panics_and_errors_are_located() {
    let corpus = corpus();
    let mut runner = TestRunner::new(Config {
        cases: 400,
        rng_seed: RngSeed::Fixed(20261214),
        failure_persistence: None,
        ..Config::default()
    });
    let strat = (0..corpus.len(), proptest::collection::vec(mutation(), 1..4));
    let mut errors = 0usize;
    runner
        .run(&strat, |(k, ms)| {
            let src = apply(&corpus[k], &ms);
            let lines = src.lines().count().max(1) + 1;
            for r in [
                parse_domain(&src, "m.pddl").map(|_| ()),
                parse_problem(&src, "m.pddl").map(|_| ()),
            ] {
                if let Err(e) = r {
                    prop_assert!(e.line() >= 1 && e.line() <= lines, "{e}");
                    prop_assert!(e.column() >= 1, "{e}");
                    prop_assert!(e.span().end as usize <= src.len(), "{e}");
                    prop_assert!(!e.render().is_empty());
                }
            }
            for d in check_files(&src, "m.pddl", Some((&corpus[1], "p.pddl"))) {
                prop_assert!(d.line() >= 1);
                let _ = d.render();
            }
            Ok(())
        })
        .unwrap();
    // the mutations do produce errors (the test exercises error paths)
    for text in &corpus {
        if parse_domain(&apply(text, &[Mutation::Truncate(7)]), "m").is_err() {
            errors += 1;
        }
    }
    assert!(errors > 0);
}
