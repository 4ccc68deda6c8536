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
    let Some(b) = Browser::launch().unwrap() else {
        return;
    };
    let mut b = b.open(&page).unwrap();
    b.wait_until(
        "Number(document.body.dataset.exchanges) === 501",
        Duration::from_secs(20),
    )
    .unwrap();
    let text = b.eval("[document.getElementById('strategy').textContent, document.getElementById('status').textContent]").unwrap();
    assert_eq!(text, serde_json::json!(["on-off", "ok"]));
    // One measured panel per unit (N m, rad/s: never one axis), then the currents; each
    // canvas holds coloured pixels (a series' line, not only grey axes and black text).
    let units = b
        .eval("[...document.querySelectorAll('#measured canvas')].map(c => c.dataset.unit)")
        .unwrap();
    assert_eq!(units, serde_json::json!(["N m", "rad/s"]));
    let coloured = b
        .eval(
            "[...document.querySelectorAll('#measured canvas'), document.getElementById('currents')].map(c => { \
             const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data; let n = 0; \
             for (let k = 0; k < d.length; k += 4) if (Math.abs(d[k] - d[k+1]) + Math.abs(d[k+1] - d[k+2]) > 60 && d[k+3] > 100) n++; \
             return n; })",
        )
        .unwrap();
    let counts: Vec<u64> = serde_json::from_value(coloured).unwrap();
    assert_eq!(counts.len(), 3);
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
    // The page's server: a foreign Host (a DNS-rebinding page) is refused; a client that sends
    // nothing does not hold the page from the others, and is cut at the request deadline.
    let host = page
        .trim_start_matches("http://")
        .trim_end_matches('/')
        .to_string();
    let get = |host_header: &str| -> String {
        use std::io::{Read, Write};
        let mut s = std::net::TcpStream::connect(&host).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
        write!(s, "GET /state.json HTTP/1.1\r\nHost: {host_header}\r\n\r\n").unwrap();
        let mut r = String::new();
        let _ = s.read_to_string(&mut r);
        r.lines().next().unwrap_or("").to_string()
    };
    assert_eq!(get("evil.example:80"), "HTTP/1.1 421 Misdirected Request");
    let silent = std::net::TcpStream::connect(&host).unwrap();
    let t0 = std::time::Instant::now();
    assert_eq!(get(&host), "HTTP/1.1 200 OK");
    let beside = t0.elapsed();
    {
        use std::io::Read;
        let mut silent = silent;
        silent
            .set_read_timeout(Some(Duration::from_secs(10)))
            .unwrap();
        let mut r = String::new();
        let _ = silent.read_to_string(&mut r);
        assert!(r.starts_with("HTTP/1.1 408"), "{r}");
        eprintln!(
            "a request beside a silent client: {beside:?}; the silent one cut after {:?}",
            t0.elapsed()
        );
    }
    server.kill().unwrap();
    let _ = server.wait();
}
