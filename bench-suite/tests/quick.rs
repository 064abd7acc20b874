//! Runs both suites with `--quick` (a few minutes in all) and checks the reports: their
//! structure, and that every number is finite and in range. Then: a second run into the same
//! directory skips every finished job, and `merge` rebuilds the same tables.

use std::path::Path;
use std::process::Command;

use serde_json::Value;

fn bench(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_hgb-bench"))
        .args(args)
        .output()
        .expect("hgb-bench runs");
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "hgb-bench {args:?} failed:\n{stderr}");
    stderr
}

fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).expect("report.json")).expect("JSON")
}

fn num(v: &Value, what: &str) -> f64 {
    let x = v
        .as_f64()
        .unwrap_or_else(|| panic!("{what} is not a number: {v}"));
    assert!(x.is_finite(), "{what} = {x}");
    x
}

/// Every number anywhere in `v` is finite (JSON cannot hold NaN; serde writes it as null, so
/// nulls are allowed only where a value is undefined, checked by the callers).
fn all_finite(v: &Value, path: &str) {
    match v {
        Value::Number(n) => assert!(n.as_f64().is_some_and(f64::is_finite), "{path} = {n}"),
        Value::Array(a) => a
            .iter()
            .enumerate()
            .for_each(|(i, x)| all_finite(x, &format!("{path}[{i}]"))),
        Value::Object(o) => o
            .iter()
            .for_each(|(k, x)| all_finite(x, &format!("{path}.{k}"))),
        _ => {}
    }
}

fn spread(v: &Value, what: &str) -> f64 {
    let (median, min, max) = (
        num(&v["median"], what),
        num(&v["min"], what),
        num(&v["max"], what),
    );
    assert!(min > 0.0 && min <= median && median <= max, "{what}: {v}");
    assert!(!v["repeats"].as_array().unwrap().is_empty());
    median
}

fn svg(path: &Path) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|_| panic!("{}", path.display()));
    assert!(
        text.contains("<svg") && text.contains("</svg>"),
        "{}",
        path.display()
    );
}

#[test]
fn quick_suites_write_complete_reports() {
    let tmp = tempfile::tempdir().unwrap();
    // the backends of this build (features unify across a workspace build: with
    // `--workspace --features all-backends` the bench binary has all five)
    let compiled = hgb::backends::compiled();

    // speed
    let speed = tmp.path().join("speed");
    bench(&["speed", "--quick", "--out", speed.to_str().unwrap()]);
    let r = json(&speed.join("report.json"));
    all_finite(&r, "speed");
    assert_eq!(r["machine"]["flush_denormals"], true);
    let backends = r["backends"].as_array().unwrap();
    let names: Vec<&str> = backends
        .iter()
        .map(|b| b["backend"].as_str().unwrap())
        .collect();
    assert_eq!(names, compiled);
    for b in backends {
        let ups = b["updates_per_second"].as_array().unwrap();
        let sizes: Vec<u64> = ups.iter().map(|u| u["size"].as_u64().unwrap()).collect();
        assert_eq!(sizes, [64, 256, 1024]);
        let rates: Vec<f64> = ups.iter().map(|u| spread(u, "updates/s")).collect();
        assert!(
            rates[0] > rates[2],
            "batch 64 is faster than 1024: {rates:?}"
        );
        let latency = spread(&b["actor_latency_us"], "actor latency");
        assert!(latency < 1e5, "{latency} µs");
        let seconds = num(&b["protocol_run_seconds"], "protocol run");
        assert!(seconds > 0.0);
        // --quick: 5 episodes of 50 updates.
        assert_eq!(b["protocol_updates"].as_u64(), Some(250));
        let over = num(&b["protocol_over_updates"], "protocol / updates");
        let want = seconds * rates[0] / 250.0;
        assert!((over - want).abs() <= 1e-9 * want, "{over} vs {want}");
        let rate = num(&b["protocol_success_rate"], "protocol success");
        assert!((0.0..=1.0).contains(&rate));
    }
    for key in ["sgm_insert_us", "dijkstra_us"] {
        let at: Vec<u64> = r["core"][key]
            .as_array()
            .unwrap()
            .iter()
            .map(|a| {
                spread(a, key);
                a["size"].as_u64().unwrap()
            })
            .collect();
        assert_eq!(at, [100, 1000, 10000]);
    }
    // a protocol run per learned distance, each beside a true run
    let learned = r["learned_protocol"].as_array().unwrap();
    assert_eq!(learned.len(), 2, "critic, and critic + HER");
    for l in learned {
        let ratio = num(&l["ratio"], "learned ratio");
        let (a, b) = (
            num(&l["learned_seconds"], "learned seconds"),
            num(&l["true_seconds"], "true seconds"),
        );
        assert!(a > 0.0 && b > 0.0 && (ratio - a / b).abs() < 1e-9, "{l}");
        assert_eq!(l["overrides"][0], "distance.kind=critic");
    }
    assert!(
        learned[1]["overrides"][1]
            .as_str()
            .unwrap()
            .starts_with("ddpg.her=")
    );
    spread(&r["core"]["env_steps_per_second"], "env steps");
    let torch = !r["torch"].is_null();
    assert_eq!(torch, r["torch_missing"].is_null());
    if torch {
        let modes: Vec<&str> = r["torch"]["settings"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s["mode"].as_str().unwrap())
            .collect();
        assert_eq!(modes, ["plain", "best"]);
    }
    let floor: Vec<u64> = r["floor_updates_per_second"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| {
            spread(a, "floor");
            a["size"].as_u64().unwrap()
        })
        .collect();
    assert_eq!(floor, [64, 256, 1024]);
    for x in r["ratios"].as_array().unwrap() {
        let f = num(&x["vs_fastest"], "vs_fastest");
        assert!(f > 0.0 && f <= 1.0 + 1e-12, "{x}");
        if x["measure"].as_str().unwrap().starts_with("updates/s") {
            assert!(num(&x["time_over_floor"], "time_over_floor") > 0.0);
            if torch {
                assert!(num(&x["vs_torch_best"], "vs_torch_best") > 0.0);
            }
        } else {
            assert!(x["time_over_floor"].is_null() && x["vs_torch_best"].is_null());
        }
    }
    let md = std::fs::read_to_string(speed.join("report.md")).unwrap();
    for needle in [
        "updates/s, batch 1024",
        "actor latency",
        "SGM insertion",
        "Dijkstra",
        "env steps",
        "speed / PyTorch best",
        "time / floor",
        "| floor |",
        "| `distance.kind=critic` |",
    ] {
        assert!(md.contains(needle), "speed report.md lacks {needle}");
    }
    svg(&speed.join("plots/speed.svg"));

    // results, on native and one other backend where the build has one: every backend's
    // runs come from the same core code (tests/learning.rs and cross_backend.rs train each
    // backend), and two are what the report's side-by-side tables need
    let compiled = &compiled[..compiled.len().min(2)];
    let backends = compiled.join(",");
    let results = tmp.path().join("results");
    let dir = results.to_str().unwrap();
    let sweep = ["results", "--quick", "--backends", &backends, "--out", dir];
    bench(&sweep);
    let r = json(&results.join("report.json"));
    all_finite(&r, "results");
    assert!(r["failed"].as_array().unwrap().is_empty());
    let runs = r["runs"].as_array().unwrap();
    assert_eq!(runs.len(), compiled.len() * 3 * 9 * 2 * 2);
    for run in runs {
        let s = num(&run["success_rate"], "success rate");
        assert!((0.0..=1.0).contains(&s), "{run}");
        assert_eq!(run["episodes"].as_u64(), Some(12));
    }
    let groups = r["groups"].as_array().unwrap();
    assert_eq!(groups.len(), compiled.len() * 3 * 9 * 2);
    for g in groups {
        assert_eq!(g["n"].as_u64(), Some(2));
        let mean = num(&g["mean"], "mean");
        assert!((0.0..=1.0).contains(&mean), "{g}");
        let sem = num(&g["sem"], "sem");
        assert!((0.0..=0.5).contains(&sem), "{g}");
        let tm = num(&g["thesis_mean"], "thesis mean");
        assert!((0.0..=1.0).contains(&tm));
        if !g["z"].is_null() {
            num(&g["z"], "z");
        }
        let curve = g["curve_mean"].as_array().unwrap();
        assert_eq!(curve.len(), 12);
        for c in curve {
            assert!((0.0..=1.0).contains(&num(c, "curve")));
        }
    }
    // every other backend against native, per protocol, variant and agent
    let versus = r["versus_reference"].as_array().unwrap();
    assert_eq!(versus.len(), (compiled.len() - 1) * 3 * 9 * 2);
    for v in versus {
        assert_ne!(v["backend"], "native");
        if !v["t"].is_null() {
            num(&v["t"], "t against native");
        }
    }
    let md = std::fs::read_to_string(results.join("report.md")).unwrap();
    assert_eq!(
        md.matches("### Backends side by side").count(),
        if compiled.len() > 1 { 3 } else { 0 }
    );
    for needle in [
        "Table 6",
        "Table 7",
        "frozen",
        "finetune",
        "hooks-far",
        "0.46 ± 0.07",
        "Compute: the runs' wall times sum to",
        "HGB-DDPG runs continue H-DDPG runs",
    ] {
        assert!(md.contains(needle), "results report.md lacks {needle}");
    }
    for protocol in ["indist", "ood-frozen", "ood-finetune"] {
        for b in compiled {
            svg(&results.join(format!("plots/{protocol}-{b}.svg")));
        }
    }
    // only the small files of a job remain; the pretraining runs keep their checkpoint
    let job = results.join("jobs/native/indist/hooks-far/hgb/seed0");
    let mut files: Vec<String> = std::fs::read_dir(&job)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    files.sort();
    assert_eq!(files, ["config.toml", "episodes.csv", "summary.json"]);
    let checkpoint = |agent: &str| {
        results
            .join(format!(
                "jobs/native/indist/empty-close/{agent}/seed1/checkpoint.safetensors"
            ))
            .is_file()
    };
    assert!(checkpoint("hddpg") && !checkpoint("hgb"));
    // both agents' out-of-distribution runs start from the H-DDPG pretraining run
    let ood = json(&results.join("jobs/native/ood-finetune/hooks-far/hgb/seed1/ood.json"));
    assert_eq!(ood["pretrained_agent"], "hddpg");
    assert_eq!(ood["agent"], "hgb");
    assert!(
        results
            .join("jobs/native/ood-frozen/hooks-far/hgb/seed1/ood.json")
            .is_file()
    );

    // a second run skips every finished job; merge gives the same groups
    let again = bench(&sweep);
    assert!(
        again.contains(&format!("{} job(s) already finished", runs.len())),
        "{again}"
    );
    let merged = tmp.path().join("merged");
    bench(&["merge", dir, "--out", merged.to_str().unwrap()]);
    let m = json(&merged.join("report.json"));
    assert_eq!(m["groups"], r["groups"]);
}

/// Runs hgb-bench expecting it to fail; returns its stderr.
fn bench_fails(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_hgb-bench"))
        .args(args)
        .output()
        .expect("hgb-bench runs");
    assert!(!out.status.success(), "hgb-bench {args:?} succeeded");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn results_runs_a_part_of_the_table_with_overrides() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("part");
    let dir = out.to_str().unwrap();
    let part = [
        "results",
        "--quick",
        "--backends",
        "native",
        "--protocols",
        "indist",
        "--variants",
        "oneline-mid",
        "--agents",
        "hgb",
        "--seeds",
        "1",
        "--out",
        dir,
    ];

    let file = |name: &str, text: &str| {
        let path = tmp.path().join(name);
        std::fs::write(&path, text).unwrap();
        path.to_str().unwrap().to_string()
    };
    let keeps = file(
        "keeps.toml",
        "agent = \"hgb\"\n[sgm]\nrebuild_keeps_nodes = true\n",
    );
    let own_env = file("env.toml", "[run]\nenv = \"hooks-far\"\n");
    let other_agent = file("hddpg.toml", "agent = \"hddpg\"\n");

    // refused before anything is written, naming what was wrong
    for (extra, named) in [
        (
            ["--set", "experiment.nonsense=1"],
            "unknown field `nonsense`",
        ),
        (["--set", "ddpg.gamma=1.5"], "ddpg.gamma"),
        (["--variants", "nowhere-far"], "nowhere-far"),
        (["--agents", "ppo"], "ppo"),
        (["--set", "agent=hddpg"], "sets `agent` itself"),
        (["--config", &own_env], "sets `run.env` itself"),
        (["--config", &other_agent], "agent is `hddpg`"),
        (["--config", "nowhere.toml"], "nowhere.toml"),
    ] {
        let err = bench_fails(&[&part[..], &extra[..]].concat());
        assert!(err.contains(named), "{extra:?}: {err}");
        assert!(!out.exists(), "{extra:?} wrote {dir}");
    }

    // a --config file's agent is the sweep's default --agents
    let listed = std::process::Command::new(env!("CARGO_BIN_EXE_hgb-bench"))
        .args([&part[..8], &part[10..], &["--config", &keeps, "--list"]].concat())
        .output()
        .unwrap();
    assert!(listed.status.success(), "{listed:?}");
    let listed = String::from_utf8(listed.stdout).unwrap();
    assert_eq!(listed.trim(), "todo native/indist/oneline-mid/hgb/seed0");
    // an ood part of the table lists its pretraining run first, once
    let ood = std::process::Command::new(env!("CARGO_BIN_EXE_hgb-bench"))
        .args(
            [
                &part[..5],
                &["ood-frozen,ood-finetune", "--variants", "hooks-far"],
                &part[8..],
                &["--list"],
            ]
            .concat(),
        )
        .output()
        .unwrap();
    assert!(ood.status.success(), "{ood:?}");
    assert_eq!(
        String::from_utf8(ood.stdout)
            .unwrap()
            .lines()
            .collect::<Vec<_>>(),
        [
            "todo native/indist/empty-close/hddpg/seed0",
            "todo native/ood-frozen/hooks-far/hgb/seed0",
            "todo native/ood-finetune/hooks-far/hgb/seed0",
        ]
    );

    let given = [
        "--config",
        &keeps,
        "--set",
        "experiment.collection=reference",
    ];
    bench(&[&part[..], &given[..]].concat());
    let suite = json(&out.join("suite.json"));
    let overrides = suite["overrides"].as_array().unwrap();
    for o in [
        "sgm.rebuild_keeps_nodes=true",
        "experiment.collection=reference",
    ] {
        assert!(overrides.contains(&o.into()), "{o}: {suite}");
    }
    let jobs = out.join("jobs/native/indist");
    let ran: Vec<_> = walk(&jobs);
    assert_eq!(ran, ["oneline-mid/hgb/seed0"]);
    let config = std::fs::read_to_string(jobs.join("oneline-mid/hgb/seed0/config.toml")).unwrap();
    assert!(
        config.contains("collection = \"reference\""),
        "the override did not reach the run:\n{config}"
    );
    assert!(config.contains("rebuild_keeps_nodes = true"), "{config}");
    // the same directory with other overrides is refused: its jobs would not match
    let err = bench_fails(&part);
    assert!(err.contains("budget"), "{err}");

    // its report names the overrides; sweeps of different budgets are not merged
    let merged = tmp.path().join("merged");
    bench(&["merge", dir, "--out", merged.to_str().unwrap()]);
    let md = std::fs::read_to_string(merged.join("report.md")).unwrap();
    assert!(md.contains("experiment.collection=reference`"), "{md}");
    let plain = tmp.path().join("plain");
    let mut plain_part = part.to_vec();
    *plain_part.last_mut().unwrap() = plain.to_str().unwrap();
    plain_part.push("--keep");
    bench(&plain_part);
    // --keep keeps the job's networks, checkpoint and graph; without it they are gone
    let files = |d: &Path| -> Vec<String> {
        let job = d.join("jobs/native/indist/oneline-mid/hgb/seed0");
        let mut names: Vec<String> = std::fs::read_dir(job)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    };
    for name in ["actor.safetensors", "checkpoint.safetensors", "graph.json"] {
        assert!(
            files(&plain).contains(&name.to_string()),
            "{:?}",
            files(&plain)
        );
    }
    assert_eq!(
        files(&out),
        ["config.toml", "episodes.csv", "summary.json"],
        "a sweep without --keep"
    );
    let err = bench_fails(&["merge", dir, plain.to_str().unwrap()]);
    assert!(err.contains("different budgets"), "{err}");

    // compare puts them side by side, a column each (one run each: no SEM, so no t)
    let (a, b) = (format!("keeps={dir}"), format!("plain={}", plain.display()));
    let compared = Command::new(env!("CARGO_BIN_EXE_hgb-bench"))
        .args(["compare", &a, &b])
        .output()
        .unwrap();
    assert!(compared.status.success(), "{compared:?}");
    let table = String::from_utf8(compared.stdout).unwrap();
    let rate = |d: &Path| {
        let s = json(&d.join("jobs/native/indist/oneline-mid/hgb/seed0/summary.json"));
        format!("{:.3}", num(&s["success_rate"], "success_rate"))
    };
    let row = format!(
        "| oneline-mid | HGB-DDPG | {} ± — (1) | {} ± — (1) | — |",
        rate(&out),
        rate(&plain)
    );
    assert!(table.contains(&row), "{row} not in\n{table}");
    let err = bench_fails(&["compare", &a, &b, "--protocol", "ood-frozen"]);
    assert!(err.contains("keeps: no ood-frozen run on native"), "{err}");
    let err = bench_fails(&["compare", &a, "plain"]);
    assert!(err.contains("`plain` is not LABEL=DIR"), "{err}");
}

/// The `{env}/{agent}/seed{s}` directories with a summary.json under `root`.
fn walk(root: &Path) -> Vec<String> {
    let mut found = Vec::new();
    for env in std::fs::read_dir(root).unwrap() {
        let env = env.unwrap().path();
        for agent in std::fs::read_dir(&env).unwrap() {
            let agent = agent.unwrap().path();
            for seed in std::fs::read_dir(&agent).unwrap() {
                let seed = seed.unwrap().path();
                if seed.join("summary.json").is_file() {
                    found.push(seed.strip_prefix(root).unwrap().display().to_string());
                }
            }
        }
    }
    found.sort();
    found
}
