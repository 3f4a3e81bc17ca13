//! The committed ViT weights (models/*.safetensors) load and encode.

use shelfbot::perception::{
    detect_row_anomalies, load_encoder, render_shelf, Appearance, Concept, Localisation, RowSpec,
    Rule, ShelfSpec, SlotSpec,
};

#[test]
fn committed_weights_load_and_flag_a_colour_outlier() {
    let enc = load_encoder("vit-cm-dwt", std::path::Path::new("models")).unwrap();
    let palette_row = |odd: [u8; 3]| RowSpec {
        slots: (0..7)
            .map(|i| SlotSpec {
                item_id: format!("i{i}"),
                appearance: Appearance::Procedural {
                    group: if i == 3 {
                        "other".into()
                    } else {
                        "cola".into()
                    },
                    colour: if i == 3 { odd } else { [200, 30, 30] },
                },
            })
            .collect(),
    };
    let shelf = render_shelf(&ShelfSpec::new(vec![palette_row([30, 90, 200])])).unwrap();
    let rule = Rule {
        concept: Concept::Colour,
        ..Rule::default()
    };
    let rows = detect_row_anomalies(
        &shelf.image,
        &Localisation::from_rows(&shelf.rows),
        enc.as_ref(),
        &rule,
    )
    .unwrap();
    let report = rows[0].report.as_ref().unwrap();
    assert_eq!(report.top1(), Some(3), "{report:?}");
}
