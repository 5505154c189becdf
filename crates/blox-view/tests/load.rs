//! The viewer under load (issue 19, item 5): 64 client threads send GET requests
//! in a loop for 10 s (`BLOXNET_LOAD_SECS` overrides, for local runs) to a server
//! on 127.0.0.1 serving the fixture run folder. Every answer must be a well-formed
//! HTTP response with the status its path calls for, or the documented 503 when the
//! server is full; most must be served; the process's threads and resident memory
//! stay bounded; and the server still answers afterwards.
//!
//! Alone in its test binary: it reads its own process's thread count.

use blox_view::Server;
use blox_view::server::{MAX_CONNECTIONS, MAX_REFUSING};
use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

const CLIENTS: usize = 64;

/// A field of /proc/self/status ("Threads", "VmRSS" in kB).
fn proc_status(key: &str) -> u64 {
    let text = std::fs::read_to_string("/proc/self/status").unwrap();
    text.lines()
        .find_map(|l| l.strip_prefix(key)?.strip_prefix(':'))
        .and_then(|v| v.split_whitespace().next()?.parse().ok())
        .unwrap_or_else(|| panic!("no {key} in /proc/self/status"))
}

/// Requests and the statuses each may get besides 503.
const TARGETS: &[(&str, u16)] = &[
    ("/", 200),
    ("/api/run", 200),
    ("/files/report.json", 200),
    ("/viewer.js", 200),
    ("/files/best/iso.png", 200),
    ("/files/missing.json", 404),
    ("/files/%2e%2e/Cargo.toml", 403),
];

/// One GET: the status, after checking that the answer is well formed (a status
/// line, headers, a body as long as Content-Length says).
fn get(addr: SocketAddr, target: &str) -> Result<u16, String> {
    let mut s = TcpStream::connect_timeout(&addr, Duration::from_secs(5))
        .map_err(|e| format!("connect: {e}"))?;
    s.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
    // Close with a reset, not a FIN: hundreds of thousands of connections would
    // otherwise leave enough TIME_WAIT sockets to run out of loopback ports.
    set_linger_zero(&s);
    write!(s, "GET {target} HTTP/1.1\r\nHost: x\r\n\r\n").map_err(|e| format!("send: {e}"))?;
    let mut buf = Vec::new();
    s.read_to_end(&mut buf).map_err(|e| format!("read: {e}"))?;
    let end = buf
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .ok_or_else(|| format!("no header end in {} bytes", buf.len()))?;
    let head = String::from_utf8_lossy(&buf[..end]);
    let status: u16 = head
        .strip_prefix("HTTP/1.1 ")
        .and_then(|r| r.get(..3)?.parse().ok())
        .ok_or_else(|| format!("bad status line: {head:?}"))?;
    let length: usize = head
        .lines()
        .find_map(|l| l.strip_prefix("Content-Length: "))
        .and_then(|v| v.trim().parse().ok())
        .ok_or_else(|| format!("no Content-Length: {head:?}"))?;
    if buf.len() - end - 4 != length {
        return Err(format!(
            "body of {} bytes, Content-Length {length}",
            buf.len() - end - 4
        ));
    }
    Ok(status)
}

#[allow(unsafe_code)]
fn set_linger_zero(s: &TcpStream) {
    use std::os::fd::AsRawFd;
    let l = libc::linger {
        l_onoff: 1,
        l_linger: 0,
    };
    // SAFETY: a valid socket and a linger struct of the size given.
    let r = unsafe {
        libc::setsockopt(
            s.as_raw_fd(),
            libc::SOL_SOCKET,
            libc::SO_LINGER,
            (&l as *const libc::linger).cast(),
            std::mem::size_of::<libc::linger>() as libc::socklen_t,
        )
    };
    assert_eq!(r, 0, "setsockopt SO_LINGER");
}

#[test]
fn sixty_four_clients_for_ten_seconds_stay_bounded() {
    let secs: f64 = std::env::var("BLOXNET_LOAD_SECS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(10.0);
    let run = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/run");
    let server = Server::bind(&run, "127.0.0.1:0").unwrap();
    let handle = server.spawn();
    let addr = handle.addr;
    assert!(addr.ip().is_loopback());
    let (threads_before, rss_before) = (proc_status("Threads"), proc_status("VmRSS"));

    // The most threads and memory seen, sampled while the clients run.
    let done = Arc::new(AtomicBool::new(false));
    let peaks = Arc::new((AtomicU64::new(0), AtomicU64::new(0)));
    let monitor = {
        let (done, peaks) = (done.clone(), peaks.clone());
        std::thread::spawn(move || {
            while !done.load(Ordering::SeqCst) {
                peaks.0.fetch_max(proc_status("Threads"), Ordering::SeqCst);
                peaks.1.fetch_max(proc_status("VmRSS"), Ordering::SeqCst);
                std::thread::sleep(Duration::from_millis(20));
            }
        })
    };

    let until = Instant::now() + Duration::from_secs_f64(secs);
    // Per status: how many; and the problems (at most a few kept).
    let tally = Arc::new(Mutex::new(std::collections::BTreeMap::<u16, u64>::new()));
    let problems = Arc::new(Mutex::new(Vec::<String>::new()));
    let clients: Vec<_> = (0..CLIENTS)
        .map(|c| {
            let (tally, problems) = (tally.clone(), problems.clone());
            std::thread::spawn(move || {
                let mut k = c;
                while Instant::now() < until {
                    let (target, want) = TARGETS[k % TARGETS.len()];
                    k += 1;
                    let problem = match get(addr, target) {
                        Ok(st) if st == want || st == 503 => {
                            *tally.lock().unwrap().entry(st).or_insert(0) += 1;
                            continue;
                        }
                        Ok(st) => format!("{target}: {st}, wanted {want} or 503"),
                        Err(e) => format!("{target}: {e}"),
                    };
                    let mut p = problems.lock().unwrap();
                    if p.len() < 20 {
                        p.push(problem);
                    }
                }
            })
        })
        .collect();
    for c in clients {
        c.join().unwrap();
    }
    done.store(true, Ordering::SeqCst);
    monitor.join().unwrap();

    let tally = tally.lock().unwrap().clone();
    let total: u64 = tally.values().sum();
    let busy = tally.get(&503).copied().unwrap_or(0);
    let (threads, rss) = (
        peaks.0.load(Ordering::SeqCst),
        peaks.1.load(Ordering::SeqCst),
    );
    let stats = &handle.stats;
    eprintln!(
        "{secs} s, {CLIENTS} clients: {total} answers {tally:?} ({:.0}/s); peak {} connections \
         served at once, {} refused (503), {} closed unanswered; threads {threads_before} -> \
         peak {threads}; VmRSS {} -> peak {} MiB",
        total as f64 / secs,
        stats.peak_active.load(Ordering::SeqCst),
        stats.refused.load(Ordering::SeqCst),
        stats.dropped.load(Ordering::SeqCst),
        rss_before / 1024,
        rss / 1024,
    );
    let problems = problems.lock().unwrap();
    assert!(problems.is_empty(), "bad answers: {problems:#?}");
    assert!(total >= CLIENTS as u64, "too few answers: {total}");
    assert!(
        busy * 2 <= total,
        "most requests must be served: {busy} of {total} were 503"
    );
    assert!(stats.peak_active.load(Ordering::SeqCst) <= MAX_CONNECTIONS);
    // Before: the harness, this test, the accept loop. Then the clients, the
    // server's capped threads and the monitor.
    let bound = threads_before + (CLIENTS + MAX_CONNECTIONS + MAX_REFUSING) as u64 + 1;
    assert!(threads <= bound, "{threads} threads (bound {bound})");
    // The fixture's files are small; every connection's buffers are freed.
    assert!(
        rss < rss_before + 256 * 1024,
        "VmRSS grew from {rss_before} kB to {rss} kB"
    );

    // Still answering, and the connection threads are gone.
    assert_eq!(get(addr, "/api/run"), Ok(200));
    let t = Instant::now();
    while stats.active.load(Ordering::SeqCst) > 0 || stats.refusing.load(Ordering::SeqCst) > 0 {
        assert!(t.elapsed() < Duration::from_secs(5), "connections linger");
        std::thread::sleep(Duration::from_millis(10));
    }
}
