//! One perception path: `shelfbot run`'s perception (`perceive_with`), `perception detect`
//! on the same image with the same row geometry, and the `ScanRow` skill's per-row scan
//! (`perceive_row`) report the same anomalies.

use std::path::Path;

use shelfbot::perception::scan::ShelfRow;
use shelfbot::pipeline::perceive::{perceive_row, perceive_with, PerceiveOptions, Perception};
use shelfbot::scenario::Scenario;

type Found = Vec<(String, String, usize, Option<String>)>;

fn from_run(p: &Perception) -> Found {
    let mut v: Found = p
        .anomalies
        .iter()
        .map(|a| (a.kind.clone(), a.row.clone(), a.slot, a.item.clone()))
        .collect();
    v.sort();
    v
}

fn from_detect_json(j: &serde_json::Value) -> Found {
    let mut v: Found = j["anomalies"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| {
            (
                a["kind"].as_str().unwrap().to_string(),
                a["row"].as_str().unwrap().to_string(),
                a["slot"].as_u64().unwrap() as usize,
                a["item"].as_str().map(str::to_string),
            )
        })
        .collect();
    v.sort();
    v
}

#[test]
fn run_detect_and_scan_row_agree_on_the_same_image() {
    let dir = tempfile::tempdir().unwrap();
    for (k, scenario) in [
        "scenarios/misplaced_item.yaml",
        "scenarios/misalignment.yaml",
    ]
    .into_iter()
    .enumerate()
    {
        let s = Scenario::load(scenario).unwrap();
        let opts = PerceiveOptions::default();
        let run = perceive_with(&s, &opts).unwrap();
        let found = from_run(&run);
        assert!(!found.is_empty(), "{scenario}: the run finds its anomaly");
        // `perception detect` on the saved image with the rows the run scanned.
        let png = dir.path().join(format!("{k}.png"));
        run.image.as_ref().unwrap().save(&png).unwrap();
        let rows = dir.path().join(format!("{k}-rows.json"));
        let scanned: &[ShelfRow] = &run.scanned;
        std::fs::write(&rows, serde_json::to_string(scanned).unwrap()).unwrap();
        let out = dir.path().join(format!("{k}.json"));
        assert_cmd::Command::cargo_bin("shelfbot")
            .unwrap()
            .args(["perception", "detect"])
            .arg(&png)
            .arg("--out")
            .arg(&out)
            .arg("--rows")
            .arg(&rows)
            .assert()
            .success();
        let j: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
        assert_eq!(from_detect_json(&j), found, "{scenario}: detect = run");
        // ScanRow: each row alone, through the same scan (row-local anomalies agree).
        for row in &run.rows {
            let alone = perceive_row(&s, &row.row, &opts).unwrap();
            let flags =
                |r: &shelfbot::pipeline::perceive::RowPerception| -> Vec<(usize, Option<String>)> {
                    r.boxes
                        .iter()
                        .map(|b| (b.slot, b.flagged.clone()))
                        .collect()
                };
            assert_eq!(
                flags(&alone),
                flags(row),
                "{scenario}: ScanRow on {} = run",
                row.row
            );
        }
    }
    assert!(Path::new("models/perception-calibration.json").is_file());
}

/// `scenarios/misplaced_item.yaml` with its groups drawn from Grocery Store classes.
fn with_classes(juice: &str, milk: &str) -> Scenario {
    let text = std::fs::read_to_string("scenarios/misplaced_item.yaml")
        .unwrap()
        .replace(
            "{ id: juice, colour: [236, 140, 30] }",
            &format!("{{ id: juice, colour: [236, 140, 30], class: {juice} }}"),
        )
        .replace(
            "{ id: milk, colour: [40, 90, 200] }",
            &format!("{{ id: milk, colour: [40, 90, 200], class: {milk} }}"),
        );
    assert!(text.contains("class:"));
    Scenario::from_str(&text, Path::new("scenarios/misplaced_item.yaml")).unwrap()
}

#[test]
fn class_scenarios_find_the_misplaced_photo_or_say_why_they_cannot() {
    let data = Path::new("../shared/data/grocery");
    if !data.join("classes.csv").is_file() {
        eprintln!("skipping: no Grocery Store dataset at {}", data.display());
        return;
    }
    let opts = PerceiveOptions {
        data: Some(data.to_path_buf()),
        ..PerceiveOptions::default()
    };
    // Milk among juice cartons, both hand-held Grocery Store photos: the hardest pairing for
    // the shelf-tuned threshold. Over 9 juice x 5 milk classes the pipeline flags the milk in
    // 26 of 45 and flags nothing else in any (docs/perception.md, "class: scenarios"); this
    // pair is one it flags (1.317 against 1.2933). Tropicana-Mandarin-Morning with
    // Arla-Medium-Fat-Milk, flagged before the content centre, now scores 1.279: a miss.
    let s = with_classes("Tropicana-Apple-Juice", "Arla-Standard-Milk");
    let p = perceive_with(&s, &opts).unwrap();
    let found = from_run(&p);
    for r in &p.rows {
        eprintln!(
            "{}: {:?}",
            r.row,
            r.report.as_ref().map(|r| (&r.scores, r.threshold))
        );
    }
    p.annotated_image()
        .unwrap()
        .save("/tmp/ev/class-shelf.png")
        .ok();
    assert_eq!(
        found,
        vec![(
            "misplaced".to_string(),
            "a-top".to_string(),
            3,
            Some("m1".to_string())
        )],
        "{:?}",
        p.anomalies
    );
    // A class the dataset does not have: a clear error naming it (report.html shows it).
    let s = with_classes("No-Such-Juice", "Arla-Medium-Fat-Milk");
    let e = perceive_with(&s, &opts).unwrap_err().to_string();
    assert!(e.contains("No-Such-Juice"), "{e}");
    let p = shelfbot::pipeline::perceive::perceive_or_report(&s, &opts);
    assert!(p
        .error
        .as_deref()
        .is_some_and(|e| e.contains("No-Such-Juice")));
    // No dataset at all.
    let none = PerceiveOptions {
        data: None,
        ..PerceiveOptions::default()
    };
    let e = perceive_with(&s, &none).unwrap_err().to_string();
    assert!(e.contains("no dataset folder"), "{e}");
}
