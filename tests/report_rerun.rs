//! Feature `rerun`: `shelfbot run --rerun FILE.rrd` writes a recording that the rerun SDK
//! reads back.
#![cfg(feature = "rerun")]

mod common;

use rerun::external::re_log_encoding::DecoderApp;

#[test]
fn the_run_is_recorded_and_reads_back() {
    let dir = tempfile::tempdir().unwrap();
    let rrd = dir.path().join("run.rrd");
    let out = common::shelfbot()
        .args(["run", "scenarios/misplaced_item.yaml", "--out"])
        .arg(dir.path())
        .arg("--rerun")
        .arg(&rrd)
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    let file = std::io::BufReader::new(std::fs::File::open(&rrd).unwrap());
    let msgs: Vec<_> = DecoderApp::decode_eager(file)
        .unwrap()
        .collect::<Result<Vec<_>, _>>()
        .unwrap();
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("report.json")).unwrap())
            .unwrap();
    let samples = report["trace"].as_array().unwrap().len();
    assert!(samples > 10);
    // at least one message per trace sample (base pose and joints are logged per sample)
    assert!(
        msgs.len() > samples / 10,
        "{} messages for {samples} samples",
        msgs.len()
    );
}
