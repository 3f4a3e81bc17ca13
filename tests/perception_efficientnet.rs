//! EfficientNet-Lite0, both implementations (the direct one `shelfbot run` uses and burn's),
//! against the numpy reference of `scripts/convert_efficientnet_lite0.py` (features within
//! 1e-3 on the fixture crops, the expected ImageNet class in the top 5 of each iconic photo).

use std::path::Path;

use shelfbot::perception::efficientnet::{
    ContentCentre, EfficientNetLite0, Lite0Direct, Lite0Impl, LiteEncoder, DEFAULT_BATCH, FEATURES,
    WEIGHTS_FILE,
};
use shelfbot::perception::{Concept, ConceptEncoder, PerceptionError};

mod common;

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

#[test]
fn the_committed_centre_covers_every_size_the_encoder_is_used_at() {
    let c = ContentCentre::load(Path::new("models")).unwrap();
    assert_eq!(c.split, "train-fit");
    assert!(c.crops > 1000, "{} crops", c.crops);
    for size in [64, 96, 128, 160, 224] {
        let v = c.for_size(size).unwrap();
        assert_eq!(v.len(), FEATURES);
        assert!(v.iter().all(|x| x.is_finite() && *x >= 0.0));
        assert!(v.iter().any(|x| *x > 0.0), "{size} px: an all-zero centre");
    }
    assert_ne!(c.for_size(64).unwrap(), c.for_size(160).unwrap());
    assert!(c.for_size(200).is_err());
    let enc = shelfbot::perception::config::PerceptionConfig::pipeline()
        .load_encoder()
        .unwrap();
    assert_eq!(enc.name(), "efficientnet-lite0");
}

/// Shelf crops of GroZi products: (product, crop) in product order, `per` crops each.
fn grozi_crops(products: usize, per: usize) -> Option<Vec<(usize, image::RgbImage)>> {
    let dir = common::shared_data("SHELFBOT_GROZI_DATA", "grozi/products")?;
    let mut folders: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_dir())
        .collect();
    folders.sort();
    let mut out = Vec::new();
    for (i, f) in folders.iter().take(products).enumerate() {
        let mut files: Vec<_> = std::fs::read_dir(f)
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        files.sort();
        for p in files.iter().take(per) {
            out.push((i, image::open(p).unwrap().to_rgb8()));
        }
    }
    Some(out)
}

/// A global threshold at the 95th percentile of same-product nearest-neighbour distances
/// (`both` slice, as the pipeline's rule sees it): the share of crops whose nearest crop of
/// another product lies beyond it. 5 crops per product, like the facings of one shelf row.
fn recall_at_a_global_threshold(
    enc: &LiteEncoder,
    images: &[image::RgbImage],
    labels: &[usize],
) -> f64 {
    let e: Vec<Vec<f32>> = enc
        .encode(images)
        .unwrap()
        .iter()
        .map(|e| e.slice(Concept::Both))
        .collect();
    let d = |a: &[f32], b: &[f32]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y) * (x - y))
            .sum::<f32>()
            .sqrt()
    };
    let (mut same, mut other) = (Vec::new(), Vec::new());
    for i in 0..e.len() {
        let (mut s, mut o) = (f32::INFINITY, f32::INFINITY);
        for j in (0..e.len()).filter(|&j| j != i) {
            let x = d(&e[i], &e[j]);
            if labels[i] == labels[j] {
                s = s.min(x);
            } else {
                o = o.min(x);
            }
        }
        same.push(s);
        other.push(o);
    }
    same.sort_by(f32::total_cmp);
    let t = same[(0.95 * same.len() as f64) as usize];
    other.iter().filter(|&&o| o > t).count() as f64 / other.len() as f64
}

#[test]
fn centring_lets_one_threshold_separate_more_products() {
    let Some(crops) = grozi_crops(12, 5) else {
        return;
    };
    let images: Vec<_> = crops.iter().map(|(_, c)| c.clone()).collect();
    let labels: Vec<usize> = crops.iter().map(|(l, _)| *l).collect();
    let models = Path::new("models");
    let centred = LiteEncoder::load(models, 160).unwrap();
    let raw = LiteEncoder::load_uncentred(models, 160, Lite0Impl::Direct, DEFAULT_BATCH).unwrap();
    assert!(centred.is_centred() && !raw.is_centred());
    let c = recall_at_a_global_threshold(&centred, &images, &labels);
    let r = recall_at_a_global_threshold(&raw, &images, &labels);
    eprintln!(
        "other product beyond the 95th percentile of facings: centred {c:.3}, uncentred {r:.3}"
    );
    assert!(
        c > r,
        "centred {c} does not separate more than uncentred {r}"
    );
}
