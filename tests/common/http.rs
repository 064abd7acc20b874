//! `hgb train --serve` run in the background, and a minimal HTTP/1.1 client to talk to it:
//! whole responses for ordinary requests, the event stream's updates one by one.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::process::{Child, ChildStdout, Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use serde_json::Value;

/// A run with a live view; killed when dropped, unless waited for.
pub struct Served {
    child: Option<Child>,
    /// Kept open: the run prints its result line to it at the end.
    stdout: BufReader<ChildStdout>,
    /// `host:port`.
    pub addr: String,
    pub token: String,
    /// The URL the run printed, token included.
    pub url: String,
    /// What the run wrote to stderr so far (also passed on to the test's own).
    stderr: Arc<Mutex<String>>,
}

impl Served {
    /// Starts `hgb ARGS` (`train ... --serve` or `serve`) and reads the URL it prints first,
    /// as `WHAT: URL`.
    pub fn start(args: &[&str]) -> Served {
        let mut child = Command::new(env!("CARGO_BIN_EXE_hgb"))
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("run hgb");
        let stderr = Arc::new(Mutex::new(String::new()));
        let mut from = BufReader::new(child.stderr.take().unwrap());
        let into = stderr.clone();
        std::thread::spawn(move || {
            let mut line = String::new();
            while from.read_line(&mut line).is_ok_and(|n| n > 0) {
                eprint!("{line}");
                into.lock().unwrap().push_str(&line);
                line.clear();
            }
        });
        let mut stdout = BufReader::new(child.stdout.take().unwrap());
        let mut line = String::new();
        stdout.read_line(&mut line).expect("read the URL line");
        let url = line
            .split_once(": http://")
            .map(|(_, rest)| format!("http://{}", rest.trim()))
            .unwrap_or_else(|| panic!("hgb {args:?} printed {line:?}, not its page's URL"));
        let rest = url.strip_prefix("http://").unwrap();
        let (addr, query) = rest.split_once("/?token=").unwrap();
        Served {
            child: Some(child),
            stdout,
            addr: addr.to_string(),
            token: query.to_string(),
            url,
            stderr,
        }
    }

    /// `path` with the token added to its query.
    pub fn with_token(&self, path: &str) -> String {
        let sep = if path.contains('?') { '&' } else { '?' };
        format!("{path}{sep}token={}", self.token)
    }

    /// `GET path` (as given: add the token with [`Served::with_token`]).
    pub fn get(&self, path: &str) -> (u16, String) {
        request(&self.addr, "GET", path, b"")
    }

    /// `GET path` with the answer's headers (names in lower case).
    pub fn get_with_headers(
        &self,
        path: &str,
    ) -> (u16, std::collections::HashMap<String, String>, String) {
        request_with_headers(&self.addr, "GET", path, b"")
    }

    /// `POST path` with `body`.
    pub fn post(&self, path: &str, body: &[u8]) -> (u16, String) {
        request(&self.addr, "POST", path, body)
    }

    /// The first update the event stream sends (the state now).
    pub fn update(&self) -> Value {
        self.events().next().expect("an update")
    }

    /// Waits for the run to end; its stdout's rest.
    pub fn wait(mut self) -> (ExitStatus, String) {
        let mut rest = String::new();
        self.stdout.read_to_string(&mut rest).unwrap();
        let status = self.child.take().unwrap().wait().unwrap();
        (status, rest)
    }

    /// What the run has written to stderr so far.
    pub fn stderr(&self) -> String {
        self.stderr.lock().unwrap().clone()
    }

    /// A new reader of the event stream.
    pub fn events(&self) -> EventStream {
        EventStream::open(&self.addr, &self.with_token("/events"))
    }

    /// Kills the run at once (SIGKILL).
    pub fn kill(mut self) {
        let mut child = self.child.take().unwrap();
        child.kill().unwrap();
        child.wait().unwrap();
    }
}

impl Drop for Served {
    fn drop(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

fn connect(addr: &str) -> TcpStream {
    let stream = TcpStream::connect(addr).expect("connect to the live view");
    stream
        .set_read_timeout(Some(Duration::from_secs(120)))
        .unwrap();
    stream
}

/// One request, `Connection: close`; the status and the body (not chunked: the server sends
/// short answers whole).
pub fn request(addr: &str, method: &str, path: &str, body: &[u8]) -> (u16, String) {
    let (status, _, body) = request_with_headers(addr, method, path, body);
    (status, body)
}

/// [`request`], with the answer's headers, names in lower case.
pub fn request_with_headers(
    addr: &str,
    method: &str,
    path: &str,
    body: &[u8],
) -> (u16, std::collections::HashMap<String, String>, String) {
    let mut stream = connect(addr);
    let head = format!(
        "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nContent-Type: application/json\r\n\
         Content-Length: {}\r\nConnection: close\r\n\r\n",
        body.len()
    );
    stream.write_all(head.as_bytes()).unwrap();
    // a server may answer (413) before reading a body it refuses, and close
    let _ = stream.write_all(body);
    let mut answer = Vec::new();
    let _ = stream.read_to_end(&mut answer);
    let text = String::from_utf8_lossy(&answer).into_owned();
    let status = text
        .split(' ')
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("not an HTTP response: {text:?}"));
    let (head, body) = text.split_once("\r\n\r\n").unwrap_or((&text, ""));
    let headers = head
        .lines()
        .skip(1)
        .filter_map(|l| l.split_once(':'))
        .map(|(k, v)| (k.trim().to_ascii_lowercase(), v.trim().to_string()))
        .collect();
    (status, headers, body.to_string())
}

/// An event stream being read: `GET path` answered 200, its updates read as they come.
pub struct EventStream {
    reader: BufReader<TcpStream>,
    /// Bytes of events read but not yet taken (chunked transfer decoded).
    pending: Vec<u8>,
}

impl EventStream {
    /// Opens `path` (with its token) and reads the answer's head, which must be 200.
    pub fn open(addr: &str, path: &str) -> EventStream {
        let mut stream = connect(addr);
        let head =
            format!("GET {path} HTTP/1.1\r\nHost: {addr}\r\nAccept: text/event-stream\r\n\r\n");
        stream.write_all(head.as_bytes()).unwrap();
        let mut reader = BufReader::new(stream);
        let mut line = String::new();
        reader.read_line(&mut line).unwrap();
        assert!(
            line.starts_with("HTTP/1.1 200"),
            "the event stream answered {line:?}"
        );
        loop {
            line.clear();
            reader.read_line(&mut line).unwrap();
            if line == "\r\n" {
                break;
            }
        }
        EventStream {
            reader,
            pending: Vec::new(),
        }
    }

    /// The next `update` event's JSON; `None` when the server ended the stream (its last
    /// chunk) or closed the connection.
    pub fn next(&mut self) -> Option<Value> {
        let mut line = String::new();
        loop {
            let text = String::from_utf8_lossy(&self.pending).into_owned();
            if let Some(end) = text.find("\n\n") {
                self.pending.drain(..end + 2);
                match text[..end].lines().find_map(|l| l.strip_prefix("data: ")) {
                    Some(data) => {
                        return Some(serde_json::from_str(data).expect("an update is JSON"));
                    }
                    None => continue,
                }
            }
            line.clear();
            if self.reader.read_line(&mut line).ok()? == 0 {
                return None;
            }
            let size = usize::from_str_radix(line.trim(), 16).expect("a chunk size");
            let mut chunk = vec![0; size + 2];
            self.reader.read_exact(&mut chunk).ok()?;
            if size == 0 {
                return None;
            }
            self.pending.extend_from_slice(&chunk[..size]);
        }
    }
}

/// The JSON a page of hgb's view carries (its `hgb-data` script).
pub fn page_data(html: &str) -> Value {
    let start = html.find(r#"id="hgb-data">"#).unwrap() + r#"id="hgb-data">"#.len();
    let end = start + html[start..].find("</script>").unwrap();
    serde_json::from_str(&html[start..end]).unwrap()
}
