//! The Haar DWT against PyWavelets reference values (fixture from
//! `scripts/perception_dwt_fixture.py`).

use serde_json::Value;
use shelfbot::perception::dwt::{haar_dwt2, haar_idwt2};

fn floats(v: &Value) -> Vec<f32> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number") as f32)
        .collect()
}

#[test]
fn haar_bands_match_pywavelets_and_invert_exactly() {
    let text = std::fs::read_to_string("tests/fixtures/perception/haar_dwt2.json").unwrap();
    let fixture: Value = serde_json::from_str(&text).unwrap();
    let cases = fixture["cases"].as_array().unwrap();
    assert!(cases.len() >= 3);
    for case in cases {
        let (h, w) = (
            case["height"].as_u64().unwrap() as usize,
            case["width"].as_u64().unwrap() as usize,
        );
        let x = floats(&case["x"]);
        let b = haar_dwt2(&x, w, h).unwrap();
        for (ours, theirs) in [(&b.ll, "cA"), (&b.lh, "cH"), (&b.hl, "cV"), (&b.hh, "cD")] {
            let reference = floats(&case[theirs]);
            assert_eq!(ours.len(), reference.len());
            for (a, r) in ours.iter().zip(&reference) {
                assert!((a - r).abs() < 1e-5, "{theirs}: {a} vs {r} ({w}x{h})");
            }
        }
        let y = haar_idwt2(&b).unwrap();
        for (a, r) in x.iter().zip(&y) {
            assert!((a - r).abs() < 1e-5);
        }
    }
}
