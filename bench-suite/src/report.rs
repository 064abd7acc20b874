//! `report.md` and `report.json` of both suites, and their plots.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Result;
use serde::Serialize;

use crate::jobs::{AGENTS, Protocol, agent_title};
use crate::merge::{Group, REFERENCE_BACKEND, RunResult, VsReference};
use crate::plots::{self, BarPanel};
use crate::speed::{SpeedReport, TorchSpeed};
use crate::stats::Spread;

fn write(path: &Path, bytes: &[u8]) -> Result<()> {
    hgb::run::dir::write_atomic(path, bytes)?;
    Ok(())
}

pub(crate) fn f3(x: f64) -> String {
    format!("{x:.3}")
}

/// A group's cell in a side-by-side table: `mean ± SEM (n)`.
pub(crate) fn group_cell(g: &Group) -> String {
    format!(
        "{} ± {} ({})",
        f3(g.mean),
        g.sem.map_or("—".into(), f3),
        g.n
    )
}

/// A number with its precision chosen for its size.
fn num(x: f64) -> String {
    let a = x.abs();
    if a >= 1000.0 {
        format!("{x:.0}")
    } else if a >= 10.0 {
        format!("{x:.1}")
    } else if a >= 0.1 {
        format!("{x:.3}")
    } else {
        format!("{x:.4}")
    }
}

fn spread_cell(s: &Spread) -> (String, String) {
    (num(s.median), format!("{} – {}", num(s.min), num(s.max)))
}

/// Writes the speed suite's report and plot.
pub fn write_speed(r: &SpeedReport, out: &Path) -> Result<()> {
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# hgb-bench speed{}\n",
        if r.plan.quick { " (--quick)" } else { "" }
    );
    let _ = writeln!(
        md,
        "Measured in one process on {} CPU(s) ({}/{}), release build, flush-to-zero {}, {} \
         repeats after a warm-up, the repeats of every implementation's updates interleaved \
         (one of each per round); medians with the range (min – max) over repeats. Suite wall \
         time {:.0} s.\n",
        r.machine.cpus,
        r.machine.os,
        r.machine.arch,
        if r.machine.flush_denormals {
            "on"
        } else {
            "off"
        },
        r.plan.repeats,
        r.wall_seconds
    );
    for d in &r.backend_descriptions {
        let _ = writeln!(md, "- `{d}`");
    }
    match (&r.torch, &r.torch_missing) {
        (Some(t), _) => {
            for setting in &t.settings {
                let _ = writeln!(
                    md,
                    "- `pytorch-{}` torch {} on CPU, 1 thread (`python/ddpg_update.py --mode {}`, \
                     {})",
                    setting.mode,
                    t.torch_version,
                    setting.mode,
                    t.python.display()
                );
            }
        }
        (None, Some(why)) => {
            let _ = writeln!(md, "- PyTorch not measured: {why}");
        }
        _ => {}
    }
    let _ = writeln!(
        md,
        "\n## Per backend\n\nA DDPG update is the full update (critic step, actor step, both \
         soft updates, batch sampling included), 256 x 256 networks, as `benches/ddpg_update.rs`. \
         `pytorch-plain` is the loop as most code writes it; `pytorch-best` uses fused AdamW and \
         foreach soft updates, and \"speed / PyTorch best\" is against the faster of the two. \
         The floor is the update's ten 256-wide matrix products alone, through faer on one \
         thread (`bench-suite/src/floor.rs`), and \"time / floor\" an update's time over \
         theirs. The protocol run: `{}`.\n",
        r.protocol.join(" ")
    );
    let _ = writeln!(
        md,
        "| measure | implementation | median | range | unit | speed / PyTorch best | time / floor \
         | speed / fastest |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|");
    let ratio = |measure: &str, imp: &str| {
        r.ratios
            .iter()
            .find(|x| x.measure == measure && x.implementation == imp)
    };
    let mut row = |measure: &str, imp: &str, cells: (String, String), unit: &str| {
        let x = ratio(measure, imp);
        let cell = |v: Option<f64>| v.map_or("—".into(), |v| format!("{v:.2}"));
        let _ = writeln!(
            md,
            "| {measure} | {imp} | {} | {} | {unit} | {} | {} | {} |",
            cells.0,
            cells.1,
            cell(x.and_then(|x| x.vs_torch_best)),
            cell(x.and_then(|x| x.time_over_floor)),
            cell(x.map(|x| x.vs_fastest)),
        );
    };
    for (k, batch) in crate::speed::BATCHES.iter().enumerate() {
        let m = format!("updates/s, batch {batch}");
        for b in &r.backends {
            row(
                &m,
                &b.backend,
                spread_cell(&b.updates_per_second[k].spread),
                "updates/s",
            );
        }
        for setting in r.torch.iter().flat_map(|t| &t.settings) {
            row(
                &m,
                &format!("pytorch-{}", setting.mode),
                spread_cell(&setting.updates_per_second[k].spread),
                "updates/s",
            );
        }
        row(
            &m,
            "floor",
            spread_cell(&r.floor_updates_per_second[k].spread),
            "updates/s",
        );
    }
    for b in &r.backends {
        row(
            "actor latency, batch 1",
            &b.backend,
            spread_cell(&b.actor_latency_us),
            "µs",
        );
    }
    for b in &r.backends {
        row(
            "protocol run wall time",
            &b.backend,
            (format!("{:.1}", b.protocol_run_seconds), "one run".into()),
            "s",
        );
    }
    for b in &r.backends {
        row(
            "protocol run / its updates alone",
            &b.backend,
            (
                format!("{:.3}", b.protocol_over_updates),
                format!("{} updates", b.protocol_updates),
            ),
            "ratio",
        );
    }
    let _ = writeln!(
        md,
        "\nSpeed ratios compare medians (for a time, its inverse): above 1 is faster.\n\n\
         ## The core (the same on every backend)\n\n\
         SGM: a square grid of nodes 0.5 apart (each added by `Sgm::consider`, true distances, \
         tau 0.4, MAXDIST 1.0), then candidates uniform over the grid, each redundant. Dijkstra: \
         `Graph::shortest_path` between random node pairs of the same graphs. Env: hooks-far, \
         random actions.\n"
    );
    let _ = writeln!(md, "| measure | size | median | range | unit |");
    let _ = writeln!(md, "|---|---|---|---|---|");
    for a in &r.core.sgm_insert_us {
        let (m, s) = spread_cell(&a.spread);
        let _ = writeln!(
            md,
            "| SGM insertion per candidate | {} nodes | {m} | {s} | µs |",
            a.size
        );
    }
    for a in &r.core.sgm_insert_critic_us {
        let (m, s) = spread_cell(&a.spread);
        let _ = writeln!(
            md,
            "| SGM insertion per candidate, `critic` distance (native) | {} nodes | {m} | {s} | µs |",
            a.size
        );
    }
    for a in &r.core.dijkstra_us {
        let (m, s) = spread_cell(&a.spread);
        let _ = writeln!(
            md,
            "| Dijkstra per plan | {} nodes | {m} | {s} | µs |",
            a.size
        );
    }
    let (m, s) = spread_cell(&r.core.env_steps_per_second);
    let _ = writeln!(md, "| env steps | — | {m} | {s} | steps/s |");
    if !r.learned_protocol.is_empty() {
        let _ = writeln!(
            md,
            "\nThe protocol run on native with a learned distance, each beside a run with \
             `true` at the same time (one per core):\n\n\
             | learned run sets | learned | success | `true` beside it | ratio |\n\
             |---|---|---|---|---|"
        );
        for l in &r.learned_protocol {
            let sets: Vec<String> = l.overrides.iter().map(|o| format!("`{o}`")).collect();
            let _ = writeln!(
                md,
                "| {} | {:.1} s | {:.3} | {:.1} s | {:.2}x |",
                sets.join(" "),
                l.learned_seconds,
                l.learned_success_rate,
                l.true_seconds,
                l.ratio
            );
        }
    }
    let _ = writeln!(md, "\n![speed](plots/speed.svg)");
    std::fs::create_dir_all(out.join("plots"))?;
    plots::bars(
        &out.join("plots/speed.svg"),
        "DDPG updates per second (median, min–max)",
        &speed_panels(r, r.torch.as_ref()),
    )?;
    write(&out.join("report.md"), md.as_bytes())?;
    write(
        &out.join("report.json"),
        serde_json::to_string_pretty(r)?.as_bytes(),
    )?;
    Ok(())
}

fn speed_panels(r: &SpeedReport, torch: Option<&TorchSpeed>) -> Vec<BarPanel> {
    crate::speed::BATCHES
        .iter()
        .enumerate()
        .map(|(k, batch)| {
            let mut bars: Vec<(String, f64, f64, f64)> = r
                .backends
                .iter()
                .map(|b| {
                    let s = &b.updates_per_second[k].spread;
                    (b.backend.clone(), s.median, s.min, s.max)
                })
                .collect();
            for setting in torch.iter().flat_map(|t| &t.settings) {
                let s = &setting.updates_per_second[k].spread;
                bars.push((format!("pytorch-{}", setting.mode), s.median, s.min, s.max));
            }
            let s = &r.floor_updates_per_second[k].spread;
            bars.push(("floor".into(), s.median, s.min, s.max));
            BarPanel {
                title: format!("batch {batch}"),
                unit: "updates/s".into(),
                bars,
            }
        })
        .collect()
}

/// The results suite's report.
#[derive(Debug, Serialize)]
pub struct ResultsReport<'a> {
    pub suite: &'static str,
    pub sources: &'a [PathBuf],
    /// The runs' budget, when this report was made by `results` (not `merge`).
    pub budget: Option<Vec<String>>,
    pub runs: &'a [RunResult],
    pub groups: &'a [Group],
    /// Each backend against the reference backend (native), per protocol, variant and agent.
    pub versus_reference: &'a [VsReference],
    pub failed: Vec<String>,
    pub thesis_source: &'static str,
}

const THESIS_SOURCE: &str = "Tables 6 and 7 of \"Combining Graph-Based Planning and Deep Reinforcement Learning\" (section VII; means over 50 runs), as in SPEC §5";

/// The runs' wall times summed, in all and per backend: the compute a sweep took, however
/// many jobs ran at once.
fn compute_time(runs: &[RunResult]) -> String {
    fn hours<'a>(runs: impl Iterator<Item = &'a RunResult>) -> f64 {
        runs.map(|r| r.wall_seconds).sum::<f64>() / 3600.0
    }
    let mut backends: Vec<&str> = runs.iter().map(|r| r.backend.as_str()).collect();
    backends.sort();
    backends.dedup();
    let per: Vec<String> = backends
        .iter()
        .map(|b| {
            format!(
                "{b} {:.1} h",
                hours(runs.iter().filter(|r| r.backend == *b))
            )
        })
        .collect();
    format!(
        "Compute: the runs' wall times sum to {:.1} h ({}).",
        hours(runs.iter()),
        per.join(", ")
    )
}

/// Which runs the out-of-distribution runs of `protocol` on `backend` continued, per agent,
/// e.g. "Pretraining: H-DDPG runs continue H-DDPG runs; HGB-DDPG runs continue H-DDPG runs."
fn pretraining(runs: &[RunResult], protocol: &str, backend: &str) -> Option<String> {
    let mut pairs: Vec<(&str, &str)> = runs
        .iter()
        .filter(|r| r.protocol == protocol && r.backend == backend)
        .filter_map(|r| Some((r.agent.as_str(), r.pretrained_agent.as_deref()?)))
        .collect();
    pairs.sort();
    pairs.dedup();
    (!pairs.is_empty()).then(|| {
        let parts: Vec<String> = pairs
            .iter()
            .map(|(a, p)| format!("{} runs continue {} runs", agent_title(a), agent_title(p)))
            .collect();
        format!(
            "Pretraining (empty-close, in-distribution protocol): {}.",
            parts.join("; ")
        )
    })
}

/// The "backends side by side" table of one protocol: every backend's mean ± SEM per variant
/// and agent, and each one's Δ against the reference backend. Written when the protocol has
/// the reference and at least one other backend.
fn side_by_side(
    md: &mut String,
    protocol: &str,
    backends: &[&str],
    groups: &[Group],
    versus: &[VsReference],
) {
    let ran = |b: &str| {
        groups
            .iter()
            .any(|g| g.protocol == protocol && g.backend == b)
    };
    let others: Vec<&str> = backends
        .iter()
        .copied()
        .filter(|b| *b != REFERENCE_BACKEND && ran(b))
        .collect();
    if !ran(REFERENCE_BACKEND) || others.is_empty() {
        return;
    }
    let _ = writeln!(
        md,
        "### Backends side by side\n\nMean ± SEM over runs (n); t: the backend against \
         {REFERENCE_BACKEND}, Student's two-sample t with the two groups' variances pooled, \
         (backend − {REFERENCE_BACKEND}) / (s_p sqrt(1/n + 1/n_{REFERENCE_BACKEND})). Each \
         backend's runs are its own: the same seeds do not give the same numbers on different \
         frameworks, so only the distributions can agree, and pooling is the test of that \
         (a 2-run group's own SEM rests on one degree of freedom).\n"
    );
    let mut head = format!("| variant | agent | {REFERENCE_BACKEND} |");
    let mut rule = String::from("|---|---|---|");
    for b in &others {
        let _ = write!(head, " {b} | t |");
        rule.push_str("---|---|");
    }
    let _ = writeln!(md, "{head}\n{rule}");
    let cell = |backend: &str, env: &str, agent: &str| {
        groups
            .iter()
            .find(|g| {
                g.protocol == protocol && g.backend == backend && g.env == env && g.agent == agent
            })
            .map_or("—".to_string(), group_cell)
    };
    for env in crate::thesis::variants() {
        for agent in AGENTS {
            let mut line = format!(
                "| {env} | {} | {} |",
                agent_title(agent),
                cell(REFERENCE_BACKEND, env, agent)
            );
            for b in &others {
                let t = versus
                    .iter()
                    .find(|v| {
                        v.protocol == protocol
                            && v.backend == *b
                            && v.env == env
                            && v.agent == agent
                    })
                    .and_then(|v| v.t);
                let _ = write!(
                    line,
                    " {} | {} |",
                    cell(b, env, agent),
                    t.map_or("—".into(), |t| format!("{t:+.1}"))
                );
            }
            let _ = writeln!(md, "{line}");
        }
    }
    let _ = writeln!(md);
}

/// Writes `report.md`, `report.json` and one plot per (backend, protocol).
pub fn write_results(
    out: &Path,
    sources: &[PathBuf],
    budget: Option<Vec<String>>,
    runs: &[RunResult],
    failed: Vec<String>,
) -> Result<()> {
    let groups = crate::merge::aggregate(runs);
    let versus = crate::merge::versus_reference(&groups);
    std::fs::create_dir_all(out.join("plots"))?;
    let mut md = String::new();
    let _ = writeln!(md, "# hgb-bench results\n");
    let _ = writeln!(
        md,
        "{} runs from {}. Success rate over each run's episodes: mean ± standard error of the \
         mean over runs (n = runs). Thesis (n = {}): {THESIS_SOURCE}. Δ: (ours − thesis) / \
         sqrt(SEM² + thesis SEM²), in standard errors.\n",
        runs.len(),
        sources
            .iter()
            .map(|p| format!("`{}`", p.display()))
            .collect::<Vec<_>>()
            .join(", "),
        crate::thesis::RUNS,
    );
    if let Some(b) = &budget {
        let _ = writeln!(
            md,
            "Budget: {}.\n",
            if b.is_empty() {
                "SPEC §5 (3000 collection episodes, 300 episodes, 200 updates each)".to_string()
            } else {
                format!("SPEC §5 with `{}`", b.join(" "))
            }
        );
    }
    let _ = writeln!(md, "{}\n", compute_time(runs));
    let mut backends: Vec<&str> = groups.iter().map(|g| g.backend.as_str()).collect();
    backends.sort();
    backends.dedup();
    let protocols: Vec<String> = {
        let mut p: Vec<String> = groups.iter().map(|g| g.protocol.clone()).collect();
        p.sort_by_key(|n| Protocol::from_name(n).map_or(9, |p| p as usize));
        p.dedup();
        p
    };
    for protocol in &protocols {
        let title = Protocol::from_name(protocol).map_or(protocol.as_str(), |p| p.title());
        let _ = writeln!(md, "## {title}\n");
        for backend in &backends {
            let here: Vec<&Group> = groups
                .iter()
                .filter(|g| &g.protocol == protocol && g.backend == *backend)
                .collect();
            if here.is_empty() {
                continue;
            }
            let _ = writeln!(md, "### {backend}\n");
            let _ = writeln!(
                md,
                "| variant | H-DDPG | thesis | Δ | HGB-DDPG | thesis | Δ |\n|---|---|---|---|---|---|---|"
            );
            for env in crate::thesis::variants() {
                let mut line = format!("| {env} |");
                for agent in AGENTS {
                    match here.iter().find(|g| g.env == env && g.agent == agent) {
                        Some(g) => {
                            let _ = write!(
                                line,
                                " {} ± {} (n = {}) | {} | {} |",
                                f3(g.mean),
                                g.sem.map_or("—".into(), f3),
                                g.n,
                                match (g.thesis_mean, g.thesis_sem) {
                                    (Some(m), Some(s)) => format!("{m:.2} ± {s:.2}"),
                                    _ => "—".into(),
                                },
                                g.z.map_or("—".into(), |z| format!("{z:+.1}")),
                            );
                        }
                        None => line.push_str(" — | — | — |"),
                    }
                }
                let _ = writeln!(md, "{line}");
            }
            let eps: Vec<usize> = {
                let mut e: Vec<usize> = here.iter().flat_map(|g| g.episodes.clone()).collect();
                e.sort();
                e.dedup();
                e
            };
            let plot = format!("plots/{protocol}-{backend}.svg");
            plots::learning_curves(
                &out.join(&plot),
                &format!(
                    "{protocol}, {backend}: success rate over the last {} episodes, mean ± SEM over runs (orange H-DDPG, blue HGB-DDPG)",
                    crate::merge::CURVE_WINDOW
                ),
                &here,
            )?;
            if let Some(line) = pretraining(runs, protocol, backend) {
                let _ = writeln!(md, "\n{line}");
            }
            let _ = writeln!(
                md,
                "\nEpisodes per run: {}. Learning curves: ![{protocol} {backend}]({plot})\n",
                eps.iter()
                    .map(|e| e.to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
        side_by_side(&mut md, protocol, &backends, &groups, &versus);
    }
    if !failed.is_empty() {
        let _ = writeln!(md, "## Failed jobs\n");
        for f in &failed {
            let _ = writeln!(md, "- {f}");
        }
    }
    let report = ResultsReport {
        suite: "results",
        sources,
        budget,
        runs,
        groups: &groups,
        versus_reference: &versus,
        failed,
        thesis_source: THESIS_SOURCE,
    };
    write(&out.join("report.md"), md.as_bytes())?;
    write(
        &out.join("report.json"),
        serde_json::to_string_pretty(&report)?.as_bytes(),
    )?;
    Ok(())
}
