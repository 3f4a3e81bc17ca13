//! The pipeline's perception entry point on scenario-like shelves: the misplaced package is
//! flagged and clean rows are not, with ground-truth and classical localisation, across seeds.

use shelfbot::perception::{perceive_scene, SceneItem, SceneLocalisation, SceneOptions};

fn item(id: &str, group: &str, colour: [u8; 3]) -> SceneItem {
    SceneItem {
        id: id.into(),
        group: group.into(),
        colour,
        class: None,
    }
}

#[test]
fn misplaced_item_is_flagged_and_clean_rows_are_not() {
    let juice = [236, 140, 30];
    let milk = [40, 90, 200];
    // The pipeline's encoder. (The 16-bin colour histogram fallback is brittle on flat
    // rendered packages: bin edges under lighting noise can raise a false alarm.)
    for encoder in [shelfbot::perception::config::PIPELINE_ENCODER] {
        for seed in 0..8u64 {
            for loc in [SceneLocalisation::GroundTruth, SceneLocalisation::Classical] {
                let top: Vec<SceneItem> = (0..8)
                    .map(|k| {
                        if k == 3 {
                            item("m1", "milk", milk)
                        } else {
                            item(&format!("j{k}"), "juice", juice)
                        }
                    })
                    .collect();
                let bottom: Vec<SceneItem> = (2..8)
                    .map(|k| item(&format!("m{k}"), "milk", milk))
                    .collect();
                let opts = SceneOptions {
                    seed,
                    data: None,
                    encoder: encoder.into(),
                    localisation: loc,
                    ..SceneOptions::default()
                };
                let p = perceive_scene(&[bottom, top], &opts).unwrap();
                assert_eq!(p.encoder, encoder);
                assert!(
                    p.rows[0].flagged.is_empty(),
                    "{encoder} seed {seed} {loc:?}: clean row flagged {:?}",
                    p.rows[0].flagged_ids()
                );
                assert_eq!(
                    p.rows[1].flagged_ids(),
                    vec!["m1"],
                    "{encoder} seed {seed} {loc:?}"
                );
                assert!(p.rows[1].items.iter().all(|i| !i.embedding.is_empty()));
            }
        }
    }
}
