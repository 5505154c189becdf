//! The viewer's HTTP server: std::net, one thread per connection, HTTP/1.1 GET and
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

use crate::assets::asset;
use crate::error::ViewError;
use crate::gltf::{GltfOptions, to_glb};
use crate::run::{RunFolderView, Which};
use std::io::{Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Duration;

/// Connections served at once; more get 503 at once rather than piling up threads.
const MAX_CONNECTIONS: usize = 64;
/// Largest request head read (bytes); a GET needs far less.
const MAX_HEAD: usize = 16 * 1024;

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

/// Reads the request head; `None` if the client sent nothing usable in time.
fn read_head(stream: &mut TcpStream) -> Option<(String, String)> {
    let mut buf = Vec::with_capacity(1024);
    let mut chunk = [0u8; 2048];
    loop {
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

fn serve_connection(run: &RunFolderView, mut stream: TcpStream) {
    let _ = stream.set_read_timeout(Some(Duration::from_secs(10)));
    let _ = stream.set_write_timeout(Some(Duration::from_secs(30)));
    let _ = stream.set_nodelay(true);
    let resp = match read_head(&mut stream) {
        Some((method, target)) => {
            let r = handle(run, &method, &target);
            let _ = write_response(&mut stream, &r, method == "HEAD");
            return;
        }
        None => Response::text(400, "bad request"),
    };
    let _ = write_response(&mut stream, &resp, false);
}

/// A bound viewer server for one run folder.
pub struct Server {
    listener: TcpListener,
    run: Arc<RunFolderView>,
    stop: Arc<AtomicBool>,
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
        })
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
        let active = Arc::new(AtomicUsize::new(0));
        for stream in self.listener.incoming() {
            if self.stop.load(Ordering::SeqCst) {
                break;
            }
            let Ok(mut stream) = stream else { continue };
            if active.load(Ordering::SeqCst) >= MAX_CONNECTIONS {
                let _ = write_response(&mut stream, &Response::text(503, "busy"), false);
                continue;
            }
            active.fetch_add(1, Ordering::SeqCst);
            let (run, active) = (self.run.clone(), active.clone());
            std::thread::spawn(move || {
                serve_connection(&run, stream);
                active.fetch_sub(1, Ordering::SeqCst);
            });
        }
    }

    /// Serves on a background thread (tests, benches).
    pub fn spawn(self) -> ServerHandle {
        let addr = self.local_addr();
        let stop = self.stop.clone();
        let thread = std::thread::spawn(move || self.serve());
        ServerHandle {
            addr,
            stop,
            thread: Some(thread),
        }
    }
}

/// A server running on a background thread; stopped when dropped.
pub struct ServerHandle {
    pub addr: SocketAddr,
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
