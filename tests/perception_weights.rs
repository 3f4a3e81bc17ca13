//! The committed ViT weights (models/*.safetensors) and colour codebooks
//! (models/*.codebook.json) load and encode.

use shelfbot::perception::{
    detect_row_anomalies, load_encoder, render_shelf, Appearance, Concept, Localisation, RowSpec,
    Rule, ShelfSpec, SlotSpec,
};

#[test]
fn committed_weights_load_and_flag_a_colour_outlier() {
    for name in ["vit-cm-dwt", "vit-cm-dwt-bow", "vit-cm-bow"] {
        flags_the_odd_package(name);
    }
}

/// The bag-of-words encoders: a 32-word colour slice of unit norm, the same from the
/// colour-only path as from the full one, and the ViT's content slice.
#[test]
fn committed_codebooks_pool_the_colour_tokens() {
    use shelfbot::perception::bow::ColourCodebook;
    let models = std::path::Path::new("models");
    let crops: Vec<image::RgbImage> = [[200u8, 30, 30], [30, 90, 200], [200, 200, 200]]
        .iter()
        .map(|&c| image::RgbImage::from_pixel(48, 72, image::Rgb(c)))
        .collect();
    for vit in ["vit-cm", "vit-cm-dwt"] {
        let cb = ColourCodebook::load(&models.join(format!("{vit}.codebook.json"))).unwrap();
        assert_eq!((cb.model.as_str(), cb.dim, cb.k()), (vit, 192, 32));
        let bow = load_encoder(&format!("{vit}-bow"), models).unwrap();
        let plain = load_encoder(vit, models).unwrap();
        let full = bow.encode(&crops).unwrap();
        let colour = bow.encode_concept(&crops, Concept::Colour).unwrap();
        let content = plain.encode(&crops).unwrap();
        for i in 0..crops.len() {
            assert_eq!(full[i].colour.len(), 32);
            let norm: f32 = full[i].colour.iter().map(|v| v * v).sum();
            assert!((norm - 1.0).abs() < 1e-4, "{vit}: norm {norm}");
            let diff = full[i]
                .colour
                .iter()
                .zip(&colour[i].colour)
                .map(|(a, b)| (a - b).abs())
                .fold(0f32, f32::max);
            assert!(diff < 1e-5, "{vit}: colour path differs by {diff}");
            assert_eq!(full[i].content, content[i].content);
        }
        // red and blue packages use different words
        let d: f32 = full[0]
            .colour
            .iter()
            .zip(&full[1].colour)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f32>()
            .sqrt();
        assert!(d > 0.5, "{vit}: red vs blue {d}");
    }
    // a codebook for another token size is refused
    let e = load_encoder("vit-ae-bow", models)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("unknown encoder"), "{e}");
}

fn flags_the_odd_package(name: &str) {
    let enc = load_encoder(name, std::path::Path::new("models")).unwrap();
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
    assert_eq!(report.top1(), Some(3), "{name}: {report:?}");
}
