//! Anomaly-type packages from the command line: `shelfbot check-package` exits 0 / 1 and
//! prints every problem with its file and line; `shelfbot run` refuses a broken package the
//! same way (no panic); and a package written outside the repository, with its own PDDL
//! action, tree and goal template over the existing rules and nodes, runs to success.

mod common;

use std::path::Path;

/// Copies the built-in package to `dir`.
fn copy_store(dir: &Path) {
    std::fs::create_dir_all(dir.join("trees")).unwrap();
    for f in ["domain.pddl", "anomalies.yaml"] {
        std::fs::copy(Path::new("domains/store").join(f), dir.join(f)).unwrap();
    }
    for e in std::fs::read_dir("domains/store/trees").unwrap() {
        let p = e.unwrap().path();
        std::fs::copy(&p, dir.join("trees").join(p.file_name().unwrap())).unwrap();
    }
}

fn edit(path: &Path, from: &str, to: &str) {
    let t = std::fs::read_to_string(path).unwrap();
    assert!(t.contains(from), "{from}");
    std::fs::write(path, t.replacen(from, to, 1)).unwrap();
}

#[test]
fn check_package_exits_0_on_the_builtin_package_and_1_listing_every_problem() {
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
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("misplaced, out-of-stock, misaligned, rearranged, gap"),
        "{stdout}"
    );

    let dir = tempfile::tempdir().unwrap();
    let pkg = dir.path().join("broken");
    copy_store(&pkg);
    std::fs::remove_file(pkg.join("trees/realign.xml")).unwrap();
    edit(
        &pkg.join("anomalies.yaml"),
        "(item-at ?stock ?row)",
        "(item-att ?stock ?row)",
    );
    edit(
        &pkg.join("trees/move.xml"),
        "<NavigateTo name",
        "<Navigate name",
    );
    edit(&pkg.join("trees/pick-up.xml"), " at=\"{l}\"", "");
    let out = common::shelfbot()
        .args(["check-package"])
        .arg(&pkg)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    let p = pkg.display();
    for want in [
        format!("{p}/domain.pddl:68:12: action `realign` has no tree"),
        format!("{p}/anomalies.yaml:14:13: type `out-of-stock`: undeclared predicate `item-att`"),
        format!("{p}/trees/move.xml:4:5: unknown node `Navigate`"),
        format!("{p}/trees/pick-up.xml:5:5: node `PickUp` leaves port `at` unbound"),
    ] {
        assert!(err.contains(&want), "no `{want}` in\n{err}");
    }
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn run_refuses_each_kind_of_broken_package_with_located_errors() {
    let scenario = std::fs::read_to_string("scenarios/misalignment.yaml").unwrap();
    // (file, from, to, where the error must point, what it must say)
    let cases = [
        (
            "anomalies.yaml",
            "(item-at ?stock ?row)",
            "(item-att ?stock ?row)",
            "anomalies.yaml:14:13:",
            "undeclared predicate `item-att`",
        ),
        (
            "trees/realign.xml",
            "ID=\"realign\"",
            "ID=\"stand-up\"",
            "domain.pddl:68:12:",
            "action `realign` has no tree",
        ),
        (
            "trees/move.xml",
            "<NavigateTo name",
            "<Navigate name",
            "trees/move.xml:4:5:",
            "unknown node `Navigate`",
        ),
        (
            "trees/pick-up.xml",
            " at=\"{l}\"",
            "",
            "trees/pick-up.xml:5:5:",
            "leaves port `at` unbound",
        ),
        (
            "anomalies.yaml",
            "retract:",
            "retracts:",
            "anomalies.yaml:18:5:",
            "unknown field `retracts`",
        ),
        (
            "anomalies.yaml",
            "factor: 1.5",
            "factor: big",
            "anomalies.yaml:17:39:",
            "invalid floating point",
        ),
    ];
    for (file, from, to, at, says) in cases {
        let dir = tempfile::tempdir().unwrap();
        copy_store(&dir.path().join("pkg"));
        edit(&dir.path().join("pkg").join(file), from, to);
        let path = dir.path().join("s.yaml");
        std::fs::write(&path, format!("package: pkg\n{scenario}")).unwrap();
        let out = common::shelfbot()
            .arg("run")
            .arg(&path)
            .arg("--out")
            .arg(dir.path().join("out"))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{file}: {err}");
        let want = format!("{}/pkg/{at}", dir.path().display());
        assert!(
            err.contains(&want) && err.contains(says),
            "{file}: no `{want}` `{says}` in\n{err}"
        );
        assert!(!err.contains("panicked"), "{err}");
    }
}

/// Someone else's package: a domain of its own (no capacity, no costs) whose fallen items are
/// stood up by its own `stand-up` action, a tree of its own for it over the store's nodes,
/// and a `toppled` type over the aspect-outlier rule with its own factor.
const DOMAIN: &str = "(define (domain toppled)
  (:requirements :strips :typing :negative-preconditions :equality)
  (:types robot location product-group item - object shelf-row buffer - location)
  (:predicates (robot-at ?r - robot ?l - location) (item-at ?i - item ?l - location)
    (holding ?r - robot ?i - item) (hand-empty ?r - robot) (aligned ?i - item)
    (group-row ?g - product-group ?l - shelf-row))
  (:action move
    :parameters (?r - robot ?from ?to - location)
    :precondition (and (robot-at ?r ?from) (not (= ?from ?to)))
    :effect (and (not (robot-at ?r ?from)) (robot-at ?r ?to)))
  (:action stand-up
    :parameters (?robot - robot ?thing - item ?shelf - shelf-row)
    :precondition (and (robot-at ?robot ?shelf) (item-at ?thing ?shelf) (hand-empty ?robot)
                       (not (aligned ?thing)))
    :effect (aligned ?thing)))
";

const MOVE: &str = r#"<root BTCPP_format="4">
  <BehaviorTree ID="move">
    <NavigateTo robot="{r}" from="{from}" goal="{to}"/>
  </BehaviorTree>
</root>"#;

const STAND_UP: &str = r#"<root BTCPP_format="4">
  <BehaviorTree ID="stand-up">
    <Sequence>
      <PickUp name="grab" robot="{robot}" item="{thing}" at="{shelf}"/>
      <Realign name="turn" robot="{robot}" item="{thing}" at="{shelf}"/>
      <PutDown name="back" robot="{robot}" item="{thing}" at="{shelf}"/>
      <ScanRow name="look" robot="{robot}" row="{shelf}"/>
    </Sequence>
  </BehaviorTree>
</root>"#;

const ANOMALIES: &str = r#"types:
  toppled:
    rule: { aspect-outlier: { factor: 1.8 } }
    retract: "(aligned ?item)"
    goal: |
      (and (aligned ?item)
           (item-at ?item ?row))
    reason: "{item} has toppled over in {row}"
"#;

#[test]
fn a_package_written_elsewhere_runs_to_success() {
    let dir = tempfile::tempdir().unwrap();
    let pkg = dir.path().join("toppled");
    std::fs::create_dir_all(pkg.join("trees")).unwrap();
    std::fs::write(pkg.join("domain.pddl"), DOMAIN).unwrap();
    std::fs::write(pkg.join("trees/move.xml"), MOVE).unwrap();
    std::fs::write(pkg.join("trees/stand-up.xml"), STAND_UP).unwrap();
    std::fs::write(pkg.join("anomalies.yaml"), ANOMALIES).unwrap();
    let out = common::shelfbot()
        .arg("check-package")
        .arg(&pkg)
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    let scenario = std::fs::read_to_string("scenarios/misalignment.yaml").unwrap();
    std::fs::write(
        dir.path().join("s.yaml"),
        format!("package: toppled\n{scenario}"),
    )
    .unwrap();
    // from the temp folder: nothing of the repository is read at run time
    let out = common::shelfbot()
        .current_dir(dir.path())
        .args(["run", "s.yaml", "--out", "out"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("out/report.json")).unwrap())
            .unwrap();
    assert_eq!(report["success"], true);
    assert_eq!(report["anomalies"][0]["kind"], "toppled");
    assert_eq!(
        report["corrections"][0]["reason"],
        "j3 has toppled over in a-top"
    );
    let plan: Vec<&str> = report["plan"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap())
        .collect();
    assert_eq!(
        plan,
        [
            "(move robot robot-start a-top)",
            "(stand-up robot j3 a-top)"
        ]
    );
}
