//! The headless-browser harness (`common/browser.rs`) itself: it must see what the report and
//! monitoring-page tests rely on it to see, or those tests could pass on a broken page.

#[path = "common/browser.rs"]
mod browser;

use browser::Browser;
use std::time::Duration;

/// A page with one decodable image, one broken image, a console error and a script that fills
/// in text later: the harness must report each of these.
const PAGE: &str = r#"<!doctype html><html><body>
<img id="good" src="data:image/svg+xml;utf8,<svg xmlns='http://www.w3.org/2000/svg' width='40' height='30'><rect width='40' height='30'/></svg>">
<img id="broken" src="does-not-exist.png">
<p id="late"></p>
<script>
console.error("deliberate error 7.7");
setTimeout(() => { document.getElementById("late").textContent = "filled"; }, 200);
</script>
</body></html>"#;

#[test]
fn the_harness_sees_images_console_errors_and_late_text() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("browser-harness");
    std::fs::create_dir_all(&dir).unwrap();
    let page = dir.join("page.html");
    std::fs::write(&page, PAGE).unwrap();
    let Some(browser) = Browser::launch().unwrap() else {
        return;
    };
    let mut browser = browser.open(&format!("file://{}", page.display())).unwrap();

    let widths = browser
        .eval("[...document.images].map(i => [i.id, i.naturalWidth])")
        .unwrap();
    assert_eq!(widths, serde_json::json!([["good", 40], ["broken", 0]]));

    let errors = browser.console_errors();
    assert!(
        errors.iter().any(|e| e.contains("deliberate error 7.7")),
        "console.error not seen: {errors:?}"
    );
    assert!(
        errors
            .iter()
            .any(|e| e.contains("does-not-exist.png") || e.contains("ERR_FILE_NOT_FOUND")),
        "the failed image load not seen: {errors:?}"
    );

    browser
        .wait_until(
            "document.getElementById('late').textContent === 'filled'",
            Duration::from_secs(10),
        )
        .unwrap();

    let shot = dir.join("page.png");
    browser.screenshot(&shot).unwrap();
    let png = std::fs::read(&shot).unwrap();
    assert_eq!(
        &png[..8],
        b"\x89PNG\r\n\x1a\n",
        "the screenshot is not a PNG"
    );
}
