use super::check::check;
use super::*;
use crate::perception::scan::{paper_detections, DetectionRule};
use crate::skills::bt::{Blackboard, Factory, ManualClock, Status};
use proptest::prelude::*;
use std::cell::RefCell;
use std::rc::Rc;

/// The problems of the built-in package after `edit`.
fn broken(edit: impl FnOnce(&mut Sources)) -> Vec<Problem> {
    let mut s = Sources::builtin();
    edit(&mut s);
    let (package, problems) = check(&s);
    assert_eq!(package.is_none(), !problems.is_empty(), "{problems:?}");
    problems
}

fn replace(s: &mut Sources, file: &str, from: &str, to: &str) {
    let f = s.files.iter_mut().find(|(n, _)| n == file).unwrap();
    assert!(f.1.contains(from), "{from} not in {file}");
    f.1 = f.1.replacen(from, to, 1);
}

/// The 1-based line of the first line of `file` containing `what`.
fn line_of(file: &str, what: &str) -> usize {
    let s = Sources::builtin();
    s.text(file)
        .unwrap()
        .lines()
        .position(|l| l.contains(what))
        .unwrap()
        + 1
}

fn one(problems: &[Problem], file: &str, line: usize, says: &str) {
    assert!(
        problems
            .iter()
            .any(|p| p.file == format!("domains/store/{file}")
                && p.line == line
                && p.message.contains(says)),
        "no `{says}` at {file}:{line} in {problems:#?}"
    );
}

#[test]
fn the_builtin_package_is_the_folder_and_the_papers_types_plus_gap() {
    let disk = Sources::read(Path::new("domains/store")).unwrap();
    let builtin = Sources::builtin();
    assert_eq!(
        disk.files, builtin.files,
        "a file of domains/store/ is not compiled in"
    );
    let p = Package::builtin().unwrap();
    let d = p.detections();
    assert_eq!(d[..4], paper_detections()[..]);
    assert_eq!(d[4].name, "gap");
    assert_eq!(d[4].rule.rule(), DetectionRule::Gaps);
    for a in &p.domain.actions {
        assert!(p
            .trees
            .iter()
            .any(|(f, _)| f.ends_with(&format!("trees/{}.xml", a.name.name))));
    }
}

/// The built-in trees with recording stand-ins: `(node, place)` for each node ticked.
fn ticked(action: &str, args: &[(&str, &str)]) -> Vec<(String, String)> {
    let seen: Rc<RefCell<Vec<(String, String)>>> = Rc::default();
    let mut f = Factory::with_builtins();
    for (id, ports) in crate::skills::store::STORE_NODES {
        let seen = seen.clone();
        let place = ["goal", "row", "at"]
            .into_iter()
            .find(|p| ports.contains(p))
            .unwrap();
        f.register_sync_action(id, ports, move |p| {
            seen.borrow_mut()
                .push((id.to_string(), p.get::<String>(place)?));
            Ok(Status::Success)
        });
    }
    let p = Package::builtin().unwrap();
    let files: Vec<(&str, &str)> = p
        .trees
        .iter()
        .map(|(a, b)| (a.as_str(), b.as_str()))
        .collect();
    assert!(f.register_xml_files(&files).is_empty());
    let bb = Blackboard::new();
    for (k, v) in args {
        bb.set_named(k, v.to_string());
    }
    let mut tree = f
        .create_tree(action, bb, Rc::new(ManualClock::default()))
        .unwrap();
    assert_eq!(tree.tick_once().unwrap(), Status::Success, "{action}");

    seen.borrow().clone()
}

#[test]
fn every_put_down_places_and_confirms_at_its_location() {
    let rli = [("r", "robot"), ("i", "m1"), ("l", "row-a")];
    let v = |x: &[(&str, &str)]| -> Vec<(String, String)> {
        x.iter()
            .map(|(a, b)| (a.to_string(), b.to_string()))
            .collect()
    };
    assert_eq!(
        ticked("put-down", &rli),
        v(&[("PutDown", "row-a"), ("ScanRow", "row-a")])
    );
    assert_eq!(
        ticked("realign", &rli),
        v(&[
            ("PickUp", "row-a"),
            ("Realign", "row-a"),
            ("PutDown", "row-a"),
            ("ScanRow", "row-a")
        ])
    );
    let mv = [("r", "robot"), ("from", "a"), ("to", "b")];
    assert_eq!(ticked("move", &mv), v(&[("NavigateTo", "b")]));
}

#[test]
fn an_unknown_predicate_in_a_goal_template_is_located_in_the_yaml() {
    let p = broken(|s| {
        replace(
            s,
            "anomalies.yaml",
            "(and (aligned ?item)",
            "(and (algned ?item)",
        )
    });
    let line = line_of("anomalies.yaml", "(and (aligned ?item)");
    one(&p, "anomalies.yaml", line, "undeclared predicate `algned`");
    let col = Sources::builtin()
        .text("anomalies.yaml")
        .unwrap()
        .lines()
        .nth(line - 1)
        .unwrap()
        .find("(and")
        .unwrap()
        + 7; // 1-based, after "(and ("
    assert!(p.iter().any(|x| x.column == col), "{p:?}");
    // an unbound variable for a rule that flags no item
    let p = broken(|s| {
        replace(
            s,
            "anomalies.yaml",
            "(item-at ?stock ?row)\"\n    reason: \"row {row} has a gap",
            "(item-at ?item ?row)\"\n    reason: \"row {row} has a gap",
        )
    });
    one(
        &p,
        "anomalies.yaml",
        line_of("anomalies.yaml", "has a gap") - 1,
        "?item and ?home-row have no value",
    );
}

#[test]
fn a_template_error_in_a_block_scalar_is_located_in_the_file() {
    let from = "    goal: \"(and (aligned ?item) (item-at ?item ?row))\"";
    let to = "    goal: |\n      (and (aligned ?item)\n           (item-att ?item ?row))";
    let p = broken(|s| replace(s, "anomalies.yaml", from, to));
    let line = line_of("anomalies.yaml", "(and (aligned ?item)") + 2;
    one(
        &p,
        "anomalies.yaml",
        line,
        "undeclared predicate `item-att`",
    );
    assert_eq!(p[0].column, 13, "{p:?}");
}

#[test]
fn an_action_without_a_tree_is_located_at_the_action() {
    let p = broken(|s| s.files.retain(|(n, _)| n != "trees/realign.xml"));
    one(
        &p,
        "domain.pddl",
        line_of("domain.pddl", "(:action realign"),
        "action `realign` has no tree",
    );
}

#[test]
fn an_unregistered_node_and_an_unbound_port_are_located_in_the_tree() {
    let at = line_of("trees/pick-up.xml", "<PickUp");
    let p = broken(|s| replace(s, "trees/pick-up.xml", "<PickUp name", "<Pick name"));
    one(&p, "trees/pick-up.xml", at, "unknown node `Pick`");
    let p = broken(|s| replace(s, "trees/pick-up.xml", " at=\"{l}\"", ""));
    one(&p, "trees/pick-up.xml", at, "leaves port `at` unbound");
    let p = broken(|s| replace(s, "trees/pick-up.xml", "item=\"{i}\"", "item=\"{x}\""));
    one(
        &p,
        "trees/pick-up.xml",
        at,
        "not a parameter of action `pick-up`",
    );
    let p = broken(|s| replace(s, "trees/pick-up.xml", "</BehaviorTree>", "</BehaviorTre>"));
    assert!(
        p[0].file.ends_with("trees/pick-up.xml") && p[0].message.contains("malformed XML"),
        "{p:?}"
    );
}

#[test]
fn a_yaml_typo_and_a_rule_parameter_of_the_wrong_type_are_located() {
    let line = line_of("anomalies.yaml", "factor: 1.5");
    let p = broken(|s| replace(s, "anomalies.yaml", "factor: 1.5", "factor: big"));
    one(&p, "anomalies.yaml", line, "invalid floating point");
    let p = broken(|s| replace(s, "anomalies.yaml", "factor: 1.5", "factr: 1.5"));
    one(&p, "anomalies.yaml", line, "factr");
    let p = broken(|s| replace(s, "anomalies.yaml", "factor: 1.5", "factor: 0.5"));
    one(&p, "anomalies.yaml", line, "must be a number above 1");
    let line = line_of("anomalies.yaml", "rule: empty-row");
    let p = broken(|s| replace(s, "anomalies.yaml", "rule: empty-row", "rule: empty-rows"));
    one(&p, "anomalies.yaml", line, "unknown variant `empty-rows`");
    let p = broken(|s| {
        replace(
            s,
            "anomalies.yaml",
            "    goal: \"(item-at ?stock ?row)\"\n    reason: \"row {row} is",
            "    gaol: \"(item-at ?stock ?row)\"\n    reason: \"row {row} is",
        )
    });
    assert!(p[0].message.contains("gaol") && p[0].line > 1, "{p:?}");
    let p = broken(|s| {
        replace(
            s,
            "anomalies.yaml",
            "rule: { gaps: { min-empty: 2 } }",
            "rule: empty-row",
        )
    });
    one(
        &p,
        "anomalies.yaml",
        line_of("anomalies.yaml", "min-empty"),
        "already reports type `out-of-stock`",
    );
}

#[test]
fn a_domain_without_the_store_facts_is_a_problem() {
    let p = broken(|s| {
        replace(
            s,
            "domain.pddl",
            "(aligned ?i - item)",
            "(standing ?i - item)",
        )
    });
    assert!(p.iter().any(|x| x.message.contains("`aligned`")), "{p:?}");
}

/// Characters that matter to the three languages.
const NOISE: &[char] = &[
    '(', ')', '?', '"', '\'', ':', '{', '}', '<', '>', '/', '-', '\n', ' ', 'a', '1', '#', '[',
    ']', '=',
];

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]
    /// A package with one file mutated (characters deleted, inserted or replaced anywhere)
    /// never panics the loader; every problem names a file of the package and a line and
    /// column, and the package loads exactly when there is no problem.
    #[test]
    fn mutated_packages_give_located_problems_and_never_panic(
        file in 0usize..7,
        at in 0.0f64..1.0,
        cut in 0usize..6,
        insert in proptest::collection::vec(proptest::sample::select(NOISE), 0..5),
    ) {
        let mut s = Sources::builtin();
        let text = &mut s.files[file].1;
        let chars: Vec<char> = text.chars().collect();
        let i = ((chars.len() as f64) * at) as usize;
        let j = (i + cut).min(chars.len());
        let mutated: String = chars[..i].iter().chain(&insert).chain(&chars[j..]).collect();
        *text = mutated;
        let (package, problems) = check(&s);
        prop_assert_eq!(package.is_some(), problems.is_empty());
        for p in &problems {
            prop_assert!(p.file.starts_with("domains/store/"), "{}", p);
            prop_assert!(p.line >= 1 && p.column >= 1, "{}", p);
            prop_assert!(!p.message.is_empty());
        }
    }
}
