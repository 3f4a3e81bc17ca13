//! The perception stage on rendered scenario shelves: one variant of
//! `scenarios/misplaced_item.yaml` per anomaly type is detected with the right kind, row and
//! item; a clean shelf gives nothing; moving the misplaced item moves the flag; runs are
//! deterministic.

use shelfbot::pipeline::perceive::{perceive, Perception};
use shelfbot::scenario::Scenario;
use std::path::Path;

const SCENARIO: &str = "scenarios/misplaced_item.yaml";
const BOTTOM: &str = "[m2, m3, m4, ~, m5, m6, m7, ~]";
const TOP: &str = "[j1, j2, j3, m1, j4, j5, j6, j7]";

fn base() -> String {
    std::fs::read_to_string(SCENARIO).unwrap()
}

fn perceive_text(text: &str) -> Perception {
    let s = Scenario::from_str(text, Path::new(SCENARIO)).expect("scenario loads");
    let p = perceive(&s);
    assert_eq!(p.error, None);
    p
}

/// `(kind, row, slot, item)` of every anomaly, sorted.
fn found(p: &Perception) -> Vec<(String, String, usize, Option<String>)> {
    let mut v: Vec<_> = p
        .anomalies
        .iter()
        .map(|a| (a.kind.clone(), a.row.clone(), a.slot, a.item.clone()))
        .collect();
    v.sort();
    v
}

fn one(kind: &str, row: &str, slot: usize, item: &str) -> (String, String, usize, Option<String>) {
    (kind.into(), row.into(), slot, Some(item.into()))
}

/// Moves items to the backroom stock (so that the scenario stays valid when rows lose them).
fn with_stock(text: &str, stock: &str) -> String {
    text.replace(
        "  id: buffer\n",
        &format!("  id: buffer\n  stock: [{stock}]\n"),
    )
}

#[test]
fn misplaced_item_is_found_and_belongs_to_the_milk_row() {
    let p = perceive_text(&base());
    assert_eq!(found(&p), vec![one("misplaced", "a-top", 3, "m1")]);
    let a = &p.anomalies[0];
    assert_eq!(a.belongs_to.as_deref(), Some("a-bottom"), "{}", a.reason);
    assert!(a.score > 0.0);
    assert!(
        a.reason.contains("m1") && a.reason.contains("a-bottom"),
        "{}",
        a.reason
    );
    // Every product was detected, each in its own slot, named by the records.
    let top = p.rows.iter().find(|r| r.row == "a-top").unwrap();
    let slots: Vec<usize> = top.boxes.iter().map(|b| b.slot).collect();
    assert_eq!(slots, (0..8).collect::<Vec<_>>());
    assert_eq!(top.items, ["j1", "j2", "j3", "m1", "j4", "j5", "j6", "j7"]);
    let bottom = p.rows.iter().find(|r| r.row == "a-bottom").unwrap();
    let slots: Vec<usize> = bottom.boxes.iter().map(|b| b.slot).collect();
    assert_eq!(slots, [0, 1, 2, 4, 5, 6]);
    let img = p.annotated_image().expect("an image");
    assert!(img.width() > 500 && img.height() > 200);
}

#[test]
fn a_clean_shelf_has_no_anomaly() {
    let text = base()
        .replace(BOTTOM, "[m2, m3, m4, m1, m5, m6, m7, ~]")
        .replace(TOP, "[j1, j2, j3, ~, j4, j5, j6, j7]");
    let p = perceive_text(&text);
    assert_eq!(found(&p), vec![], "{:#?}", p.anomalies);
    assert_eq!(p.rows.iter().map(|r| r.boxes.len()).sum::<usize>(), 14);
}

#[test]
fn moving_the_misplaced_item_moves_the_flag() {
    let text = base()
        .replace(BOTTOM, "[m2, m3, m4, m1, m5, m6, j4, ~]")
        .replace(TOP, "[j1, m7, j2, j3, ~, j5, j6, j7]");
    let p = perceive_text(&text);
    assert_eq!(
        found(&p),
        vec![
            one("misplaced", "a-bottom", 6, "j4"),
            one("misplaced", "a-top", 1, "m7"),
        ]
    );
    for a in &p.anomalies {
        let other = if a.row == "a-top" {
            "a-bottom"
        } else {
            "a-top"
        };
        assert_eq!(a.belongs_to.as_deref(), Some(other), "{}", a.reason);
    }
}

#[test]
fn an_empty_row_is_out_of_stock() {
    let text = with_stock(
        &base().replace(BOTTOM, "[~, ~, ~, ~, ~, ~, ~, ~]"),
        "m2, m3, m4, m5, m6, m7",
    );
    let p = perceive_text(&text);
    let f = found(&p);
    assert!(
        f.contains(&("out-of-stock".into(), "a-bottom".into(), 0, None)),
        "{f:?}"
    );
    assert!(f.contains(&one("misplaced", "a-top", 3, "m1")), "{f:?}");
    assert_eq!(f.len(), 2, "{f:?}");
    // The empty row has no centroid, so m1 belongs to no row.
    let m1 = p
        .anomalies
        .iter()
        .find(|a| a.item.as_deref() == Some("m1"))
        .unwrap();
    assert_eq!(m1.belongs_to, None);
}

#[test]
fn a_row_whose_items_are_all_missing_is_out_of_stock() {
    // The records still list m2..m7 on the row, but they are not there (missing-item faults).
    let faults: String = ["m2", "m3", "m4", "m5", "m6", "m7"]
        .iter()
        .map(|m| format!("  - {{ missing-item: {{ item: {m} }} }}\n"))
        .collect();
    let text = format!("{}\nfaults:\n{faults}", base());
    let p = perceive_text(&text);
    assert!(p
        .anomalies
        .iter()
        .any(|a| a.kind == "out-of-stock" && a.row == "a-bottom"));
}

#[test]
fn a_lying_item_is_misaligned_and_not_misplaced() {
    let text = base().replace(
        "{ id: j5, group: juice }",
        "{ id: j5, group: juice, orientation: lying }",
    );
    let p = perceive_text(&text);
    assert_eq!(
        found(&p),
        vec![
            one("misaligned", "a-top", 5, "j5"),
            one("misplaced", "a-top", 3, "m1"),
        ],
        "{:#?}",
        p.anomalies
    );
    let j5 = p
        .anomalies
        .iter()
        .find(|a| a.item.as_deref() == Some("j5"))
        .unwrap();
    assert!(j5.score > 1.5, "{}", j5.reason);
    assert!(j5.reason.contains("w/h"), "{}", j5.reason);
}

#[test]
fn a_lying_misplaced_item_is_reported_once_as_misaligned() {
    let text = base().replace(
        "{ id: m1, group: milk }",
        "{ id: m1, group: milk, orientation: lying }",
    );
    let p = perceive_text(&text);
    assert_eq!(found(&p), vec![one("misaligned", "a-top", 3, "m1")]);
    // Its upright crop still looks like the milk row.
    assert_eq!(p.anomalies[0].belongs_to.as_deref(), Some("a-bottom"));
}

#[test]
fn two_shuffled_rows_are_rearranged() {
    // a-top holds 4 juice and 4 milk; a-bottom the remaining milk.
    let text = with_stock(
        &base()
            .replace(BOTTOM, "[m6, m7, m1, ~, ~, ~, ~, ~]")
            .replace(TOP, "[j1, m2, j2, m3, j3, m4, j4, m5]"),
        "j5, j6, j7",
    );
    let p = perceive_text(&text);
    assert_eq!(
        found(&p),
        vec![
            one("rearranged", "a-top", 1, "m2"),
            one("rearranged", "a-top", 3, "m3"),
            one("rearranged", "a-top", 5, "m4"),
            one("rearranged", "a-top", 7, "m5"),
        ],
        "{:#?}",
        p.anomalies
    );
    for a in &p.anomalies {
        assert_eq!(a.belongs_to.as_deref(), Some("a-bottom"), "{}", a.reason);
    }
}

#[test]
fn a_minority_of_two_is_rearranged_not_misplaced() {
    // Each row keeps 5 of its own and gets 2 of the other's.
    let text = base()
        .replace(BOTTOM, "[m2, m3, m4, j5, m5, m6, j6, ~]")
        .replace(TOP, "[j1, j2, j3, m1, j4, m7, j7, ~]");
    let p = perceive_text(&text);
    assert_eq!(
        found(&p),
        vec![
            one("rearranged", "a-bottom", 3, "j5"),
            one("rearranged", "a-bottom", 6, "j6"),
            one("rearranged", "a-top", 3, "m1"),
            one("rearranged", "a-top", 5, "m7"),
        ],
        "{:#?}",
        p.anomalies
    );
    for a in &p.anomalies {
        let other = if a.row == "a-top" {
            "a-bottom"
        } else {
            "a-top"
        };
        assert_eq!(a.belongs_to.as_deref(), Some(other), "{}", a.reason);
    }
}

#[test]
fn the_same_scenario_twice_gives_the_same_anomalies() {
    let text = base().replace(
        "{ id: j5, group: juice }",
        "{ id: j5, group: juice, orientation: lying }",
    );
    let a = serde_json::to_string(&perceive_text(&text)).unwrap();
    let b = serde_json::to_string(&perceive_text(&text)).unwrap();
    assert_eq!(a, b);
    let p = perceive_text(&text);
    let again = perceive_text(&text);
    assert_eq!(p.image, again.image);
}
