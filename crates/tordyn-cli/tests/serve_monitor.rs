//! The monitoring page of `tordyn serve --http` in headless Chromium (issue 14 item 5): after
//! a run through the server the page shows the strategy, the status and the exchange count,
//! draws both canvases (pixels of the series' colours, not only axes), and logs no console
//! error; its data endpoint carries the signals the page draws.

#[path = "common/browser.rs"]
mod browser;
mod common;

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::Duration;

use browser::Browser;
use common::{scratch, stderr, tordyn, KillOnDrop};

#[test]
fn the_monitoring_page_shows_the_live_signals() {
    let dir = scratch("serve-monitor");
    let model = format!("{}/../../examples/lab-rig.toml", env!("CARGO_MANIFEST_DIR"));
    let control = format!(
        "{}/../../examples/lab-rig.control.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let mut server = KillOnDrop(
        Command::new(env!("CARGO_BIN_EXE_tordyn"))
            .args([
                "serve",
                "--control",
                &control,
                "--model",
                &model,
                "--strategy",
                "on-off",
            ])
            .args(["--listen", "127.0.0.1:0", "--http", "127.0.0.1:0"])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    let mut lines = BufReader::new(server.stdout.take().unwrap()).lines();
    let first = lines.next().unwrap().unwrap();
    let addr = first
        .split(" on ")
        .nth(1)
        .and_then(|r| r.split(';').next())
        .unwrap()
        .to_string();
    let second = lines.next().unwrap().unwrap();
    let page = second
        .strip_prefix("monitoring page: ")
        .unwrap()
        .to_string();
    let url = format!("tcp://{addr}");
    let out = dir.join("sim");
    let o = tordyn(&[
        "simulate",
        &model,
        "--control",
        &control,
        "--duration",
        "0.5",
        "--controller",
        &url,
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let mut b = Browser::launch().unwrap().open(&page).unwrap();
    b.wait_until(
        "Number(document.body.dataset.exchanges) === 501",
        Duration::from_secs(20),
    )
    .unwrap();
    let text = b.eval("[document.getElementById('strategy').textContent, document.getElementById('status').textContent]").unwrap();
    assert_eq!(text, serde_json::json!(["on-off", "ok"]));
    // Each canvas holds pixels of the first series' colour (#1f77b4), i.e. a drawn line.
    let coloured = b
        .eval(
            "['measured', 'currents'].map(id => { const c = document.getElementById(id); \
             const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data; let n = 0; \
             for (let k = 0; k < d.length; k += 4) if (Math.abs(d[k] - 31) < 30 && Math.abs(d[k+1] - 119) < 30 && Math.abs(d[k+2] - 180) < 30 && d[k+3] > 100) n++; \
             return n; })",
        )
        .unwrap();
    let counts: Vec<u64> = serde_json::from_value(coloured).unwrap();
    assert!(
        counts.iter().all(|n| *n > 200),
        "drawn pixels per canvas: {counts:?}"
    );
    // The data: 4 sensors, 2 dampers, a time axis at most 500 samples per second.
    let shape = b
        .eval("fetch('/state.json').then(r => r.json()).then(s => [s.sensors.length, s.dampers.length, s.time_s.length, s.measured[0].length])")
        .unwrap();
    assert_eq!(shape, serde_json::json!([4, 2, 251, 251]));
    assert!(b.console_errors().is_empty(), "{:?}", b.console_errors());
    let _ = b.screenshot(&dir.join("monitor.png"));
    server.kill().unwrap();
    let _ = server.wait();
}
