//! `hgb-bench compare LABEL=DIR...`: sweeps run with different configs side by side, one
//! column per sweep (the runs found under its directory, as `merge` finds them), each
//! tested against the first column. The results report's tables that set the learned
//! distances beside the true one come from it.

use std::fmt::Write;
use std::path::PathBuf;

use anyhow::{Result, bail};

use crate::jobs::{AGENTS, Budget, Protocol, agent_title};
use crate::merge::Group;
use crate::report::{f3, group_cell};
use crate::stats::z_difference;

/// One column: the groups of one sweep.
pub struct Column {
    pub label: String,
    pub dir: PathBuf,
    pub groups: Vec<Group>,
}

/// Reads `LABEL=DIR`.
pub fn parse_column(spec: &str) -> Result<(String, PathBuf)> {
    match spec.split_once('=') {
        Some((label, dir)) if !label.is_empty() && !dir.is_empty() => {
            Ok((label.to_string(), PathBuf::from(dir)))
        }
        _ => bail!("`{spec}` is not LABEL=DIR (say `true=bench-suite/results`)"),
    }
}

/// The part of a sweep's `suite.json` that is its budget, not its config: the values it gives
/// the fields [`Budget::quick`] sets (episodes, collection, updates, rebuilds; absent: the
/// SPEC's), `experiment.max_env_steps`, and the OOD runs' episodes. Columns are compared for
/// their configs (`distance.kind=critic` against the default, say); a difference of budget
/// would be compared as if it were one.
pub fn budget_of(suite: &serde_json::Value) -> Vec<(String, String)> {
    let keys: Vec<String> = Budget::quick()
        .overrides
        .iter()
        .filter_map(|o| o.split_once('=').map(|(k, _)| k.to_string()))
        .chain(["experiment.max_env_steps".to_string()])
        .collect();
    let given = suite["overrides"].as_array().cloned().unwrap_or_default();
    let mut budget: Vec<(String, String)> = keys
        .iter()
        .map(|k| {
            let value = given
                .iter()
                .filter_map(|o| o.as_str()?.split_once('='))
                .filter(|(key, _)| key.trim() == k)
                .map(|(_, v)| v.trim().to_string())
                .next_back()
                .unwrap_or_else(|| "(the SPEC's)".into());
            (k.clone(), value)
        })
        .collect();
    budget.push(("ood_episodes".into(), suite["ood_episodes"].to_string()));
    budget
}

/// Refuses columns whose sweeps ran with different budgets ([`budget_of`] of their
/// `suite.json`, given as `(label, suite)`; a column without one is not checked).
pub fn check_budgets(suites: &[(String, Option<serde_json::Value>)]) -> Result<()> {
    let mut first: Option<(&str, Vec<(String, String)>)> = None;
    for (label, suite) in suites {
        let Some(suite) = suite else { continue };
        let budget = budget_of(suite);
        match &first {
            None => first = Some((label, budget)),
            Some((first_label, want)) => {
                if let Some(((key, a), (_, b))) =
                    want.iter().zip(&budget).find(|((_, a), (_, b))| a != b)
                {
                    bail!(
                        "{first_label} and {label} ran with different budgets ({key}: {a} and \
                         {b}); compare sweeps of one budget"
                    );
                }
            }
        }
    }
    Ok(())
}

/// The markdown table of `protocol` on `backend`: a row per variant and agent that some
/// column has, then per agent the mean over the nine variants of each column that has all
/// nine with as many runs each (a sweep part-way through has none); after each column but
/// the first, Welch's t of it against the first.
pub fn table(protocol: &str, backend: &str, columns: &[Column]) -> String {
    fn group<'a>(c: &'a Column, key: [&str; 4]) -> Option<&'a Group> {
        let [protocol, backend, env, agent] = key;
        c.groups.iter().find(|g| {
            g.protocol == protocol && g.backend == backend && g.env == env && g.agent == agent
        })
    }
    let title = Protocol::from_name(protocol).map_or(protocol, |p| p.title());
    let first = &columns[0].label;
    let mut md = format!(
        "{title}, {backend}. Success rate over each run's episodes: mean ± SEM over runs (n). \
         t: the column against `{first}`, Welch's (a − b) / sqrt(SEM_a² + SEM_b²).\n\n"
    );
    for c in columns {
        let _ = writeln!(md, "- `{}`: `{}`", c.label, c.dir.display());
    }
    let mut head = format!("\n| variant | agent | `{first}` |");
    let mut rule = String::from("|---|---|---|");
    for c in &columns[1..] {
        let _ = write!(head, " `{}` | t |", c.label);
        rule.push_str("---|---|");
    }
    let _ = writeln!(md, "{head}\n{rule}");
    for agent in AGENTS {
        let mut any = false;
        for env in crate::thesis::variants() {
            let cells: Vec<Option<&Group>> = columns
                .iter()
                .map(|c| group(c, [protocol, backend, env, agent]))
                .collect();
            if cells.iter().all(Option::is_none) {
                continue;
            }
            any = true;
            let cell = |g: Option<&Group>| g.map_or("—".to_string(), group_cell);
            let mut line = format!("| {env} | {} | {} |", agent_title(agent), cell(cells[0]));
            for g in &cells[1..] {
                let t = g
                    .zip(cells[0])
                    .and_then(|(g, r)| z_difference(g.mean, g.sem, r.mean, r.sem?));
                let _ = write!(
                    line,
                    " {} | {} |",
                    cell(*g),
                    t.map_or("—".into(), |t| format!("{t:+.1}"))
                );
            }
            let _ = writeln!(md, "{line}");
        }
        if !any {
            continue;
        }
        let mean = |c: &Column| {
            let groups: Option<Vec<&Group>> = crate::thesis::variants()
                .map(|env| group(c, [protocol, backend, env, agent]))
                .collect();
            match groups {
                Some(g) if g.iter().all(|x| x.n == g[0].n) => {
                    f3(g.iter().map(|x| x.mean).sum::<f64>() / g.len() as f64)
                }
                _ => "—".to_string(),
            }
        };
        let mut line = format!(
            "| mean of the nine | {} | {} |",
            agent_title(agent),
            mean(&columns[0])
        );
        for c in &columns[1..] {
            let _ = write!(line, " {} | |", mean(c));
        }
        let _ = writeln!(md, "{line}");
    }
    md
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::merge::{RunResult, aggregate};

    fn run(env: &str, agent: &str, seed: u64, rate: f64) -> RunResult {
        RunResult {
            backend: "native".into(),
            protocol: "indist".into(),
            env: env.into(),
            agent: agent.into(),
            seed,
            episodes: 1,
            success_rate: rate,
            success_rate_last_50: rate,
            wall_seconds: 1.0,
            pretrained_agent: None,
            dir: PathBuf::new(),
            successes: vec![rate],
        }
    }

    fn column(label: &str, runs: &[RunResult]) -> Column {
        Column {
            label: label.into(),
            dir: PathBuf::from(format!("d/{label}")),
            groups: aggregate(runs),
        }
    }

    #[test]
    fn columns_of_different_budgets_are_refused_and_different_configs_are_not() {
        let suite = |overrides: &[&str], ood: usize| serde_json::json!({ "overrides": overrides, "ood_episodes": ood });
        let quick: Vec<String> = Budget::quick().overrides;
        let quick: Vec<&str> = quick.iter().map(String::as_str).collect();
        let critic = [&quick[..], &["distance.kind=critic"]].concat();
        let ok = [
            ("true".to_string(), Some(suite(&quick, 12))),
            ("critic".to_string(), Some(suite(&critic, 12))),
            ("unrecorded".to_string(), None),
        ];
        check_budgets(&ok).unwrap();
        let err = check_budgets(&[
            ("quick".to_string(), Some(suite(&quick, 12))),
            ("full".to_string(), Some(suite(&[], 300))),
        ])
        .unwrap_err()
        .to_string();
        assert!(
            err.contains("quick and full") && err.contains("experiment.collect_episodes: 100"),
            "{err}"
        );
        // the OOD runs' length is budget too
        let err = check_budgets(&[
            ("a".to_string(), Some(suite(&[], 300))),
            ("b".to_string(), Some(suite(&[], 100))),
        ])
        .unwrap_err()
        .to_string();
        assert!(err.contains("ood_episodes: 300 and 100"), "{err}");
    }

    #[test]
    fn columns_side_by_side_with_welch_t_and_the_mean_of_complete_columns() {
        assert_eq!(
            parse_column("true=bench-suite/results").unwrap(),
            ("true".into(), PathBuf::from("bench-suite/results"))
        );
        for bad in ["bench-suite/results", "=dir", "label="] {
            assert!(parse_column(bad).is_err(), "{bad}");
        }
        // the first column: HGB-DDPG on all nine variants, 0.5 ± 0.1 (n = 2) on each
        let all: Vec<RunResult> = crate::thesis::variants()
            .flat_map(|env| [run(env, "hgb", 0, 0.4), run(env, "hgb", 1, 0.6)])
            .collect();
        // the second: oneline-far only, 0.8 ± 0.2 (n = 2): t = 0.3 / sqrt(0.04 + 0.01)
        let one = [
            run("oneline-far", "hgb", 0, 0.6),
            run("oneline-far", "hgb", 1, 1.0),
        ];
        let md = table("indist", "native", &[column("a", &all), column("b", &one)]);
        let row = |start: &str| {
            md.lines()
                .find(|l| l.starts_with(start))
                .unwrap_or_else(|| panic!("no row {start} in\n{md}"))
                .to_string()
        };
        assert_eq!(
            row("| oneline-far |"),
            "| oneline-far | HGB-DDPG | 0.500 ± 0.100 (2) | 0.800 ± 0.200 (2) | +1.3 |"
        );
        assert_eq!(
            row("| hooks-far |"),
            "| hooks-far | HGB-DDPG | 0.500 ± 0.100 (2) | — | — |"
        );
        // b lacks eight variants: no mean; no H-DDPG rows, since no column has one
        assert_eq!(
            row("| mean of the nine |"),
            "| mean of the nine | HGB-DDPG | 0.500 | — | |"
        );
        assert!(!md.contains("H-DDPG |"), "{md}");
        assert!(md.contains("- `b`: `d/b`"), "{md}");
        // nine variants, but one with a third run: a sweep part-way through, no mean either
        let mut more = all.clone();
        more.push(run("hooks-far", "hgb", 2, 0.5));
        let md = table("indist", "native", &[column("a", &more), column("b", &all)]);
        assert!(
            md.contains("| mean of the nine | HGB-DDPG | — | 0.500 | |"),
            "{md}"
        );
    }
}
