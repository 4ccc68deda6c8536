//! The study reports in a real browser (headless Chromium, installed by
//! `scripts/install-chromium.sh` when missing): the tutorial's three-disk train and the lab rig
//! (motor, Campbell diagram, closed loop), both in one Chromium: no console error, every image
//! decoded, the key numbers of `study.json` on the page as a reader sees it.

// The harness's helpers this test does not use (wait_until) are fine to leave unused here.
#[allow(dead_code)]
#[path = "common/browser.rs"]
mod browser;
mod common;

use std::path::{Path, PathBuf};

use browser::Browser;
use common::{stderr, tordyn};
use serde_json::Value;

/// Run the study of `examples/NAME` into the scratch directory `dir`; its output directory.
fn study(name: &str, dir: &Path) -> PathBuf {
    let model = format!("{}/../../examples/{name}", env!("CARGO_MANIFEST_DIR"));
    let out = dir.join("study");
    let o = tordyn(&["study", &model, "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{name}: {}", stderr(&o));
    out
}

/// Open `out/index.html` in `browser` and check it: no console error since the page opened,
/// every image decoded, at least `figures` figures of real height, `numbers` in the page
/// text. Returns the browser, on that page.
fn check_report(browser: Browser, out: &Path, figures: usize, numbers: &[String]) -> Browser {
    let before = browser.console_errors().len();
    let mut page = browser
        .open(&format!("file://{}", out.join("index.html").display()))
        .unwrap();
    let errors = page.console_errors().split_off(before);
    assert!(
        errors.is_empty(),
        "{}: console errors: {errors:?}",
        out.display()
    );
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
        "{}: {widths:?}",
        out.display()
    );
    let heights = page
        .eval("[...document.querySelectorAll('svg.figure')].map(s => s.getBoundingClientRect().height)")
        .unwrap();
    let heights = heights.as_array().unwrap();
    assert!(heights.len() >= figures, "{}: {heights:?}", out.display());
    assert!(
        heights.iter().all(|h| h.as_f64().unwrap() > 100.0),
        "{}: {heights:?}",
        out.display()
    );
    let text = page.eval("document.body.innerText").unwrap();
    let text = text.as_str().unwrap();
    for n in numbers {
        assert!(
            text.contains(n.as_str()),
            "{}: {n} not on the page",
            out.display()
        );
    }
    page
}

/// The numbers a reader looks for, as study.json has them and the page prints them: the
/// optimum, the band, the model's SHA-256 and each sweep reduction.
fn key_numbers(v: &Value) -> Vec<String> {
    let r = &v["results"]["optimum"];
    let mut numbers = vec![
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
    for p in v["results"]["sweep"].as_array().unwrap() {
        numbers.push(format!("{:.2}x", p["reduction"].as_f64().unwrap()));
    }
    numbers
}

fn read_json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn the_three_disk_and_lab_rig_reports_render_without_errors_and_show_their_numbers() {
    let three_dir = common::scratch("report-browser");
    let lab_dir = common::scratch("report-browser-lab-rig");
    // Both studies at once (one per core), then one Chromium for both pages.
    let (three, lab) = std::thread::scope(|s| {
        let lab = s.spawn(|| study("lab-rig.toml", &lab_dir));
        let three = study("three-disk.toml", &three_dir);
        (three, lab.join().unwrap())
    });
    let v = read_json(&three.join("study.json"));
    let Some(browser) = Browser::launch().unwrap() else {
        return;
    };
    let mut page = check_report(browser, &three, 9, &key_numbers(&v));
    let shot = three_dir.join("report.png");
    page.screenshot(&shot).unwrap();
    assert!(
        std::fs::metadata(&shot).unwrap().len() > 100_000,
        "blank screenshot"
    );
    // The lab rig's report has what the three-disk train's has not: the optimum with the
    // motor, the start-up, the Campbell diagram and the closed loop.
    let v = read_json(&lab.join("study.json"));
    let mut numbers = key_numbers(&v);
    numbers.push(format!(
        "{:.2}x",
        v["results"]["optimum_with_motor"]["reduction"]
            .as_f64()
            .unwrap()
    ));
    // The paper's band, unchanged by the model-derived default.
    assert_eq!(
        v["study"]["settings"]["band_hz"],
        serde_json::json!([0.5, 150.5])
    );
    for heading in [
        "Direct-on-line start-up",
        "Interference (Campbell) diagram",
        "Closed-loop semi-active control",
    ] {
        numbers.push(heading.to_string());
    }
    let mut page = check_report(page, &lab, 13, &numbers);
    // Issue 33 item 2: the screenshot holds the whole page, the closed loop (the last
    // section) included, and the report states the height the screenshot script reads.
    let full = page
        .eval("Number(document.documentElement.dataset.fullHeight)")
        .unwrap()
        .as_f64()
        .unwrap();
    let closed_loop = page
        .eval("[...document.querySelectorAll('h2')].find(h => h.textContent.startsWith('Closed-loop')).getBoundingClientRect().bottom + window.scrollY")
        .unwrap()
        .as_f64()
        .unwrap();
    // Outside the study directory, so that the study re-runs into it.
    let shot = lab_dir.with_file_name("report-browser-lab-rig-report.png");
    page.screenshot(&shot).unwrap();
    let png = std::fs::read(&shot).unwrap();
    let height = u32::from_be_bytes(png[20..24].try_into().unwrap()) as f64;
    assert!(
        full > 16_000.0,
        "the page is {full} px (the old fixed window was 16000)"
    );
    assert!(
        closed_loop < full && height >= closed_loop,
        "{height} px, closed loop at {closed_loop}"
    );
    drop(page);
    let rerun = study("lab-rig.toml", &lab_dir);
    assert!(rerun.join("index.html").exists());
}
