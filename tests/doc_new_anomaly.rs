//! `docs/new-anomaly-type.md` is followed: its `anomalies.yaml` entries, PDDL action and tree
//! are the ones in the built-in package `domains/store/`, the package passes
//! `check-package`, its Rust snippet is the rule variant in perception, and its `gap`
//! scenario (files only) runs and ends as it says.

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

fn read(p: &str) -> String {
    std::fs::read_to_string(p).unwrap()
}

#[test]
fn the_guide_shows_the_real_package_files() {
    let doc = doc();
    let yaml = blocks(&doc, "yaml");
    assert_eq!(yaml.len(), 3);
    let anomalies = read("domains/store/anomalies.yaml");
    for entry in &yaml[..2] {
        assert!(
            squash(&anomalies).contains(&squash(entry)),
            "not in anomalies.yaml:\n{entry}"
        );
    }
    let pddl = blocks(&doc, "pddl");
    assert_eq!(pddl.len(), 1);
    assert!(
        squash(&read("domains/store/domain.pddl")).contains(&squash(&pddl[0])),
        "PDDL block is not in domains/store/domain.pddl"
    );
    let xml = blocks(&doc, "xml");
    assert_eq!(xml.len(), 1);
    assert!(
        squash(&read("domains/store/trees/realign.xml")).contains(&squash(&xml[0])),
        "tree is not trees/realign.xml"
    );
    // the `gap` entry is what the loaded package has
    let p = shelfbot::package::Package::builtin().unwrap();
    let gap = p.anomaly_type("gap").unwrap();
    assert_eq!(
        gap.rule,
        shelfbot::perception::scan::RuleSpec::Gaps { min_empty: 2 }
    );
    assert!(gap.uses("stock") && !gap.uses("item"));
    // the smallest Rust change for a new rule is the variant in perception
    let rust = blocks(&doc, "rust");
    assert_eq!(rust.len(), 1);
    assert!(squash(&read("src/perception/scan.rs")).contains(&squash(&rust[0])));
    // and the guide's check passes
    let out = common::shelfbot()
        .args(["check-package", "domains/store"])
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn the_guides_scenario_runs_as_it_says() {
    let doc = doc();
    let yaml = blocks(&doc, "yaml");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("gap.yaml");
    std::fs::write(&path, &yaml[2]).unwrap();
    // the scenario in the guide is the shipped one
    assert_eq!(squash(&read("scenarios/gap.yaml")), squash(&yaml[2]));
    let s = shelfbot::scenario::Scenario::load(&path).unwrap();
    let r = shelfbot::pipeline::run(&s, &Default::default(), &mut |_| {}).unwrap();
    assert!(r.success, "{:?}", r.reason);
    assert!(
        r.anomalies.iter().any(|a| a.kind == "gap"
            && a.row == "a-bottom"
            && a.slot == 2
            && a.empty_slots == Some(2)),
        "{:?}",
        r.anomalies
    );
    let mut to: Vec<(&str, &str)> = r
        .corrections
        .iter()
        .map(|c| (c.item.as_str(), c.to.as_str()))
        .collect();
    to.sort();
    assert_eq!(to, [("m7", "a-bottom"), ("m8", "a-bottom")]);
    assert_eq!(
        r.plan.iter().filter(|a| a.starts_with("(put-down")).count(),
        2,
        "{:?}",
        r.plan
    );
}
