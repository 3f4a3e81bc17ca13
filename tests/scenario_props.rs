//! Property test of the scenario loader: random edits of a valid scenario never panic, and
//! every rejection names a line inside the file (or is an I/O-free structural error).

use proptest::prelude::*;
use shelfbot::scenario::{Scenario, ScenarioError};
use std::path::Path;

const GOOD: &str = include_str!("../scenarios/misplaced_item.yaml");

#[derive(Debug, Clone)]
enum Edit {
    Delete(usize, usize),
    Insert(usize, String),
    Truncate(usize),
    SwapLines(usize, usize),
}

fn apply(text: &str, e: &Edit) -> String {
    let b = text.as_bytes();
    let clamp = |i: usize| i.min(b.len());
    let bytes: Vec<u8> = match e {
        Edit::Delete(at, n) => {
            let (a, z) = (clamp(*at), clamp(at + n));
            [&b[..a], &b[z..]].concat()
        }
        Edit::Insert(at, s) => [&b[..clamp(*at)], s.as_bytes(), &b[clamp(*at)..]].concat(),
        Edit::Truncate(at) => b[..clamp(*at)].to_vec(),
        Edit::SwapLines(i, j) => {
            let mut lines: Vec<&str> = text.lines().collect();
            let n = lines.len();
            lines.swap(i % n, j % n);
            lines.join("\n").into_bytes()
        }
    };
    String::from_utf8_lossy(&bytes).into_owned()
}

fn edit() -> impl Strategy<Value = Edit> {
    let n = GOOD.len();
    prop_oneof![
        (0..n, 1usize..20).prop_map(|(a, k)| Edit::Delete(a, k)),
        (
            0..n,
            prop_oneof![
                Just(":".to_string()),
                Just("- ".to_string()),
                Just("\n  ".to_string()),
                Just("[".to_string()),
                Just("~".to_string()),
                Just("-1e999".to_string()),
                "[ -~]{0,8}".prop_map(|s| s),
            ]
        )
            .prop_map(|(a, s)| Edit::Insert(a, s)),
        (0..n).prop_map(Edit::Truncate),
        (0usize..200, 0usize..200).prop_map(|(i, j)| Edit::SwapLines(i, j)),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, .. ProptestConfig::default() })]
    #[test]
    fn mutated_scenarios_never_panic(edits in prop::collection::vec(edit(), 1..4)) {
        let mut text = GOOD.to_string();
        for e in &edits {
            text = apply(&text, e);
        }
        match Scenario::from_str(&text, Path::new("mutated.yaml")) {
            Ok(s) => prop_assert!(!s.world.rows.is_empty() || s.spec.shelves.iter().all(|sh| sh.rows.is_empty())),
            Err(e) => {
                let lines = text.lines().count() as u64 + 1;
                if let Some(line) = e.line() {
                    prop_assert!(line <= lines, "line {line} beyond the file: {e}");
                } else {
                    // only structural errors of the derived world may lack a line
                    prop_assert!(matches!(e, ScenarioError::Invalid { .. } | ScenarioError::Yaml { .. }), "{e}");
                }
                prop_assert!(!e.to_string().is_empty());
            }
        }
    }
}
