//! `shelfbot run --out DIR` writes the rendered shelf with the detected boxes next to
//! report.json: the flagged box in red.

mod common;

#[test]
fn run_writes_the_shelf_image_with_the_flagged_box_in_red() {
    let dir = tempfile::tempdir().unwrap();
    let out = common::shelfbot()
        .args(["run", "scenarios/misplaced_item.yaml", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("report.json")).unwrap())
            .unwrap();
    let img = image::open(dir.path().join("shelf.png")).unwrap().to_rgb8();
    // The flagged box of the report is outlined in red in the image.
    let rows = report["perception"]["rows"].as_array().unwrap();
    let flagged: Vec<&serde_json::Value> = rows
        .iter()
        .flat_map(|r| r["boxes"].as_array().unwrap())
        .filter(|b| !b["flagged"].is_null())
        .collect();
    assert_eq!(flagged.len(), 1, "{flagged:?}");
    let b = &flagged[0]["bbox"];
    let (x, y) = (
        b["x"].as_u64().unwrap() as u32,
        b["y"].as_u64().unwrap() as u32,
    );
    let w = b["w"].as_u64().unwrap() as u32;
    assert!(x + w < img.width() && y < img.height());
    let red = |p: &image::Rgb<u8>| p.0[0] > 200 && p.0[1] < 60 && p.0[2] < 60;
    assert!(red(img.get_pixel(x - 1, y - 1)));
    assert!(red(img.get_pixel(x + w / 2, y - 2)));
    // Unflagged boxes are not red.
    let other = rows
        .iter()
        .flat_map(|r| r["boxes"].as_array().unwrap())
        .find(|b| b["flagged"].is_null())
        .unwrap();
    let (ox, oy) = (
        other["bbox"]["x"].as_u64().unwrap() as u32,
        other["bbox"]["y"].as_u64().unwrap() as u32,
    );
    assert!(!red(img.get_pixel(ox - 1, oy - 1)));
}
