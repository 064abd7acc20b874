//! A headless Chromium driven over the DevTools protocol, for the browser tests.
//!
//! Chromium is required: a browser test fails (it does not skip) when it is missing.
//! `.ci/run` installs Debian's `chromium`; elsewhere `apt-get install chromium`, or point
//! `HGB_CHROMIUM` at a Chromium or Chrome binary.

use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::{Value, json};
use tungstenite::{Message, WebSocket};

/// How long any one wait on the browser may take before the test gives up (not a timing
/// assertion: a bound so that a broken browser fails the test instead of hanging it).
pub const PATIENCE: Duration = Duration::from_secs(120);

pub fn chromium() -> PathBuf {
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
pub struct Browser(Child);

impl Browser {
    /// Starts a headless Chromium with its profile in `profile` and connects to it.
    pub fn launch(profile: &Path) -> (Browser, Cdp) {
        let chromium = chromium();
        let browser = Browser(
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
        (browser, Cdp::connect(port, &path))
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// A minimal DevTools-protocol client over the browser's websocket.
pub struct Cdp {
    ws: WebSocket<TcpStream>,
    next_id: u64,
    pub events: Vec<Value>,
}

impl Cdp {
    pub fn connect(port: u16, path: &str) -> Cdp {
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
    pub fn call(&mut self, session: Option<&str>, method: &str, params: Value) -> Value {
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
    pub fn eval(&mut self, session: &str, expression: &str) -> Value {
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
    pub fn click(&mut self, session: &str, x: f64, y: f64) {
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
    pub fn key(&mut self, session: &str, key: &str, code: i64) {
        for kind in ["keyDown", "keyUp"] {
            self.call(
                Some(session),
                "Input.dispatchKeyEvent",
                json!({ "type": kind, "key": key, "code": key, "windowsVirtualKeyCode": code }),
            );
        }
    }

    /// Clicks the middle of the element with this id.
    pub fn click_id(&mut self, session: &str, id: &str) {
        let r = self.eval(
            session,
            &format!(
                "(() => {{ const r = document.getElementById({id:?}).getBoundingClientRect(); \
                 return [r.left + r.width / 2, r.top + r.height / 2]; }})()"
            ),
        );
        self.click(session, num(&r[0]), num(&r[1]));
    }

    /// Opens `url` in a new 1300x1000 tab with the Network domain on; returns its session
    /// once the page has set `data-ready`.
    pub fn open(&mut self, url: &str) -> String {
        let target = self.call(None, "Target.createTarget", json!({ "url": "about:blank" }));
        let attached = self.call(
            None,
            "Target.attachToTarget",
            json!({ "targetId": target["targetId"], "flatten": true }),
        );
        let s = attached["sessionId"].as_str().unwrap().to_string();
        self.call(Some(&s), "Network.enable", json!({}));
        self.call(
            Some(&s),
            "Emulation.setDeviceMetricsOverride",
            json!({ "width": 1300, "height": 1000, "deviceScaleFactor": 1, "mobile": false }),
        );
        self.call(Some(&s), "Page.navigate", json!({ "url": url }));
        wait_for("the page to load", || {
            self.eval(
                &s,
                "document.body ? document.body.getAttribute('data-ready') : null",
            ) == json!("true")
        });
        s
    }

    /// Clicks the middle of an edge of the drawn graph that a click there reaches (no other
    /// element over it) and checks that the page selected it; returns `{i, from, to}`.
    pub fn click_an_edge(&mut self, session: &str) -> Value {
        let edge = self.eval(
            session,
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
        self.click(session, num(&edge["x"]), num(&edge["y"]));
        let selected = self.text(session, "selected");
        let (from, to) = (&edge["from"], &edge["to"]);
        assert!(
            selected.starts_with(&format!("{from} -> {to} ")),
            "clicked {from} -> {to}, selected {selected:?}"
        );
        edge
    }

    pub fn text(&mut self, session: &str, id: &str) -> String {
        self.eval(
            session,
            &format!("document.getElementById({id:?}).textContent"),
        )
        .as_str()
        .unwrap_or_default()
        .to_string()
    }
}

pub fn num(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("{v} is not a number"))
}

/// Waits (at most `PATIENCE`) until `ready` holds.
pub fn wait_for(what: &str, mut ready: impl FnMut() -> bool) {
    let start = Instant::now();
    while !ready() {
        assert!(start.elapsed() < PATIENCE, "gave up waiting for {what}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Whether an inline script injected into the page without its nonce runs: it must not, under
/// the page's Content-Security-Policy (DevTools' own evaluation is not subject to it).
pub fn injected_script_runs(cdp: &mut Cdp, session: &str) -> bool {
    let ran = cdp.eval(
        session,
        "(() => { const e = document.createElement('script'); \
         e.textContent = 'window.hgbInjected = true'; document.head.appendChild(e); \
         return window.hgbInjected === true; })()",
    );
    ran == serde_json::json!(true)
}
