//! The monitoring page of `tordyn serve --http` (issue 14 item 5): a minimal HTTP/1.1 server
//! with two resources, the page (`/`, one HTML file with inline script that draws the measured
//! signals, one panel per unit, the coil currents and set-points and the status on canvases)
//! and its data (`/state.json`, polled by the page).
//!
//! Bounded as the rig needs it (issue 28 item 7): a thread per request, at most
//! [`MAX_REQUESTS`] at once (more get 503 at once), each with a whole-request deadline of
//! [`REQUEST_LIMIT`] (a slow client gets 408 and cannot hold the page for the others), a head of
//! at most 8 KiB, and the `Host` header checked against the bound address (a DNS-rebinding page
//! in the operator's browser names its own host, and gets 421 instead of `/state.json`).

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use tordyn_rig::monitor::Live;

const PAGE: &str = include_str!("../../../assets/monitor.html");

/// Requests served at once.
pub const MAX_REQUESTS: usize = 8;
/// Longest a request may take from its connection to its last header byte.
pub const REQUEST_LIMIT: Duration = Duration::from_secs(2);

/// Listen on `addr` and serve the page from a thread; the address bound.
pub fn spawn(addr: SocketAddr, live: Live) -> anyhow::Result<SocketAddr> {
    let listener = TcpListener::bind(addr)
        .map_err(|e| anyhow::anyhow!("cannot listen on {addr} for --http: {e}"))?;
    let bound = listener.local_addr()?;
    let busy = Arc::new(AtomicUsize::new(0));
    std::thread::Builder::new()
        .name("tordyn-serve-http".into())
        .spawn(move || {
            for mut stream in listener.incoming().flatten() {
                if busy.fetch_add(1, Ordering::SeqCst) >= MAX_REQUESTS {
                    busy.fetch_sub(1, Ordering::SeqCst);
                    let _ = stream.set_write_timeout(Some(Duration::from_millis(200)));
                    let _ = respond(
                        &mut stream,
                        "503 Service Unavailable",
                        "text/plain",
                        b"busy",
                    );
                    continue;
                }
                let (live, held) = (live.clone(), busy.clone());
                let spawned = std::thread::Builder::new()
                    .name("tordyn-serve-http-request".into())
                    .spawn(move || {
                        let _ = answer(stream, &live, bound);
                        held.fetch_sub(1, Ordering::SeqCst);
                    });
                if spawned.is_err() {
                    // The closure, and with it its decrement, never ran.
                    busy.fetch_sub(1, Ordering::SeqCst);
                }
            }
        })?;
    Ok(bound)
}

/// Whether a request's `Host` names the page's own address (`127.0.0.1:PORT`, `[::1]:PORT` or
/// `localhost:PORT`; the port may be left out only for port 80).
pub fn host_allowed(host: &str, bound: SocketAddr) -> bool {
    let host = host.trim().to_ascii_lowercase();
    let port = bound.port();
    // An IPv6 address is bracketed in a Host header (RFC 3986), an IPv4 one is not.
    let ip = match bound.ip() {
        std::net::IpAddr::V4(a) => a.to_string(),
        std::net::IpAddr::V6(a) => format!("[{a}]"),
    };
    let names = [ip, "localhost".to_string()];
    names
        .iter()
        .any(|n| host == format!("{n}:{port}") || (port == 80 && host == *n))
}

fn answer(mut stream: TcpStream, live: &Live, bound: SocketAddr) -> std::io::Result<()> {
    let deadline = Instant::now() + REQUEST_LIMIT;
    stream.set_write_timeout(Some(REQUEST_LIMIT))?;
    let mut buf = [0u8; 8192];
    let mut have = 0;
    // Up to the end of the request head (a GET has no body), at most 8 KiB, all of it before
    // the deadline (not per read: a byte a second would otherwise hold the thread for ever).
    while !buf[..have].windows(4).any(|w| w == b"\r\n\r\n") {
        if have == buf.len() {
            return respond(
                &mut stream,
                "431 Request Header Fields Too Large",
                "text/plain",
                b"too large",
            );
        }
        let Some(left) = deadline.checked_duration_since(Instant::now()) else {
            return respond(
                &mut stream,
                "408 Request Timeout",
                "text/plain",
                b"too slow",
            );
        };
        stream.set_read_timeout(Some(left.max(Duration::from_millis(1))))?;
        let n = match stream.read(&mut buf[have..]) {
            Ok(n) => n,
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                return respond(
                    &mut stream,
                    "408 Request Timeout",
                    "text/plain",
                    b"too slow",
                )
            }
            Err(e) => return Err(e),
        };
        if n == 0 {
            return Ok(());
        }
        have += n;
    }
    let head = String::from_utf8_lossy(&buf[..have]);
    let mut words = head.split_whitespace();
    let (method, path) = (words.next().unwrap_or(""), words.next().unwrap_or(""));
    let host = head
        .lines()
        .skip(1)
        .find_map(|l| {
            let (name, value) = l.split_once(':')?;
            name.trim().eq_ignore_ascii_case("host").then_some(value)
        })
        .unwrap_or("");
    if !host_allowed(host, bound) {
        return respond(
            &mut stream,
            "421 Misdirected Request",
            "text/plain",
            b"the Host header must name the page's own address",
        );
    }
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

#[cfg(test)]
mod tests {
    use super::host_allowed;

    #[test]
    fn only_the_pages_own_address_is_a_host() {
        let v4 = "127.0.0.1:8080".parse().unwrap();
        for ok in [
            "127.0.0.1:8080",
            "localhost:8080",
            "LOCALHOST:8080",
            " 127.0.0.1:8080",
        ] {
            assert!(host_allowed(ok, v4), "{ok}");
        }
        for bad in [
            "evil.example:8080",
            "127.0.0.1:8081",
            "127.0.0.1",
            "",
            "localhost",
        ] {
            assert!(!host_allowed(bad, v4), "{bad}");
        }
        let v6 = "[::1]:9000".parse().unwrap();
        assert!(host_allowed("[::1]:9000", v6));
        assert!(!host_allowed("::1:9000", v6));
    }
}
