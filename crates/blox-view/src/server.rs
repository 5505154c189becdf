//! The viewer's HTTP server: std::net, a thread per connection served, HTTP/1.1 GET and
//! HEAD with `Connection: close`. That is all a local page needs, and it keeps the
//! CLI free of an async runtime for this command.
//!
//! Endpoints (docs/viewer.md):
//! - `/` (and `/index.html`, `/viewer.js`, `/viewer.css`, `/THIRD_PARTY_LICENSES.txt`):
//!   the page, embedded in the binary ([`crate::assets`]);
//! - `/api/run`: the run summary ([`RunFolderView::summary`]);
//! - `/api/design?candidate=K` | `?which=best` | `?which=redesigned`: one design's
//!   blocks with resting poses;
//! - `/api/design.glb?...`: the same design as GLB ([`crate::gltf`]);
//! - `/files/PATH`: a file of the run folder; nothing outside it is ever served.
//!
//! Safety: the CLI binds 127.0.0.1 unless told otherwise; every `/files/` path is
//! checked by [`RunFolderView::resolve`] (no `..`, no absolute paths, no symlinks out).
//!
//! Under load the server stays bounded: at most [`MAX_CONNECTIONS`] connections are
//! served at once (by as many threads, started as needed and then kept); up to
//! [`MAX_REFUSING`] more are read and answered `503` by threads of their own (so
//! the client gets an answer, not a reset);
//! beyond that a connection is closed at once. A client has [`Server::read_timeout`]
//! (10 s by default) to send its whole request head, however slowly it trickles in,
//! so idle or slow connections cannot hold the threads.

use crate::assets::asset;
use crate::error::ViewError;
use crate::gltf::{GltfOptions, to_glb};
use crate::run::{RunFolderView, Which};
use std::io::{Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Connections served at once; more get 503 rather than piling up threads.
pub const MAX_CONNECTIONS: usize = 64;
/// Connections over [`MAX_CONNECTIONS`] answered 503 at once; more are closed.
pub const MAX_REFUSING: usize = 8;
/// Largest request head read (bytes); a GET needs far less.
const MAX_HEAD: usize = 16 * 1024;
/// Time a refused client has to send its request before the 503.
const REFUSE_READ: Duration = Duration::from_secs(1);

/// A response before it goes on the wire.
#[derive(Clone, Debug, PartialEq)]
pub struct Response {
    pub status: u16,
    pub content_type: String,
    pub body: Vec<u8>,
    /// API answers and the page change with the run: never cached.
    pub no_store: bool,
    pub allow: Option<&'static str>,
}

impl Response {
    fn new(status: u16, content_type: &str, body: impl Into<Vec<u8>>) -> Response {
        Response {
            status,
            content_type: content_type.to_owned(),
            body: body.into(),
            no_store: true,
            allow: None,
        }
    }
    fn text(status: u16, msg: &str) -> Response {
        Response::new(status, "text/plain; charset=utf-8", format!("{msg}\n"))
    }
    fn json(v: &serde_json::Value) -> Response {
        Response::new(
            200,
            "application/json",
            serde_json::to_vec(v).expect("JSON serialises"),
        )
    }
}

fn reason(status: u16) -> &'static str {
    match status {
        200 => "OK",
        204 => "No Content",
        400 => "Bad Request",
        403 => "Forbidden",
        404 => "Not Found",
        405 => "Method Not Allowed",
        500 => "Internal Server Error",
        503 => "Service Unavailable",
        _ => "",
    }
}

/// Content type of a run file, by extension.
fn content_type(path: &std::path::Path) -> &'static str {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("png") => "image/png",
        Some("json") => "application/json",
        Some("md") => "text/markdown; charset=utf-8",
        Some("txt") => "text/plain; charset=utf-8",
        Some("html") => "text/html; charset=utf-8",
        Some("glb") => "model/gltf-binary",
        Some("gltf") => "model/gltf+json",
        _ => "application/octet-stream",
    }
}

/// `%XX` decoding of a URL path; `None` for a broken escape or non-UTF-8 result.
fn percent_decode(s: &str) -> Option<String> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = std::str::from_utf8(b.get(i + 1..i + 3)?).ok()?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8(out).ok()
}

/// Answers one request (no I/O besides reading the run folder): the whole routing,
/// so tests can call it without sockets.
pub fn handle(run: &RunFolderView, method: &str, target: &str) -> Response {
    if method != "GET" && method != "HEAD" {
        let mut r = Response::text(405, "only GET and HEAD");
        r.allow = Some("GET, HEAD");
        return r;
    }
    let (raw_path, query) = target.split_once('?').unwrap_or((target, ""));
    let Some(path) = percent_decode(raw_path) else {
        return Response::text(400, "bad percent-encoding in the path");
    };
    if !path.starts_with('/') {
        return Response::text(400, "the request target must be a path");
    }
    let which = || Which::from_query(query);
    match path.as_str() {
        "/api/run" => Response::json(&run.summary()),
        "/api/design" => match which().and_then(|w| run.design_json(&w)) {
            Some(v) => Response::json(&v),
            None => Response::text(404, "no such design in this run"),
        },
        "/api/design.glb" => match which().and_then(|w| run.design(&w)) {
            Some((d, _)) => match to_glb(&d, &GltfOptions::default()) {
                Ok(bytes) => Response::new(200, "model/gltf-binary", bytes),
                Err(e) => Response::text(500, &format!("cannot export: {e}")),
            },
            None => Response::text(404, "no such design in this run"),
        },
        "/favicon.ico" => Response::new(204, "text/plain", Vec::new()),
        p if p.starts_with("/files/") => match run.resolve(&p["/files/".len()..]) {
            Ok(file) => match std::fs::read(&file) {
                Ok(bytes) => Response::new(200, content_type(&file), bytes),
                Err(_) => Response::text(404, "cannot read that file"),
            },
            Err(ViewError::OutsideRun(_)) => Response::text(
                403,
                "forbidden: only files inside the run folder are served",
            ),
            Err(_) => Response::text(404, "no such file in the run folder"),
        },
        p => match asset(&p[1..]) {
            Some(a) => {
                let mut r = Response::new(200, a.content_type, a.bytes);
                r.no_store = a.path == "index.html";
                r
            }
            None => Response::text(404, "not found"),
        },
    }
}

/// Writes `r` (headers only for HEAD) and closes.
fn write_response(stream: &mut TcpStream, r: &Response, head_only: bool) -> std::io::Result<()> {
    let mut h = format!(
        "HTTP/1.1 {} {}\r\nContent-Type: {}\r\nContent-Length: {}\r\nConnection: close\r\nX-Content-Type-Options: nosniff\r\n",
        r.status,
        reason(r.status),
        r.content_type,
        r.body.len()
    );
    if r.no_store {
        h.push_str("Cache-Control: no-store\r\n");
    }
    if let Some(a) = r.allow {
        h.push_str(&format!("Allow: {a}\r\n"));
    }
    h.push_str("\r\n");
    stream.write_all(h.as_bytes())?;
    if !head_only {
        stream.write_all(&r.body)?;
    }
    stream.flush()
}

/// Reads the request head; `None` if the client sent nothing usable before
/// `deadline` (which bounds the whole head, not each read).
fn read_head(stream: &mut TcpStream, deadline: Instant) -> Option<(String, String)> {
    let mut buf = Vec::with_capacity(1024);
    let mut chunk = [0u8; 2048];
    loop {
        let left = deadline.checked_duration_since(Instant::now())?;
        if left.is_zero() {
            return None;
        }
        stream.set_read_timeout(Some(left)).ok()?;
        let n = stream.read(&mut chunk).ok()?;
        if n == 0 {
            break;
        }
        buf.extend_from_slice(&chunk[..n]);
        if buf.windows(4).any(|w| w == b"\r\n\r\n") || buf.len() > MAX_HEAD {
            break;
        }
    }
    let text = String::from_utf8_lossy(&buf);
    let line = text.lines().next()?;
    let mut parts = line.split_whitespace();
    let method = parts.next()?.to_owned();
    let target = parts.next()?.to_owned();
    parts.next().filter(|v| v.starts_with("HTTP/"))?;
    Some((method, target))
}

fn serve_connection(run: &RunFolderView, mut stream: TcpStream, read_timeout: Duration) {
    let _ = stream.set_write_timeout(Some(Duration::from_secs(30)));
    let _ = stream.set_nodelay(true);
    let resp = match read_head(&mut stream, Instant::now() + read_timeout) {
        Some((method, target)) => {
            let r = handle(run, &method, &target);
            let _ = write_response(&mut stream, &r, method == "HEAD");
            return;
        }
        None => Response::text(400, "bad request"),
    };
    let _ = write_response(&mut stream, &resp, false);
}

/// Answers 503 after reading the request, so the client sees the answer: closing
/// a socket with its request unread would reset the connection instead.
fn refuse_connection(mut stream: TcpStream) {
    let _ = stream.set_write_timeout(Some(REFUSE_READ));
    let _ = read_head(&mut stream, Instant::now() + REFUSE_READ);
    let _ = write_response(&mut stream, &Response::text(503, "busy"), false);
}

/// What the server is doing, for tests and benches (all counts since it started,
/// except `active` and `refusing`).
#[derive(Debug, Default)]
pub struct ServerStats {
    /// Connections being served now, and the most ever at once.
    pub active: AtomicUsize,
    pub peak_active: AtomicUsize,
    /// Connections being answered 503 now, and how many were.
    pub refusing: AtomicUsize,
    pub refused: AtomicUsize,
    /// Connections closed unanswered (over both limits).
    pub dropped: AtomicUsize,
}

/// At most `max` threads doing `work` on connections, started as needed and then
/// kept, so the thread count has a hard bound (threads that were spawned per
/// connection would still be exiting while their replacements start).
struct Pool {
    /// Threads waiting for a connection.
    idle: Arc<AtomicUsize>,
    started: AtomicUsize,
    max: usize,
    tx: SyncSender<TcpStream>,
    rx: Arc<Mutex<Receiver<TcpStream>>>,
    work: Arc<dyn Fn(TcpStream) + Send + Sync>,
}

impl Pool {
    fn new(max: usize, work: Arc<dyn Fn(TcpStream) + Send + Sync>) -> Pool {
        // Room for a connection per thread: a hand-over never blocks.
        let (tx, rx) = sync_channel(max);
        Pool {
            idle: Arc::default(),
            started: AtomicUsize::new(0),
            max,
            tx,
            rx: Arc::new(Mutex::new(rx)),
            work,
        }
    }

    /// Hands `stream` to an idle thread, or to a new one while there are fewer than
    /// `max`; gives it back if every thread is busy.
    fn give(&self, stream: TcpStream) -> Result<(), TcpStream> {
        let take = |n: usize| n.checked_sub(1);
        if self
            .idle
            .fetch_update(Ordering::SeqCst, Ordering::SeqCst, take)
            .is_ok()
        {
            // An idle thread was counted out for it; it takes it from the channel.
            return self.tx.send(stream).map_err(|e| e.0);
        }
        let below_max = |n: usize| (n < self.max).then_some(n + 1);
        if self
            .started
            .fetch_update(Ordering::SeqCst, Ordering::SeqCst, below_max)
            .is_err()
        {
            return Err(stream);
        }
        let (idle, rx, work) = (self.idle.clone(), self.rx.clone(), self.work.clone());
        std::thread::spawn(move || {
            work(stream);
            loop {
                idle.fetch_add(1, Ordering::SeqCst);
                let next = rx.lock().unwrap_or_else(|e| e.into_inner()).recv();
                match next {
                    Ok(s) => work(s),
                    // The server stopped (the pool, and its sender, dropped).
                    Err(_) => break,
                }
            }
        });
        Ok(())
    }
}

/// Counts `count` up for the life of the guard.
struct Busy<'a>(&'a AtomicUsize);

impl<'a> Busy<'a> {
    fn new(count: &'a AtomicUsize) -> Busy<'a> {
        count.fetch_add(1, Ordering::SeqCst);
        Busy(count)
    }
}

impl Drop for Busy<'_> {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::SeqCst);
    }
}

/// A bound viewer server for one run folder.
pub struct Server {
    listener: TcpListener,
    run: Arc<RunFolderView>,
    stop: Arc<AtomicBool>,
    stats: Arc<ServerStats>,
    read_timeout: Duration,
}

impl Server {
    /// Opens the run folder (a clear error if it is not one) and binds `addr`.
    pub fn bind(run_dir: &std::path::Path, addr: &str) -> Result<Server, ViewError> {
        let run = RunFolderView::open(run_dir)?;
        let listener =
            TcpListener::bind(addr).map_err(|e| ViewError::io("cannot listen on", addr, e))?;
        Ok(Server {
            listener,
            run: Arc::new(run),
            stop: Arc::new(AtomicBool::new(false)),
            stats: Arc::default(),
            read_timeout: Duration::from_secs(10),
        })
    }

    /// How long a client may take to send its request head (default 10 s).
    pub fn read_timeout(mut self, t: Duration) -> Server {
        self.read_timeout = t;
        self
    }

    pub fn stats(&self) -> Arc<ServerStats> {
        self.stats.clone()
    }

    pub fn local_addr(&self) -> SocketAddr {
        self.listener
            .local_addr()
            .expect("a bound listener has an address")
    }

    /// `http://ADDR/`.
    pub fn url(&self) -> String {
        format!("http://{}/", self.local_addr())
    }

    pub fn run_folder(&self) -> &RunFolderView {
        &self.run
    }

    /// Serves until stopped (by [`ServerHandle::stop`]); forever from the CLI.
    pub fn serve(self) {
        let (run, timeout, stats) = (self.run.clone(), self.read_timeout, self.stats.clone());
        let serving = Pool::new(
            MAX_CONNECTIONS,
            Arc::new(move |stream| {
                let _busy = Busy::new(&stats.active);
                stats
                    .peak_active
                    .fetch_max(stats.active.load(Ordering::SeqCst), Ordering::SeqCst);
                serve_connection(&run, stream, timeout);
            }),
        );
        let stats = self.stats.clone();
        let refusing = Pool::new(
            MAX_REFUSING,
            Arc::new(move |stream| {
                let _busy = Busy::new(&stats.refusing);
                stats.refused.fetch_add(1, Ordering::SeqCst);
                refuse_connection(stream);
            }),
        );
        for stream in self.listener.incoming() {
            if self.stop.load(Ordering::SeqCst) {
                break;
            }
            let Ok(stream) = stream else { continue };
            if let Err(stream) = serving.give(stream).or_else(|s| refusing.give(s)) {
                self.stats.dropped.fetch_add(1, Ordering::SeqCst);
                drop(stream);
            }
        }
    }

    /// Serves on a background thread (tests, benches).
    pub fn spawn(self) -> ServerHandle {
        let addr = self.local_addr();
        let (stop, stats) = (self.stop.clone(), self.stats.clone());
        let thread = std::thread::spawn(move || self.serve());
        ServerHandle {
            addr,
            stop,
            stats,
            thread: Some(thread),
        }
    }
}

/// A server running on a background thread; stopped when dropped.
pub struct ServerHandle {
    pub addr: SocketAddr,
    pub stats: Arc<ServerStats>,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl ServerHandle {
    pub fn url(&self) -> String {
        format!("http://{}/", self.addr)
    }

    /// Stops accepting connections and waits for the accept loop to end.
    pub fn stop(&mut self) {
        if let Some(t) = self.thread.take() {
            self.stop.store(true, Ordering::SeqCst);
            // Wake the blocking accept so it sees the flag.
            let _ = TcpStream::connect_timeout(&self.addr, Duration::from_secs(1));
            let _ = t.join();
        }
    }
}

impl Drop for ServerHandle {
    fn drop(&mut self) {
        self.stop();
    }
}
