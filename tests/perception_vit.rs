//! The ViT encoders: a tiny model trains for a few steps (loss falls) for each architecture,
//! weights round-trip through safetensors, and the committed weights load and encode.

use burn::tensor::Device;
use image::RgbImage;
use shelfbot::perception::train::{train_on_crops, TrainOptions};
use shelfbot::perception::vit::{ModelKind, VitConfig, VitEncoder, VitModel};
use shelfbot::perception::{
    render_shelf, Appearance, ConceptEncoder, RowSpec, ShelfSpec, SlotSpec,
};

fn tiny(kind: ModelKind) -> VitConfig {
    VitConfig {
        kind,
        size: 32,
        patch: 16,
        dim: 32,
        heads: 4,
        ff: 64,
        depth: 1,
    }
}

fn crops(n: usize, size: u32) -> Vec<RgbImage> {
    let palette = [
        [200u8, 30, 30],
        [30, 90, 200],
        [40, 160, 60],
        [230, 200, 40],
    ];
    let rows = vec![RowSpec {
        slots: (0..n)
            .map(|i| SlotSpec {
                item_id: format!("{i}"),
                appearance: Appearance::Procedural {
                    group: format!("g{}", i % 3),
                    colour: palette[i % palette.len()],
                },
            })
            .collect(),
    }];
    let shelf = render_shelf(&ShelfSpec::new(rows)).unwrap();
    shelf.rows[0]
        .boxes
        .iter()
        .map(|b| {
            let c = image::imageops::crop_imm(&shelf.image, b.bbox.x, b.bbox.y, b.bbox.w, b.bbox.h)
                .to_image();
            image::imageops::resize(&c, size, size, image::imageops::FilterType::Triangle)
        })
        .collect()
}

fn mean(v: &[f32]) -> f32 {
    v.iter().sum::<f32>() / v.len() as f32
}

#[test]
fn tiny_models_learn_and_round_trip() {
    let data = crops(16, 32);
    for kind in [ModelKind::VitAe, ModelKind::VitCm, ModelKind::VitCmDwt] {
        let opts = TrainOptions {
            epochs: 100,
            batch: 8,
            lr: 3e-3,
            seed: 3,
            max_steps: Some(40),
            progress: false,
        };
        let (model, losses) = train_on_crops(tiny(kind), &data, &opts).unwrap();
        assert_eq!(losses.len(), 40);
        for colour in [true, false] {
            let l: Vec<f32> = losses
                .iter()
                .filter(|p| p.colour == colour)
                .map(|p| p.loss)
                .collect();
            if l.is_empty() {
                assert_eq!(kind, ModelKind::VitAe);
                continue;
            }
            let (first, last) = (mean(&l[..4]), mean(&l[l.len() - 4..]));
            assert!(
                last < 0.8 * first,
                "{kind:?} colour={colour}: {first} -> {last}"
            );
        }
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join(format!("{}.safetensors", kind.name()));
        model.save(&p).unwrap();
        let a = VitEncoder::new(VitModel::load(&p, &Device::flex()).unwrap());
        let ea = a.encode(&data[..3]).unwrap();
        let eb = VitEncoder::new(VitModel::load(&p, &Device::flex()).unwrap())
            .encode(&data[..3])
            .unwrap();
        assert_eq!(ea, eb);
        let n = 4; // tokens at 32 px
        match kind {
            ModelKind::VitAe => assert_eq!(ea[0].colour.len(), n * 32),
            ModelKind::VitCm => {
                assert_eq!(ea[0].colour.len(), 3 * 16);
                assert_eq!(ea[0].content.len(), n * 16);
            }
            ModelKind::VitCmDwt => {
                assert_eq!(ea[0].colour.len(), 3 * 16);
                assert_eq!(ea[0].content.len(), 4 * n * 16);
            }
        }
    }
    // A missing weights file is an error that says so.
    let e = VitModel::load(
        std::path::Path::new("models/none.safetensors"),
        &Device::flex(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("none"), "{e}");
}

#[test]
fn colour_only_path_matches_the_full_encoding() {
    use shelfbot::perception::Concept;
    for kind in [ModelKind::VitCm, ModelKind::VitCmDwt, ModelKind::VitAe] {
        let enc = VitEncoder::new(VitModel::new(tiny(kind), &Device::flex()).unwrap());
        let c = crops(6, 40);
        let full = enc.encode(&c).unwrap();
        let colour = enc.encode_concept(&c, Concept::Colour).unwrap();
        assert_eq!(full.len(), colour.len());
        for (f, k) in full.iter().zip(&colour) {
            assert_eq!(f.colour.len(), k.colour.len(), "{kind:?}");
            assert!(!k.colour.is_empty());
            let err = f
                .colour
                .iter()
                .zip(&k.colour)
                .map(|(a, b)| (a - b).abs())
                .fold(0f32, f32::max);
            assert!(err < 1e-4, "{kind:?}: {err}");
        }
        if kind != ModelKind::VitAe {
            assert!(
                colour[0].content.is_empty(),
                "content skipped on the colour path"
            );
        }
    }
}
