//! The study report in a real browser (headless Chromium, installed by
//! `scripts/install-chromium.sh` when missing): no console error, every image decoded, the key
//! numbers of `study.json` on the page as a reader sees it.

// The harness's helpers this test does not use (wait_until) are fine to leave unused here.
#[allow(dead_code)]
#[path = "common/browser.rs"]
mod browser;
mod common;

use browser::Browser;
use common::{stderr, tordyn};

#[test]
fn the_three_disk_report_renders_without_errors_and_shows_its_numbers() {
    let model = format!(
        "{}/../../examples/three-disk.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let dir = common::scratch("report-browser");
    let out = dir.join("study");
    let o = tordyn(&["study", &model, "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("study.json")).unwrap()).unwrap();
    let mut page = Browser::launch()
        .unwrap()
        .open(&format!("file://{}", out.join("index.html").display()))
        .unwrap();
    let errors = page.console_errors();
    assert!(errors.is_empty(), "console errors: {errors:?}");
    // Every <img> and every raster <image> inside the figures decodes to a non-empty bitmap.
    let widths = page
        .eval(
            "Promise.all([...document.images].map(i => i.decode().then(() => i.naturalWidth, () => 0))\
             .concat([...document.querySelectorAll('svg image')].map(e => { const i = new Image(); \
             i.src = e.getAttribute('href'); return i.decode().then(() => i.naturalWidth, () => 0); })))",
        )
        .unwrap();
    let widths: Vec<f64> = widths
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w.as_f64().unwrap())
        .collect();
    // The FRF heat map and its colour bar at least.
    assert!(
        widths.len() >= 2 && widths.iter().all(|w| *w > 0.0),
        "{widths:?}"
    );
    let heights = page
        .eval("[...document.querySelectorAll('svg.figure')].map(s => s.getBoundingClientRect().height)")
        .unwrap();
    let heights = heights.as_array().unwrap();
    assert!(heights.len() >= 9, "{heights:?}");
    assert!(
        heights.iter().all(|h| h.as_f64().unwrap() > 100.0),
        "{heights:?}"
    );
    // The numbers a reader looks for, as study.json has them and the page prints them.
    let text = page.eval("document.body.innerText").unwrap();
    let text = text.as_str().unwrap();
    let r = &v["results"]["optimum"];
    let numbers = [
        format!("{:.3}", r["optimal_damping_nms_per_rad"].as_f64().unwrap()),
        format!("{:.3}", r["current_a"].as_f64().unwrap()),
        format!("{:.2}x", r["reduction"].as_f64().unwrap()),
        format!("{:.3}", r["passive_max_frf"].as_f64().unwrap()),
        format!(
            "{} Hz",
            v["study"]["settings"]["band_hz"][1].as_f64().unwrap()
        ),
        v["study"]["provenance"]["inputs"][0]["sha256"]
            .as_str()
            .unwrap()
            .to_string(),
    ];
    for n in &numbers {
        assert!(text.contains(n.as_str()), "{n} not on the page");
    }
    for p in v["results"]["sweep"].as_array().unwrap() {
        let n = format!("{:.2}x", p["reduction"].as_f64().unwrap());
        assert!(text.contains(&n), "sweep reduction {n} not on the page");
    }
    let shot = dir.join("report.png");
    page.screenshot(&shot).unwrap();
    assert!(
        std::fs::metadata(&shot).unwrap().len() > 100_000,
        "blank screenshot"
    );
}
