//! The viewer server over real sockets on 127.0.0.1, on the committed fixture run
//! folder (fixtures/run: 10 candidates and redesign outputs): the page and its
//! script, the JSON API with resting poses, run files, and the safety rules (only
//! files inside the run folder; `..`, encoded and double-encoded `..`, backslashes,
//! absolute paths, NUL, overlong paths and symlinks out are refused; a folder that
//! is not a run is refused with a clear message), and clients that send nothing or
//! trickle their request cannot hold the server.

use blox_core::Design;
use blox_view::gltf::parse_glb;
use blox_view::{Server, ServerHandle, ViewError};
use serde_json::Value;
use std::io::{Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};

fn run_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/run")
}

fn start(dir: &Path) -> ServerHandle {
    Server::bind(dir, "127.0.0.1:0").unwrap().spawn()
}

/// One raw request (the target is sent exactly as given, unlike an HTTP client
/// that would normalise `..`): (status, headers, body).
fn raw(h: &ServerHandle, method: &str, target: &str) -> (u16, String, Vec<u8>) {
    let mut s = TcpStream::connect(h.addr).unwrap();
    write!(s, "{method} {target} HTTP/1.1\r\nHost: x\r\n\r\n").unwrap();
    let mut buf = Vec::new();
    s.read_to_end(&mut buf).unwrap();
    let end = buf.windows(4).position(|w| w == b"\r\n\r\n").unwrap();
    let head = String::from_utf8(buf[..end].to_vec()).unwrap();
    let status = head[9..12].parse().unwrap();
    (status, head, buf[end + 4..].to_vec())
}

fn get_json(h: &ServerHandle, target: &str) -> Value {
    let (st, head, body) = raw(h, "GET", target);
    assert_eq!(st, 200, "{target}: {}", String::from_utf8_lossy(&body));
    assert!(head.contains("Content-Type: application/json"));
    serde_json::from_slice(&body).unwrap()
}

#[test]
fn serves_the_page_the_api_and_the_run_files() {
    let h = start(&run_dir());
    let (st, head, body) = raw(&h, "GET", "/");
    assert_eq!(st, 200);
    assert!(head.contains("text/html"));
    let html = String::from_utf8(body).unwrap();
    assert!(html.contains("/viewer.js") && html.contains("data-blocks-shown"));
    // Every script and style the page names is served by us (no CDN).
    for asset in ["/viewer.js", "/viewer.css", "/THIRD_PARTY_LICENSES.txt"] {
        let (st, _, body) = raw(&h, "GET", asset);
        assert_eq!(st, 200, "{asset}");
        assert!(!body.is_empty());
    }
    assert!(
        !html.contains("http://") && !html.contains("https://"),
        "no external URL in the page"
    );

    let run = get_json(&h, "/api/run");
    let cands = run["candidates"].as_array().unwrap();
    assert_eq!(cands.len(), 10);
    let stable = cands.iter().filter(|c| c["stable"] == true).count();
    assert_eq!(
        stable as u64,
        run["run"]["totals"]["stable_candidates"].as_u64().unwrap()
    );
    assert!(cands.iter().all(|c| c["rating"].is_u64()));
    assert_eq!(cands.iter().filter(|c| c["chosen"] == true).count(), 1);
    // The chosen design's poses are the drop's.
    let mut best = Design::from_file(&run_dir().join("best/design.json")).unwrap();
    let landings = blox_sim::drop_design(&mut best);
    let blocks = run["best"]["design"]["blocks"].as_array().unwrap();
    assert_eq!(blocks.len(), best.blocks.len());
    for ((b, v), l) in best.blocks.iter().zip(blocks).zip(&landings) {
        assert_eq!(v["position"]["z"].as_f64().unwrap(), b.z());
        let sup: Vec<usize> = v["supports"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s.as_u64().unwrap() as usize)
            .collect();
        assert_eq!(sup, l.supports);
    }
    // Redesign outputs and robustness numbers.
    let r = &run["redesign"];
    assert!(r["robustness"]["after"]["completion_pct"].is_f64());
    assert!(r["design"]["blocks"].is_array());

    // A thumbnail the summary points at is a PNG.
    let iso = cands[3]["iso"].as_str().unwrap();
    let (st, head, png) = raw(&h, "GET", iso);
    assert_eq!(st, 200);
    assert!(head.contains("image/png"));
    assert_eq!(&png[1..4], b"PNG");

    // One candidate's design, and its GLB.
    let d = get_json(&h, "/api/design?candidate=7");
    let want = Design::from_file(&run_dir().join("candidates/7/design.json")).unwrap();
    assert_eq!(d["blocks"].as_array().unwrap().len(), want.blocks.len());
    let (st, head, glb) = raw(&h, "GET", "/api/design.glb?candidate=7");
    assert_eq!(st, 200);
    assert!(head.contains("model/gltf-binary"));
    let (doc, _) = parse_glb(&glb).unwrap();
    assert_eq!(doc["nodes"].as_array().unwrap().len(), want.blocks.len());
    assert_eq!(raw(&h, "GET", "/api/design?candidate=99").0, 404);
    assert_eq!(raw(&h, "GET", "/api/design?candidate=x").0, 404);

    // HEAD has the headers only; other methods are refused.
    let (st, head, body) = raw(&h, "HEAD", "/api/run");
    assert_eq!(st, 200);
    assert!(head.contains("Content-Length: ") && body.is_empty());
    let (st, head, _) = raw(&h, "POST", "/api/run");
    assert_eq!(st, 405);
    assert!(head.contains("Allow: GET, HEAD"));
    assert_eq!(raw(&h, "GET", "/nope").0, 404);
    assert_eq!(raw(&h, "GET", "/files/candidates/0/nope.png").0, 404);
}

/// Sends `request` as raw bytes; the status of the answer.
fn raw_bytes(h: &ServerHandle, request: &[u8]) -> (u16, Vec<u8>) {
    let mut s = TcpStream::connect(h.addr).unwrap();
    s.write_all(request).unwrap();
    let mut buf = Vec::new();
    let _ = s.read_to_end(&mut buf);
    let status = std::str::from_utf8(&buf[9..12]).unwrap().parse().unwrap();
    (status, buf)
}

#[test]
fn nothing_outside_the_run_folder_is_served() {
    // A run folder of our own with symlinks that lead out of it, and one that stays.
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("view-traversal-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("run/candidates")).unwrap();
    std::fs::copy(run_dir().join("report.json"), dir.join("run/report.json")).unwrap();
    std::fs::write(dir.join("secret.txt"), "secret").unwrap();
    #[cfg(unix)]
    {
        use std::os::unix::fs::symlink;
        symlink(dir.join("secret.txt"), dir.join("run/link.txt")).unwrap();
        symlink(&dir, dir.join("run/linkdir")).unwrap();
        symlink("/etc", dir.join("run/etc")).unwrap();
        symlink(dir.join("run/report.json"), dir.join("run/inside.json")).unwrap();
    }
    let h = start(&dir.join("run"));
    assert_eq!(raw(&h, "GET", "/files/report.json").0, 200);
    #[cfg(unix)]
    assert_eq!(
        raw(&h, "GET", "/files/inside.json").0,
        200,
        "a link that stays inside"
    );
    let leaked = |body: &[u8]| {
        let b = String::from_utf8_lossy(body);
        b.contains("secret") && !b.contains("forbidden") || b.contains("root:")
    };
    let long = format!("/files/{}report.json", "a/".repeat(4000));
    let longer = format!("/files/{}", "a".repeat(20_000));
    let mut targets = vec![
        "/files/../secret.txt",
        "/files/candidates/../../secret.txt",
        "/files/%2e%2e/secret.txt",
        "/files/%2E%2E%2Fsecret.txt",
        "/files/..%2fsecret.txt",
        "/files/%2e%2e%2f%2e%2e%2fetc%2fpasswd",
        // Decoded once only: these name files called "%2e%2e" and so on.
        "/files/%252e%252e/secret.txt",
        "/files/%252e%252e%252fsecret.txt",
        "/files/..%5Csecret.txt",
        "/files/..\\secret.txt",
        "/files/%5c..%5csecret.txt",
        "/files//etc/passwd",
        "/files/%2Fetc%2Fpasswd",
        "/files/C:%5Cwindows%5Cwin.ini",
        "/etc/passwd",
        "//etc/passwd",
        "/files/./report.json",
        "/files/report.json%00.png",
        "/files/%00",
        "http://x/files/../secret.txt",
        "/files/linkdir/secret.txt",
        "/files/etc/passwd",
        "/files/link.txt",
        "/files/",
        &long,
        &longer,
    ];
    if !cfg!(unix) {
        targets.retain(|t| !t.contains("link") && !t.starts_with("/files/etc"));
    }
    for target in targets {
        let (st, body) = raw_bytes(
            &h,
            format!("GET {target} HTTP/1.1\r\nHost: x\r\n\r\n").as_bytes(),
        );
        let shown = &target[..target.len().min(60)];
        assert!(matches!(st, 400 | 403 | 404), "{shown} -> {st}");
        assert!(!leaked(&body), "{shown} leaked");
    }
    // What must be refused as outside (403), not merely missing.
    for target in [
        "/files/../secret.txt",
        "/files/%2e%2e/secret.txt",
        "/files/%2E%2E%2Fsecret.txt",
        "/files//etc/passwd",
        "/files/..%5Csecret.txt",
        "/files/report.json%00.png",
        #[cfg(unix)]
        "/files/link.txt",
        #[cfg(unix)]
        "/files/linkdir/secret.txt",
        #[cfg(unix)]
        "/files/etc/passwd",
    ] {
        assert_eq!(raw(&h, "GET", target).0, 403, "{target}");
    }
    // A raw NUL byte in the request line.
    let (st, body) = raw_bytes(
        &h,
        b"GET /files/report.json\0../../secret.txt HTTP/1.1\r\n\r\n",
    );
    assert!(
        matches!(st, 400 | 403 | 404) && !leaked(&body),
        "raw NUL -> {st}"
    );
    assert_eq!(raw(&h, "GET", "/files/%zz").0, 400);
}

#[test]
fn slow_and_silent_clients_do_not_hold_the_server() {
    let timeout = std::time::Duration::from_millis(400);
    let h = Server::bind(&run_dir(), "127.0.0.1:0")
        .unwrap()
        .read_timeout(timeout)
        .spawn();
    // More silent connections than the server has threads for.
    let n = blox_view::server::MAX_CONNECTIONS + blox_view::server::MAX_REFUSING + 4;
    let t = std::time::Instant::now();
    let silent: Vec<TcpStream> = (0..n)
        .map(|_| TcpStream::connect(h.addr).unwrap())
        .collect();
    for mut s in silent {
        let mut buf = Vec::new();
        s.set_read_timeout(Some(std::time::Duration::from_secs(10)))
            .unwrap();
        let _ = s.read_to_end(&mut buf);
        // Answered 400 (timed out), 503 (over the limit) or closed (over both).
        assert!(
            buf.is_empty() || buf.starts_with(b"HTTP/1.1 400") || buf.starts_with(b"HTTP/1.1 503"),
            "{}",
            String::from_utf8_lossy(&buf)
        );
    }
    // Everyone let go within the timeouts (the refusals wait 1 s at most).
    assert!(
        t.elapsed() < std::time::Duration::from_secs(5),
        "{:?}",
        t.elapsed()
    );
    // Then one that trickles a byte at a time: the deadline is for the whole head,
    // not for each read, so it is cut off (400) long before it is done.
    let t = std::time::Instant::now();
    let mut slow = TcpStream::connect(h.addr).unwrap();
    let mut answer = slow.try_clone().unwrap();
    let trickler = std::thread::spawn(move || {
        for b in b"GET /api/run HTTP/1.1\r\nHost: x\r\n" {
            if slow.write_all(&[*b]).is_err() {
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(100));
        }
    });
    // Read while it writes: its next byte after the answer may reset the socket.
    let mut cut = Vec::new();
    let _ = answer.read_to_end(&mut cut);
    trickler.join().unwrap();
    assert!(
        cut.starts_with(b"HTTP/1.1 400"),
        "the trickling client: {}",
        String::from_utf8_lossy(&cut)
    );
    assert!(
        t.elapsed() < std::time::Duration::from_secs(5),
        "{:?}",
        t.elapsed()
    );
    assert_eq!(raw(&h, "GET", "/api/run").0, 200);
}

#[test]
fn a_folder_that_is_not_a_run_is_refused_clearly() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("view-notrun-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let msg = |e: ViewError| {
        assert!(matches!(e, ViewError::NotARun { .. }), "{e}");
        e.to_string()
    };
    let m = msg(Server::bind(&dir, "127.0.0.1:0").err().unwrap());
    assert!(
        m.contains("is not a run folder")
            && m.contains("report.json")
            && m.contains("bloxnet design"),
        "{m}"
    );
    std::fs::write(dir.join("report.json"), "{\"status\": 1}").unwrap();
    let m = msg(Server::bind(&dir, "127.0.0.1:0").err().unwrap());
    assert!(m.contains("candidates"), "{m}");
    let m = msg(Server::bind(&dir.join("missing"), "127.0.0.1:0")
        .err()
        .unwrap());
    assert!(m.contains("no such folder"), "{m}");
}
