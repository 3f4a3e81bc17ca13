//! `shelfbot run` writes a self-contained `report.html`; headless Chromium opens it, the
//! images and plots are there, and a screenshot is saved (`target/report-html/`).

mod common;

use std::path::{Path, PathBuf};

fn chromium() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("SHELFBOT_CHROMIUM") {
        return Some(PathBuf::from(p));
    }
    ["/usr/bin/chromium", "/usr/bin/chromium-browser"]
        .iter()
        .map(PathBuf::from)
        .find(|p| p.exists())
}

fn headless(bin: &Path, profile: &Path) -> std::process::Command {
    let mut c = std::process::Command::new(bin);
    c.args([
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
    ])
    .arg(format!("--user-data-dir={}", profile.display()));
    c
}

#[test]
fn report_html_is_self_contained_and_renders_in_chromium() {
    let dir = tempfile::tempdir().unwrap();
    let out = common::shelfbot()
        .args(["run", "scenarios/fault_grasp_slip.yaml", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    let page_path = dir.path().join("report.html");
    let page = std::fs::read_to_string(&page_path).unwrap();
    // self-contained: no fetched resources
    for bad in ["src=\"http", "href=\"http", "<script src", "<link "] {
        assert!(!page.contains(bad), "report.html references `{bad}`");
    }
    for id in [
        "id=\"scores\"",
        "id=\"map\"",
        "id=\"joints\"",
        "id=\"executed\"",
        "id=\"failures\"",
    ] {
        assert!(page.contains(id), "missing {id}");
    }
    assert!(page.matches("<svg").count() >= 3);
    assert!(page.contains("grasp-slip"));
    assert!(
        page.contains("id=\"perception-config\">products found by the <code>classical</code> detector, embedded by <code>efficientnet-lite0</code></p>"),
        "perception line"
    );
    let has_shelf = dir.path().join("shelf.png").exists();
    if has_shelf {
        assert!(page.contains("src=\"data:image/png;base64,"));
    }

    let Some(bin) = chromium() else {
        assert!(
            std::env::var_os("SHELFBOT_REQUIRE_CHROMIUM").is_none(),
            "SHELFBOT_REQUIRE_CHROMIUM is set but no chromium was found"
        );
        eprintln!("chromium not installed: skipping the browser half of this test");
        return;
    };
    let profile = tempfile::tempdir().unwrap();
    let url = format!("file://{}", page_path.display());
    let dom = headless(&bin, profile.path())
        .arg("--dump-dom")
        .arg(&url)
        .output()
        .unwrap();
    let dom = String::from_utf8_lossy(&dom.stdout);
    assert!(
        dom.contains("id=\"outcome\""),
        "chromium did not render the page: {dom:.300}"
    );
    assert!(dom.matches("<svg").count() >= 3, "plots missing in the DOM");
    if has_shelf {
        assert!(dom.contains("id=\"shelf\""));
    }
    let shots = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("../report-html");
    std::fs::create_dir_all(&shots).unwrap();
    let shot = shots.join("screenshot.png");
    let _ = std::fs::remove_file(&shot);
    let profile = tempfile::tempdir().unwrap();
    let status = headless(&bin, profile.path())
        .arg(format!("--screenshot={}", shot.display()))
        .arg("--window-size=1300,3200")
        .arg(&url)
        .output()
        .unwrap();
    assert!(
        shot.exists(),
        "no screenshot: {}",
        String::from_utf8_lossy(&status.stderr)
    );
    let img = image::open(&shot).unwrap().to_rgb8();
    assert_eq!(img.width(), 1300);
    // not a blank page: many distinct colours (plots, tables, the shelf image)
    let distinct: std::collections::HashSet<[u8; 3]> =
        img.pixels().step_by(7).map(|p| p.0).collect();
    assert!(
        distinct.len() > 20,
        "screenshot looks blank ({} colours)",
        distinct.len()
    );
}
