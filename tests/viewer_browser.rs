//! `hgb view` in a real headless Chromium, driven over the DevTools protocol: the page shows
//! the node and edge counts of the files, the slider moves between snapshots, a mouse click
//! selects an edge and the Delete button deletes it, and the Download button saves a graph
//! file with exactly that edge less, which `hgb eval --graph` accepts. The page makes no
//! network request.
//!
//! Chromium is required: this test fails (it does not skip) when it is missing. `.ci/run`
//! installs Debian's `chromium`; elsewhere `apt-get install chromium`, or point
//! `HGB_CHROMIUM` at a Chromium or Chrome binary.

use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use hgb_core::graph_file::GraphFile;
use serde_json::{Value, json};
use tungstenite::{Message, WebSocket};

/// How long any one wait on the browser may take before the test gives up (not a timing
/// assertion: a bound so that a broken browser fails the test instead of hanging it).
const PATIENCE: Duration = Duration::from_secs(120);

fn hgb(args: &[&str]) -> Output {
    let o = Command::new(env!("CARGO_BIN_EXE_hgb"))
        .args(args)
        .output()
        .expect("run hgb");
    assert!(
        o.status.success(),
        "hgb {args:?} failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

fn chromium() -> PathBuf {
    let path = std::env::var_os("HGB_CHROMIUM")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/usr/bin/chromium"));
    assert!(
        path.exists(),
        "Chromium is needed for the viewer test and was not found at {}: install it \
         (`apt-get install -y chromium`, as .ci/run does) or set HGB_CHROMIUM",
        path.display()
    );
    path
}

/// The browser process; killed when the test ends, however it ends.
struct Browser(Child);

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// A minimal DevTools-protocol client over the browser's websocket.
struct Cdp {
    ws: WebSocket<TcpStream>,
    next_id: u64,
    events: Vec<Value>,
}

impl Cdp {
    fn connect(port: u16, path: &str) -> Cdp {
        let stream = TcpStream::connect(("127.0.0.1", port)).expect("connect to DevTools");
        stream.set_read_timeout(Some(PATIENCE)).unwrap();
        let url = format!("ws://127.0.0.1:{port}{path}");
        let (ws, _) = tungstenite::client(url.as_str(), stream).expect("DevTools handshake");
        Cdp {
            ws,
            next_id: 1,
            events: Vec::new(),
        }
    }

    /// Sends a command (to a page's session, or to the browser) and returns its result;
    /// events that arrive meanwhile are kept.
    fn call(&mut self, session: Option<&str>, method: &str, params: Value) -> Value {
        let id = self.next_id;
        self.next_id += 1;
        let mut msg = json!({ "id": id, "method": method, "params": params });
        if let Some(s) = session {
            msg["sessionId"] = json!(s);
        }
        self.ws
            .send(Message::text(msg.to_string()))
            .expect("send to DevTools");
        loop {
            let text = match self.ws.read().expect("read from DevTools") {
                Message::Text(t) => t.as_str().to_owned(),
                _ => continue,
            };
            let v: Value = serde_json::from_str(&text).expect("DevTools sent JSON");
            if v["id"] == json!(id) {
                assert!(v.get("error").is_none(), "{method} failed: {}", v["error"]);
                return v["result"].clone();
            }
            if v.get("method").is_some() {
                self.events.push(v);
            }
        }
    }

    /// Evaluates a JavaScript expression in the page and returns its value.
    fn eval(&mut self, session: &str, expression: &str) -> Value {
        let r = self.call(
            Some(session),
            "Runtime.evaluate",
            json!({ "expression": expression, "returnByValue": true, "awaitPromise": true }),
        );
        assert!(
            r.get("exceptionDetails").is_none(),
            "{expression}: {}",
            r["exceptionDetails"]
        );
        r["result"]["value"].clone()
    }

    /// A real left click at page coordinates `(x, y)`.
    fn click(&mut self, session: &str, x: f64, y: f64) {
        for (kind, buttons) in [("mouseMoved", 0), ("mousePressed", 1), ("mouseReleased", 0)] {
            self.call(
                Some(session),
                "Input.dispatchMouseEvent",
                json!({ "type": kind, "x": x, "y": y, "button": if kind == "mouseMoved" { "none" } else { "left" },
                        "buttons": buttons, "clickCount": 1 }),
            );
        }
    }

    /// A real key press.
    fn key(&mut self, session: &str, key: &str, code: i64) {
        for kind in ["keyDown", "keyUp"] {
            self.call(
                Some(session),
                "Input.dispatchKeyEvent",
                json!({ "type": kind, "key": key, "code": key, "windowsVirtualKeyCode": code }),
            );
        }
    }

    /// Clicks the middle of the element with this id.
    fn click_id(&mut self, session: &str, id: &str) {
        let r = self.eval(
            session,
            &format!(
                "(() => {{ const r = document.getElementById({id:?}).getBoundingClientRect(); \
                 return [r.left + r.width / 2, r.top + r.height / 2]; }})()"
            ),
        );
        self.click(session, num(&r[0]), num(&r[1]));
    }

    fn text(&mut self, session: &str, id: &str) -> String {
        self.eval(
            session,
            &format!("document.getElementById({id:?}).textContent"),
        )
        .as_str()
        .unwrap_or_default()
        .to_string()
    }
}

fn num(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("{v} is not a number"))
}

/// Waits (at most `PATIENCE`) until `ready` holds.
fn wait_for(what: &str, mut ready: impl FnMut() -> bool) {
    let start = Instant::now();
    while !ready() {
        assert!(start.elapsed() < PATIENCE, "gave up waiting for {what}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn graph_file(path: &Path) -> GraphFile {
    GraphFile::from_json(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn the_viewer_deletes_a_clicked_edge_and_downloads_the_graph_without_it() {
    let chromium = chromium();
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    let run_s = run.to_str().unwrap();
    hgb(&[
        "train",
        "--agent",
        "hgb",
        "--env",
        "oneline-mid",
        "--collect-episodes",
        "150",
        "--episodes",
        "5",
        "--iterations",
        "5",
        "--seed",
        "2",
        "--snapshot-every",
        "2",
        "--quiet",
        "--out",
        run_s,
    ]);
    let page = tmp.path().join("view.html");
    hgb(&["view", run_s, "--out", page.to_str().unwrap()]);
    let final_graph = graph_file(&run.join("graph.json"));
    let last_snapshot: Value = serde_json::from_str(
        &std::fs::read_to_string(run.join("snapshots/episode-0004.json")).unwrap(),
    )
    .unwrap();
    assert!(final_graph.edges.len() > 10, "too small a graph to test on");

    let profile = tmp.path().join("profile");
    let downloads = tmp.path().join("downloads");
    std::fs::create_dir_all(&downloads).unwrap();
    let _browser = Browser(
        Command::new(&chromium)
            .args([
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                "--no-first-run",
                "--remote-debugging-port=0",
            ])
            .arg(format!("--user-data-dir={}", profile.display()))
            .arg("about:blank")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap_or_else(|e| panic!("starting {}: {e}", chromium.display())),
    );
    // Chromium writes its DevTools port and path here once it listens.
    let port_file = profile.join("DevToolsActivePort");
    wait_for("Chromium's DevToolsActivePort", || {
        std::fs::read_to_string(&port_file).is_ok_and(|t| t.lines().count() >= 2)
    });
    let text = std::fs::read_to_string(&port_file).unwrap();
    let mut lines = text.lines();
    let port: u16 = lines.next().unwrap().trim().parse().unwrap();
    let path = lines.next().unwrap().trim().to_string();
    let mut cdp = Cdp::connect(port, &path);

    cdp.call(
        None,
        "Browser.setDownloadBehavior",
        json!({ "behavior": "allow", "downloadPath": downloads.to_str().unwrap() }),
    );
    let target = cdp.call(None, "Target.createTarget", json!({ "url": "about:blank" }));
    let attached = cdp.call(
        None,
        "Target.attachToTarget",
        json!({ "targetId": target["targetId"], "flatten": true }),
    );
    let s = attached["sessionId"].as_str().unwrap().to_string();
    let s = s.as_str();
    cdp.call(Some(s), "Network.enable", json!({}));
    cdp.call(
        Some(s),
        "Emulation.setDeviceMetricsOverride",
        json!({ "width": 1300, "height": 1000, "deviceScaleFactor": 1, "mobile": false }),
    );
    let url = format!("file://{}", page.canonicalize().unwrap().display());
    cdp.call(Some(s), "Page.navigate", json!({ "url": url }));
    wait_for("the page to load", || {
        cdp.eval(
            s,
            "document.body ? document.body.getAttribute('data-ready') : null",
        ) == json!("true")
    });

    // The counts shown are the files' counts: the final graph, then the last snapshot.
    assert_eq!(
        cdp.text(s, "node-count"),
        final_graph.nodes.len().to_string()
    );
    assert_eq!(
        cdp.text(s, "edge-count"),
        final_graph.edges.len().to_string()
    );
    assert!(cdp.text(s, "frame-label").contains("graph.json"));
    cdp.eval(s, "document.getElementById('frame').focus()");
    cdp.key(s, "ArrowLeft", 37);
    assert!(
        cdp.text(s, "frame-label").contains("episode 4"),
        "{}",
        cdp.text(s, "frame-label")
    );
    let snap_graph = &last_snapshot["graph"];
    assert_eq!(
        cdp.text(s, "node-count"),
        snap_graph["nodes"].as_array().unwrap().len().to_string()
    );
    assert_eq!(
        cdp.text(s, "edge-count"),
        snap_graph["edges"].as_array().unwrap().len().to_string()
    );
    cdp.key(s, "ArrowRight", 39);
    assert!(cdp.text(s, "frame-label").contains("graph.json"));

    // An edge whose middle a click reaches (no other edge or button over it there).
    let edge = cdp.eval(
        s,
        "(() => { const svg = document.getElementById('canvas'); const m = svg.getScreenCTM(); \
           for (const h of document.querySelectorAll('#hits line.hit')) { \
             const p = svg.createSVGPoint(); \
             p.x = (+h.getAttribute('x1') + +h.getAttribute('x2')) / 2; \
             p.y = (+h.getAttribute('y1') + +h.getAttribute('y2')) / 2; \
             const q = p.matrixTransform(m); \
             if (document.elementFromPoint(q.x, q.y) === h) \
               return { i: +h.dataset.i, from: +h.dataset.from, to: +h.dataset.to, x: q.x, y: q.y }; \
           } return null; })()",
    );
    assert!(edge.is_object(), "no edge can be clicked");
    let (from, to) = (edge["from"].as_u64().unwrap(), edge["to"].as_u64().unwrap());
    cdp.click(s, num(&edge["x"]), num(&edge["y"]));
    let selected = cdp.text(s, "selected");
    assert!(
        selected.starts_with(&format!("{from} -> {to} ")),
        "clicked {from} -> {to}, selected {selected:?}"
    );
    cdp.click_id(s, "delete");
    assert_eq!(
        cdp.text(s, "edge-count"),
        (final_graph.edges.len() - 1).to_string()
    );
    assert_eq!(cdp.text(s, "deleted-count"), "1");
    assert_eq!(cdp.text(s, "selected"), "none");
    let still_there = cdp.eval(
        s,
        &format!("document.getElementById('hit-{}') !== null", edge["i"]),
    );
    assert_eq!(still_there, json!(false));

    // Download: the file is the final graph with exactly that edge less.
    cdp.click_id(s, "download");
    let saved = downloads.join("graph-edited.json");
    wait_for("the download", || {
        std::fs::read_to_string(&saved).is_ok_and(|t| t.trim_end().ends_with('}'))
    });
    let edited = graph_file(&saved);
    let mut want = final_graph.clone();
    let at = want
        .edges
        .iter()
        .position(|e| (e.from as u64, e.to as u64) == (from, to))
        .unwrap();
    want.edges.remove(at);
    assert_eq!(edited, want);
    assert_eq!(edited.edges.len() + 1, final_graph.edges.len());
    GraphFile::read(&std::fs::read_to_string(&saved).unwrap()).unwrap();

    // The page asked the network for nothing.
    let requests: Vec<String> = cdp
        .events
        .iter()
        .filter(|e| e["method"] == "Network.requestWillBeSent")
        .filter_map(|e| e["params"]["request"]["url"].as_str().map(str::to_owned))
        .collect();
    assert!(
        !requests.is_empty(),
        "no request seen at all: is the Network domain on?"
    );
    for url in &requests {
        assert!(
            ["file:", "data:", "blob:", "about:"]
                .iter()
                .any(|p| url.starts_with(p)),
            "the page requested {url}"
        );
    }
    let _ = cdp.call(None, "Browser.close", json!({}));

    // hgb eval accepts the downloaded graph and plans on it.
    let o = hgb(&[
        "eval",
        run_s,
        "--graph",
        saved.to_str().unwrap(),
        "--episodes",
        "2",
        "--no-cleanup",
        "--json",
    ]);
    let report: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(
        report["graph_edges_before"],
        json!(final_graph.edges.len() - 1)
    );
    assert_eq!(report["graph_edges_after"], report["graph_edges_before"]);
    assert_eq!(report["episodes"], json!(2));
}
