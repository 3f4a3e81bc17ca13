//! `shelfbot scenario validate` rejects broken scenarios with the line and the key at fault;
//! `shelfbot scenario schema` is the committed `docs/scenario.schema.json`.

mod common;

/// (what is broken, text replaced, replacement, the key the error must name)
const BROKEN: &[(&str, &str, &str, &str)] = &[
    (
        "unknown key",
        "    slot_width: 0.1\n",
        "    slot_widht: 0.1\n",
        "slot_widht",
    ),
    (
        "wrong type",
        "  resolution: 0.5\n",
        "  resolution: half\n",
        "resolution",
    ),
    (
        "unknown facing",
        "    facing: south\n",
        "    facing: up\n",
        "facing",
    ),
    (
        "unknown item in a slot",
        "slots: [j1, j2, j3, m1,",
        "slots: [x9, j2, j3, m1,",
        "slots",
    ),
    (
        "duplicate item id",
        "  - { id: j2, group: juice }\n",
        "  - { id: j2, group: juice }\n  - { id: j2, group: juice }\n",
        "id",
    ),
    (
        "unknown group of an item",
        "  - { id: j3, group: juice }\n",
        "  - { id: j3, group: soda }\n",
        "group",
    ),
    (
        "expect names no row",
        "  - { item: j1, at: a-top }\n",
        "  - { item: j1, at: a-middle }\n",
        "at",
    ),
    (
        "fault on an unknown item",
        "expect:\n",
        "faults:\n  - grasp-slip: { item: zz }\nexpect:\n",
        "item",
    ),
    (
        "blocked cell off the map",
        "expect:\n",
        "faults:\n  - blocked-cell: { cell: [40, 2] }\nexpect:\n",
        "cell",
    ),
    (
        "a planning budget that is no time",
        "expect:\n",
        "planning: { budget_s: -2 }\nexpect:\n",
        "planning.budget_s",
    ),
    (
        "a planning key misspelt",
        "expect:\n",
        "planning: { budget: 2 }\nexpect:\n",
        "budget",
    ),
    (
        "unknown fault",
        "expect:\n",
        "faults:\n  - meteor-strike: { at: 3 }\nexpect:\n",
        "meteor-strike",
    ),
];

#[test]
fn broken_scenarios_are_rejected_with_line_and_key() {
    let good = std::fs::read_to_string("scenarios/misplaced_item.yaml").unwrap();
    let dir = tempfile::tempdir().unwrap();
    for (what, from, to, key) in BROKEN {
        assert!(good.contains(from), "{what}: fixture text not found");
        let text = good.replacen(from, to, 1);
        // the line of the change (first line that differs)
        let line = good
            .lines()
            .zip(text.lines())
            .position(|(a, b)| a != b)
            .unwrap()
            + 1;
        let path = dir.path().join("broken.yaml");
        std::fs::write(&path, &text).unwrap();
        let out = common::shelfbot()
            .args(["scenario", "validate"])
            .arg(&path)
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert_eq!(out.status.code(), Some(1), "{what}: {stdout}");
        let located = (line..=line + 1).any(|l| stdout.contains(&format!("broken.yaml:{l}:")));
        assert!(located, "{what}: expected line {line} in: {stdout}");
        assert!(
            stdout.contains(&format!("`{key}`")),
            "{what}: expected key `{key}` in: {stdout}"
        );
    }
}

#[test]
fn every_shipped_scenario_validates() {
    let files: Vec<_> = std::fs::read_dir("scenarios")
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "yaml"))
        .collect();
    let out = common::shelfbot()
        .args(["scenario", "validate"])
        .args(&files)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}");
    assert_eq!(stdout.matches(": ok (").count(), files.len(), "{stdout}");
}

#[test]
fn the_committed_schema_is_the_generated_one() {
    let committed = std::fs::read_to_string("docs/scenario.schema.json").unwrap();
    assert_eq!(
        committed,
        shelfbot::scenario::cli::schema_json(),
        "regenerate with `cargo run -- scenario schema > docs/scenario.schema.json`"
    );
}

#[test]
fn robots_lists_the_fleet_and_robot_is_its_first() {
    use shelfbot::scenario::Scenario;
    let path = std::path::Path::new("scenarios/fleet_three_robots.yaml");
    let text = std::fs::read_to_string(path).unwrap();
    let s = Scenario::from_str(&text, path).unwrap();
    assert_eq!(s.spec.robot.id, "bot1");
    assert_eq!(s.spec.all_robots().len(), 3);
    for id in ["bot1", "bot2", "bot3"] {
        assert!(s.world.locations.contains_key(&format!("{id}-start")));
    }
    let dup = text.replace("id: bot2", "id: bot1");
    let e = Scenario::from_str(&dup, path).unwrap_err().to_string();
    assert!(
        e.contains("duplicate robot id `bot1`") && e.contains("fleet_three_robots.yaml:"),
        "{e}"
    );
    let both = text.replace(
        "robots:\n",
        "robot: { id: x, start: [0.75, 0.75] }\nrobots:\n",
    );
    let e = Scenario::from_str(&both, path).unwrap_err().to_string();
    assert!(e.contains("not both"), "{e}");
    let none = text
        .lines()
        .filter(|l| !l.starts_with("robots:") && !l.starts_with("  - { id: bot"))
        .collect::<Vec<_>>()
        .join("\n");
    let e = Scenario::from_str(&none, path).unwrap_err().to_string();
    assert!(e.contains("missing `robot:`"), "{e}");
}
