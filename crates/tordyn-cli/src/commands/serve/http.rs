//! The monitoring page of `tordyn serve --http` (issue 14 item 5): a minimal HTTP/1.1 server
//! on its own thread with two resources, the page (`/`, one HTML file with inline script that
//! draws the torque-meter signals, the coil currents and set-points and the status on a
//! canvas) and its data (`/state.json`, polled by the page). Requests are bounded in size and
//! time; one connection at a time (it is an operator's view, not a web service).

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::time::Duration;

use tordyn_rig::monitor::Live;

const PAGE: &str = include_str!("../../../assets/monitor.html");

/// Listen on `addr` and serve the page from a thread; the address bound.
pub fn spawn(addr: SocketAddr, live: Live) -> anyhow::Result<SocketAddr> {
    let listener = TcpListener::bind(addr)
        .map_err(|e| anyhow::anyhow!("cannot listen on {addr} for --http: {e}"))?;
    let bound = listener.local_addr()?;
    std::thread::Builder::new()
        .name("tordyn-serve-http".into())
        .spawn(move || {
            for stream in listener.incoming().flatten() {
                let _ = answer(stream, &live);
            }
        })?;
    Ok(bound)
}

fn answer(mut stream: TcpStream, live: &Live) -> std::io::Result<()> {
    stream.set_read_timeout(Some(Duration::from_secs(2)))?;
    stream.set_write_timeout(Some(Duration::from_secs(2)))?;
    let mut buf = [0u8; 8192];
    let mut have = 0;
    // Up to the end of the request head (a GET has no body), at most 8 KiB.
    while !buf[..have].windows(4).any(|w| w == b"\r\n\r\n") {
        if have == buf.len() {
            return respond(
                &mut stream,
                "431 Request Header Fields Too Large",
                "text/plain",
                b"too large",
            );
        }
        let n = stream.read(&mut buf[have..])?;
        if n == 0 {
            return Ok(());
        }
        have += n;
    }
    let head = String::from_utf8_lossy(&buf[..have]);
    let mut words = head.split_whitespace();
    let (method, path) = (words.next().unwrap_or(""), words.next().unwrap_or(""));
    if method != "GET" {
        return respond(
            &mut stream,
            "405 Method Not Allowed",
            "text/plain",
            b"GET only",
        );
    }
    match path.split('?').next().unwrap_or("") {
        "/" | "/index.html" => respond(
            &mut stream,
            "200 OK",
            "text/html; charset=utf-8",
            PAGE.as_bytes(),
        ),
        "/state.json" => respond(
            &mut stream,
            "200 OK",
            "application/json",
            live.json().as_bytes(),
        ),
        _ => respond(&mut stream, "404 Not Found", "text/plain", b"not found"),
    }
}

fn respond(stream: &mut TcpStream, status: &str, kind: &str, body: &[u8]) -> std::io::Result<()> {
    let head = format!(
        "HTTP/1.1 {status}\r\nContent-Type: {kind}\r\nContent-Length: {}\r\nCache-Control: no-store\r\nConnection: close\r\n\r\n",
        body.len()
    );
    stream.write_all(head.as_bytes())?;
    stream.write_all(body)
}
