//! `docs/new-anomaly-type.md` is followed: its PDDL action and behaviour tree are the ones in
//! the code, its goal code is in `add_goal`, and its scenario runs and ends as it says.

mod common;

fn blocks(doc: &str, lang: &str) -> Vec<String> {
    let fence = format!("```{lang}\n");
    let mut out = Vec::new();
    let mut rest = doc;
    while let Some(i) = rest.find(&fence) {
        let body = &rest[i + fence.len()..];
        let end = body.find("```").expect("unclosed code block");
        out.push(body[..end].to_string());
        rest = &body[end..];
    }
    out
}

fn squash(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

fn doc() -> String {
    std::fs::read_to_string("docs/new-anomaly-type.md").unwrap()
}

#[test]
fn the_guide_shows_the_real_pddl_tree_and_goal_code() {
    let doc = doc();
    let pddl = blocks(&doc, "pddl");
    let domain = std::fs::read_to_string("domains/store.pddl").unwrap();
    assert_eq!(pddl.len(), 1);
    assert!(
        squash(&domain).contains(&squash(&pddl[0])),
        "PDDL block is not in store.pddl"
    );
    let xml = blocks(&doc, "xml");
    assert_eq!(xml.len(), 1);
    assert!(
        squash(shelfbot::skills::exec::ACTION_TREES).contains(&squash(&xml[0])),
        "tree is not in ACTION_TREES"
    );
    let rust = blocks(&doc, "rust");
    assert_eq!(rust.len(), 2);
    // the detection snippet is the rule's own example (what it asserts holds)
    assert!(rust[0].contains("is_misaligned(2.1, 0.47)"));
    assert!(shelfbot::perception::anomaly_types::is_misaligned(
        2.1, 0.47
    ));
    assert!(!shelfbot::perception::anomaly_types::is_misaligned(
        0.5, 0.47
    ));
    let rules = std::fs::read_to_string("src/perception/anomaly_types.rs").unwrap();
    assert!(rules.contains("pub const MISALIGNED_FACTOR: f64 = 1.5;"));
    let knowledge = std::fs::read_to_string("src/pipeline/knowledge.rs").unwrap();
    assert!(
        squash(&knowledge).contains(&squash(&rust[1])),
        "goal code is not in add_goal"
    );
    // and the domain with the action passes `check`
    let out = common::shelfbot()
        .args(["check", "domains/store.pddl"])
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
}

#[test]
fn the_guides_scenario_runs_as_it_says() {
    let doc = doc();
    let yaml = blocks(&doc, "yaml");
    assert_eq!(yaml.len(), 1);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("misalignment.yaml");
    std::fs::write(&path, &yaml[0]).unwrap();
    // the scenario in the guide is the shipped one
    let shipped = std::fs::read_to_string("scenarios/misalignment.yaml").unwrap();
    assert_eq!(squash(&shipped), squash(&yaml[0]));
    let s = shelfbot::scenario::Scenario::load(&path).unwrap();
    let r = shelfbot::pipeline::run(&s, &Default::default(), &mut |_| {}).unwrap();
    assert!(r.success, "{:?}", r.reason);
    assert!(r
        .anomalies
        .iter()
        .any(|a| a.kind == shelfbot::pipeline::AnomalyKind::Misaligned
            && a.item.as_deref() == Some("j3")));
    assert_eq!(
        r.plan,
        ["(move robot robot-start a-top)", "(realign robot j3 a-top)"]
    );
}
