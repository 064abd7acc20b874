//! `hgb train --serve` without a browser: a loopback address by default, any other refused
//! without `--serve-allow-remote` before anything is written; every request refused without
//! the URL's token (403); malformed, oversized and impossible edits refused with a 4xx and a
//! message while the run's files stay as they were; a page that never reads its stream does
//! not stall the run; and the run with its live view gives the same episodes as without.
//! Under load: 50 pages read the stream to its end (one slowly), each getting every record
//! once and the end, while a burst of 1,000 requests from 8 threads, valid and not, gets the
//! documented status each, no panic, and the run's episodes as its accepted edits alone make.
//! `hgb serve RUN_DIR` serves the page of `hgb view` behind a token, read-only unless
//! `--edit`.

use crate::common;
use std::collections::BTreeMap;
use std::io::Write;
use std::net::TcpStream;
use std::path::Path;
use std::time::Duration;

use crate::common::browser::wait_for;
use crate::common::http::{Served, page_data};
use crate::common::{episodes, ok, refused, rows};
use serde_json::{Value, json};

fn args<'a>(out: &'a str, episodes: &'a str) -> Vec<&'a str> {
    common::hgb_run(out, "100", episodes, "30", "6")
}

/// Every file of the run directory and its bytes.
fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut all = BTreeMap::new();
    for entry in walk(dir) {
        let name = entry.strip_prefix(dir).unwrap().display().to_string();
        all.insert(name, std::fs::read(&entry).unwrap());
    }
    all
}

fn walk(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(walk(&p));
        } else {
            out.push(p);
        }
    }
    out
}

/// Waits until the run holds at an episode boundary: paused, and its rows stop growing at
/// the episode the status names.
fn held(run: &Served, dir: &Path) -> usize {
    let mut at = usize::MAX;
    wait_for("the run to hold", || {
        let u = run.update();
        let episode = u["status"]["episode"].as_u64().unwrap() as usize;
        let before = rows(dir);
        std::thread::sleep(Duration::from_millis(300));
        at = episode;
        u["status"]["paused"] == json!(true) && before == episode && rows(dir) == episode
    });
    at
}

/// `hgb train --serve` of 60 episodes into `dir`, paused from its API before it trains.
fn served_paused(dir: &Path) -> Served {
    let mut a = args(dir.to_str().unwrap(), "60");
    a.push("--serve");
    let run = Served::start(&a);
    assert_eq!(run.post(&run.with_token("/pause"), b"").0, 200);
    run
}

/// Resumes `run` until a page would be shown a picture, pauses it again and waits until it
/// holds: the episode it holds at and the latest picture, with its first edge and an id no
/// node has.
fn held_with_a_picture(run: &Served, dir: &Path) -> (usize, Value, (u64, u64), u64) {
    assert_eq!(run.post(&run.with_token("/resume"), b"").0, 200);
    wait_for("a picture", || !run.update()["frame"].is_null());
    assert_eq!(run.post(&run.with_token("/pause"), b"").0, 200);
    let at = held(run, dir);
    let frame = run.update()["frame"].clone();
    let graph = &frame["graph"];
    let edge = &graph["edges"][0];
    let edge = (edge["from"].as_u64().unwrap(), edge["to"].as_u64().unwrap());
    let missing = graph["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n["id"].as_u64().unwrap())
        .max()
        .unwrap()
        + 1;
    (at, frame, edge, missing)
}

#[test]
fn a_remote_address_is_refused_before_anything_is_written() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let mut a = args(out.to_str().unwrap(), "60");
    a.extend(["--serve", "0.0.0.0:0"]);
    let err = refused(&a);
    assert!(
        err.contains("0.0.0.0:0") && err.contains("--serve-allow-remote"),
        "{err}"
    );
    assert!(!out.exists(), "the refused run wrote {}", out.display());
}

#[test]
fn bad_requests_are_refused_and_the_run_goes_on_unaffected() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("served");
    // Held before its first episode, then watched by a page that never reads what it is sent.
    let run = served_paused(&dir);
    assert!(run.addr.starts_with("127.0.0.1:"), "{}", run.url);
    assert_eq!(run.token.len(), 32);
    let mut stalled = TcpStream::connect(&run.addr).unwrap();
    write!(
        stalled,
        "GET {} HTTP/1.1\r\nHost: {}\r\n\r\n",
        run.with_token("/events"),
        run.addr
    )
    .unwrap();
    let (at, frame, (from, to), missing) = held_with_a_picture(&run, &dir);
    let paused = std::time::Instant::now();
    let version = frame["version"].as_u64().unwrap();
    let graph = &frame["graph"];
    let no_edge_to = graph["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n["id"].as_u64().unwrap())
        .find(|&n| {
            n != from
                && !graph["edges"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .any(|e| e["from"] == json!(from) && e["to"] == json!(n))
        })
        .expect("a node the edge's start has no edge to");
    let before = files(&dir);

    let edit = |e: Value| {
        json!({ "frame": version, "edit": e })
            .to_string()
            .into_bytes()
    };
    let remove = edit(json!({ "op": "remove_edge", "from": from, "to": to }));
    let t = |p: &str| run.with_token(p);
    let cases: Vec<(&str, &str, String, Vec<u8>, u16)> = vec![
        ("the page without a token", "GET", "/".into(), vec![], 403),
        ("a wrong token", "GET", "/?token=0123".into(), vec![], 403),
        ("the stream without a token", "GET", "/events".into(), vec![], 403),
        ("an edit without a token", "POST", "/edit".into(), remove.clone(), 403),
        (
            "an edit with a wrong token",
            "POST",
            format!("/edit?token={}", "f".repeat(32)),
            remove.clone(),
            403,
        ),
        ("resume without a token", "POST", "/resume".into(), vec![], 403),
        ("not JSON", "POST", t("/edit"), b"{remove".to_vec(), 400),
        (
            "a NaN weight",
            "POST",
            t("/edit"),
            format!(
                r#"{{"frame": {version}, "edit": {{"op": "add_edge", "from": {from}, "to": {no_edge_to}, "weight": NaN}}}}"#
            )
            .into_bytes(),
            400,
        ),
        (
            "an unknown key",
            "POST",
            t("/edit"),
            edit(json!({ "op": "remove_node", "node": from, "weight": 1 })),
            400,
        ),
        (
            "an unknown op",
            "POST",
            t("/edit"),
            edit(json!({ "op": "move_node", "node": from })),
            400,
        ),
        ("too big a body", "POST", t("/edit"), vec![b' '; 5000], 413),
        (
            "an unknown node",
            "POST",
            t("/edit"),
            edit(json!({ "op": "remove_node", "node": missing })),
            404,
        ),
        (
            "an edge that is not there",
            "POST",
            t("/edit"),
            edit(json!({ "op": "remove_edge", "from": from, "to": no_edge_to })),
            404,
        ),
        (
            "an unknown picture",
            "POST",
            t("/edit"),
            json!({ "frame": version + 1000, "edit": { "op": "remove_node", "node": from } })
                .to_string()
                .into_bytes(),
            404,
        ),
        (
            "a negative weight",
            "POST",
            t("/edit"),
            edit(json!({ "op": "add_edge", "from": from, "to": no_edge_to, "weight": -0.5 })),
            422,
        ),
        (
            "an edge from a node to itself",
            "POST",
            t("/edit"),
            edit(json!({ "op": "add_edge", "from": from, "to": from })),
            422,
        ),
    ];
    for (what, method, path, body, want) in &cases {
        let (code, message) = common::http::request(&run.addr, method, path, body);
        assert_eq!(code, *want, "{what}: {message}");
        assert!(!message.trim().is_empty(), "{what}: no message");
        assert_eq!(files(&dir), before, "{what} changed the run's files");
    }
    let u = run.update();
    assert_eq!(
        u["status"]["paused"],
        json!(true),
        "a refused resume resumed"
    );
    assert_eq!(u["status"]["episode"], json!(at));

    // Resumed, the run ends as a run without a live view ends, with no edit made.
    std::thread::sleep(Duration::from_secs(3));
    let paused = paused.elapsed().as_secs_f64();
    assert_eq!(run.post(&run.with_token("/resume"), b"").0, 200);
    let (status, _) = run.wait();
    assert!(status.success());
    // and the pause is not in its clock: the episode after it took far less than the pause
    let wall: Vec<f64> = std::fs::read_to_string(dir.join("episodes.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(6).unwrap().parse().unwrap())
        .collect();
    let gap = wall[at] - wall[at - 1];
    assert!(
        gap < paused / 2.0,
        "episode {at} took {gap} s of a {paused} s pause"
    );
    drop(stalled);
    assert!(!dir.join("edits.jsonl").exists());
    let plain = tmp.path().join("plain");
    ok(&args(plain.to_str().unwrap(), "60"));
    assert_eq!(episodes(&dir), episodes(&plain));
}

#[test]
fn hgb_serve_shows_a_finished_run_behind_its_token_and_edits_only_when_asked() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    let d = dir.to_str().unwrap();
    let mut a = args(d, "4");
    a.extend(["--snapshot-every", "2"]);
    ok(&a);
    let snapshots = std::fs::read_dir(dir.join("snapshots")).unwrap().count();
    for (flags, editable) in [(vec![], false), (vec!["--edit"], true)] {
        let mut s = vec!["serve", d];
        s.extend(flags);
        let served = Served::start(&s);
        assert!(served.addr.starts_with("127.0.0.1:"), "{}", served.url);
        assert_eq!(served.get("/").0, 403);
        assert_eq!(served.get("/?token=abc").0, 403);
        let (code, html) = served.get(&served.with_token("/"));
        assert_eq!(code, 200);
        let data = page_data(&html);
        assert_eq!(data["editable"], json!(editable));
        assert_eq!(data["live"], json!(false));
        // the snapshots, then graph.json; the curves from episodes.csv
        assert_eq!(data["frames"].as_array().unwrap().len(), snapshots + 1);
        assert_eq!(data["records"].as_array().unwrap().len(), 4);
        // nothing to change on a finished run
        assert_eq!(served.post(&served.with_token("/pause"), b"").0, 404);
    }
    let err = refused(&["serve", d, "--addr", "0.0.0.0:0"]);
    assert!(err.contains("--serve-allow-remote"), "{err}");
}

#[test]
fn fifty_pages_and_a_burst_of_a_thousand_edits_leave_the_run_as_its_accepted_edits_make_it() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("served");
    let run = served_paused(&dir);

    // 50 pages read the event stream to its end, one of them an update every 200 ms: each
    // gets every episode's record once, in order, and the end.
    let pages: Vec<_> = (0..50)
        .map(|page| {
            let mut events = run.events();
            std::thread::spawn(move || {
                let mut records = Vec::new();
                let mut last = Value::Null;
                while let Some(u) = events.next() {
                    let episodes = u["records"].as_array().unwrap().iter();
                    records.extend(episodes.map(|r| r["episode"].as_u64().unwrap()));
                    last = u["status"].clone();
                    if page == 0 {
                        std::thread::sleep(Duration::from_millis(200));
                    }
                }
                (records, last)
            })
        })
        .collect();

    let (_, frame, (from, to), missing) = held_with_a_picture(&run, &dir);
    let version = frame["version"].as_u64().unwrap();
    let edit = |e: Value| {
        json!({ "frame": version, "edit": e })
            .to_string()
            .into_bytes()
    };
    let valid = edit(json!({ "op": "remove_edge", "from": from, "to": to }));
    // (what, with the token, body, the status documented for it); the first four are
    // answered before the picture is looked up
    let kinds: Vec<(&str, bool, Vec<u8>, u16)> =
        vec![
        ("no token", false, valid.clone(), 403),
        ("too big a body", true, vec![b' '; 5000], 413),
        ("not JSON", true, b"{\"frame\": ".to_vec(), 400),
        ("an unknown op", true, edit(json!({ "op": "move_node", "node": from })), 400),
        ("a valid edit", true, valid.clone(), 202),
        ("an unknown node", true, edit(json!({ "op": "remove_node", "node": missing })), 404),
        (
            "an unknown picture",
            true,
            json!({ "frame": version + 100_000, "edit": { "op": "remove_node", "node": from } })
                .to_string()
                .into_bytes(),
            404,
        ),
        (
            "a negative weight",
            true,
            edit(json!({ "op": "add_edge", "from": to, "to": from, "weight": -1.0 })),
            422,
        ),
    ];
    let send = |kind: usize| {
        let (_, token, body, _) = &kinds[kind];
        let path = if *token {
            run.with_token("/edit")
        } else {
            "/edit".into()
        };
        let (code, message) = run.post(&path, body);
        (kind, code, message)
    };
    let mut accepted = 0;
    // Each kind once: its status.
    for (kind, (what, _, _, want)) in kinds.iter().enumerate() {
        let (_, code, message) = send(kind);
        assert_eq!(code, *want, "{what}: {message}");
        accepted += usize::from(code == 202);
    }
    // A burst: 1,000 requests from 8 threads at once, the kinds in turn.
    let answers: Vec<(usize, u16, String)> = std::thread::scope(|scope| {
        let threads: Vec<_> = (0..8)
            .map(|t| {
                let (send, n) = (&send, kinds.len());
                scope.spawn(move || (0..125).map(|i| send((t + i * 8) % n)).collect::<Vec<_>>())
            })
            .collect();
        threads
            .into_iter()
            .flat_map(|t| t.join().unwrap())
            .collect()
    });
    assert_eq!(answers.len(), 1000);
    for (kind, code, message) in &answers {
        let (what, _, _, want) = &kinds[*kind];
        assert!(!message.trim().is_empty(), "{what}: no message");
        if *kind >= 4 && *code == 404 && message.contains("reload the page") {
            // each accepted edit is applied at once (the run is paused) and shown in a new
            // picture: once 16 newer ones are out, the picture the edits name is gone, and
            // every edit that names it is refused so
            continue;
        }
        assert_eq!(code, want, "{what}: {message}");
        accepted += usize::from(*code == 202);
    }
    assert!(accepted >= 1, "no valid edit was taken");
    let logged = std::fs::read_to_string(dir.join("edits.jsonl")).unwrap();
    assert_eq!(
        logged.lines().count(),
        accepted,
        "every accepted edit logged once"
    );

    assert_eq!(run.post(&run.with_token("/resume"), b"").0, 200);
    for page in pages {
        let (records, last) = page.join().unwrap();
        assert_eq!(records, (0..60).collect::<Vec<u64>>());
        assert_eq!(last["ended"], json!(true), "{last}");
    }
    let stderr = run.stderr();
    let (status, _) = run.wait();
    assert!(status.success());
    assert!(!stderr.contains("panicked"), "{stderr}");
    // the refused requests changed nothing: the same run given only the accepted edits
    let replay = tmp.path().join("replay");
    let mut b = args(replay.to_str().unwrap(), "60");
    let edits = dir.join("edits.jsonl");
    b.extend(["--edits", edits.to_str().unwrap()]);
    ok(&b);
    assert_eq!(episodes(&dir), episodes(&replay));
}
