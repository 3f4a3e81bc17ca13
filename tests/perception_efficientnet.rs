//! EfficientNet-Lite0, both implementations (the direct one `shelfbot run` uses and burn's),
//! against the numpy reference of `scripts/convert_efficientnet_lite0.py` (features within
//! 1e-3 on the fixture crops, the expected ImageNet class in the top 5 of each iconic photo).

use std::path::Path;

use shelfbot::perception::efficientnet::{
    EfficientNetLite0, Lite0Direct, Lite0Impl, LiteEncoder, FEATURES, WEIGHTS_FILE,
};
use shelfbot::perception::{ConceptEncoder, PerceptionError};

fn fixtures() -> (Vec<image::RgbImage>, serde_json::Value) {
    let dir = Path::new("tests/fixtures/efficientnet");
    let reference: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("reference.json")).unwrap())
            .unwrap();
    let crops = reference["crops"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            image::open(dir.join(c["file"].as_str().unwrap()))
                .unwrap()
                .to_rgb8()
        })
        .collect();
    (crops, reference)
}

/// Features and logits of one implementation against the reference.
fn check_against_reference(feats: &[Vec<f32>], logits: &[Vec<f32>], reference: &serde_json::Value) {
    assert_eq!(feats.len(), reference["crops"].as_array().unwrap().len());
    for ((f, l), r) in feats
        .iter()
        .zip(logits)
        .zip(reference["crops"].as_array().unwrap())
    {
        let want: Vec<f64> = r["features"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert_eq!(f.len(), FEATURES);
        assert_eq!(want.len(), FEATURES);
        let max_diff = f
            .iter()
            .zip(&want)
            .map(|(a, b)| (f64::from(*a) - b).abs())
            .fold(0.0, f64::max);
        let name = r["file"].as_str().unwrap();
        eprintln!("{name}: max |feature difference| {max_diff:.2e}");
        assert!(max_diff < 1e-3, "{name}: max |difference| {max_diff}");
        let mut order: Vec<usize> = (0..l.len()).collect();
        order.sort_by(|&a, &b| l[b].total_cmp(&l[a]));
        let expected = r["expected_class"].as_u64().unwrap() as usize;
        assert!(
            order[..5].contains(&expected),
            "{name}: ImageNet class {expected} not in the top 5 {:?}",
            &order[..5]
        );
        let ref_top5: Vec<usize> = r["top5"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap() as usize)
            .collect();
        assert_eq!(
            order[0], ref_top5[0],
            "{name}: top-1 differs from the reference"
        );
    }
}

#[test]
fn features_match_the_numpy_reference_and_top5_is_sensible() {
    let net = EfficientNetLite0::load(&Path::new("models").join(WEIGHTS_FILE)).unwrap();
    let (crops, reference) = fixtures();
    assert!(crops.len() >= 3);
    let feats = net.features(&crops).unwrap();
    let logits = net.logits(&crops).unwrap();
    check_against_reference(&feats, &logits, &reference);
}

#[test]
fn the_direct_forward_matches_the_numpy_reference_in_any_batch_size() {
    let (crops, reference) = fixtures();
    let net = Lite0Direct::load(&Path::new("models").join(WEIGHTS_FILE)).unwrap();
    let logits = net.logits(&crops).unwrap();
    for batch in [1, 3, 8] {
        let feats = net.features(&crops, batch).unwrap();
        check_against_reference(&feats, &logits, &reference);
    }
    // A crop that is not square, or two sizes in one call, is an error, not a panic.
    let odd = image::RgbImage::new(40, 50);
    assert!(net.features(&[odd], 8).is_err());
    let small = image::RgbImage::new(64, 64);
    assert!(net.features(&[crops[0].clone(), small], 8).is_err());
}

#[test]
fn both_implementations_give_the_same_embeddings_at_the_pipeline_size() {
    let (crops, _) = fixtures();
    let models = Path::new("models");
    let direct = LiteEncoder::load(models, 160).unwrap();
    assert_eq!(direct.implementation(), Lite0Impl::Direct);
    let burn = LiteEncoder::load_with(models, 160, Lite0Impl::Burn, 2).unwrap();
    let (a, b) = (direct.encode(&crops).unwrap(), burn.encode(&crops).unwrap());
    assert_eq!(a.len(), crops.len());
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.colour, y.colour);
        let mut diff = 0f32;
        for (p, q) in x.content.iter().zip(&y.content) {
            diff = diff.max((p - q).abs());
        }
        assert!(diff < 1e-4, "unit-norm content differs by {diff}");
    }
}

#[test]
fn the_encoder_batches_any_crop_size_and_rejects_empty_crops() {
    let enc = LiteEncoder::load(Path::new("models"), 96).unwrap();
    let (crops, _) = fixtures();
    let small = image::imageops::resize(&crops[0], 40, 70, image::imageops::FilterType::Triangle);
    let emb = enc
        .encode(&[crops[0].clone(), small, crops[1].clone()])
        .unwrap();
    assert_eq!(emb.len(), 3);
    assert_eq!(emb[0].content.len(), FEATURES);
    assert_eq!(emb[0].colour.len(), 512);
    // The same photo at another resolution stays closer than another fruit.
    let d = |a: &[f32], b: &[f32]| a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f32>();
    assert!(d(&emb[0].content, &emb[1].content) < d(&emb[0].content, &emb[2].content));
    let empty = image::RgbImage::new(0, 0);
    assert!(matches!(
        enc.encode(&[empty]),
        Err(PerceptionError::EmptyImage { .. })
    ));
    assert!(LiteEncoder::load(Path::new("models"), 16).is_err());
    assert!(LiteEncoder::load(Path::new("no-such-folder"), 96).is_err());
}
