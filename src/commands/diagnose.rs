//! `hgb diagnose RUN...`: where a run's episodes fail, measured from its snapshots.
//!
//! For every snapshot of a run (`hgb train --snapshot-every 1` gives one per episode), one
//! row of `RUN/diagnostics.csv`: the graph's size, its edges through walls and the share of
//! the arena it covers beside the share the replay buffer covers; whether the first planning
//! attempt found a node near the start and near the goal, the plan's length and its edges
//! through walls, the waypoints reached and the edges cleanup removed; and how far, around
//! the walls, the episode ended from its goal. Over all the runs named, a table of the means
//! per window of episodes, and with `--plot` the shares over the episodes as an SVG.
//!
//! Coverage is measured on a grid of `--cell`-sided cells over the arena: a cell is covered
//! when its centre is within `--radius` (euclidean, the SPEC's `close_enough`) of a node, or
//! of a state of the snapshot's sample of the replay buffer (at most
//! [`crate::picture::snapshot::MAX_BUFFER_STATES`] states, an even stride: the picture of the buffer
//! at that density).

use std::fmt;
use std::path::{Path, PathBuf};

use hgb_core::graph::{Graph, NodeIndex};
use hgb_envs::PointEnv;
use hgb_envs::geometry::Point;
use plotters::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::picture::render::{fail, register_font};
use crate::picture::snapshot::{self, Snapshot};
use crate::run::dir::csv_error;

/// What to diagnose.
#[derive(Debug, Clone, clap::Args)]
pub struct DiagnoseOptions {
    /// Run directories with snapshots (all of the same env, for the table to mean anything).
    #[arg(required = true)]
    pub run_dirs: Vec<PathBuf>,
    /// Side of a coverage cell, in arena units.
    #[arg(long, default_value_t = 0.25)]
    pub cell: f64,
    /// Radius within which a node or a buffer state covers a cell's centre.
    #[arg(long, default_value_t = 0.5)]
    pub radius: f64,
    /// Episodes per row of the table.
    #[arg(long, default_value_t = 50)]
    pub window: usize,
    /// Draw the shares (success, plan made, goal found, coverage) per window into this SVG.
    #[arg(long, value_name = "FILE.svg")]
    pub plot: Option<PathBuf>,
}

/// One row of `diagnostics.csv`: one snapshot's episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    pub episode: usize,
    pub success: u8,
    pub steps: usize,
    /// The graph after the episode.
    pub nodes: usize,
    pub edges: usize,
    /// Edges whose straight segment meets an interior wall.
    pub wall_edges: usize,
    /// Share of the grid's cells covered by the graph's nodes.
    pub graph_coverage: f64,
    /// Share of the grid's cells covered by the replay buffer's states.
    pub buffer_coverage: f64,
    /// 1 when the first planning attempt found a node within `close_enough` of the start
    /// (empty: no attempt, or a snapshot older than the field).
    pub start_found: Option<u8>,
    /// The same for the goal.
    pub goal_found: Option<u8>,
    /// 1 when the episode made a plan.
    pub planned: u8,
    /// The first plan's waypoints, start node included (0 without a plan).
    pub plan_waypoints: usize,
    /// The first plan's edges whose segment meets an interior wall.
    pub plan_wall_edges: usize,
    pub waypoints_reached: usize,
    pub removed_edges: usize,
    /// The shortest length around the walls from the start to the goal, and from the
    /// episode's last state to the goal.
    pub start_to_goal: f64,
    pub end_to_goal: f64,
}

/// A grid of cells over the arena, each covered or not.
struct Coverage {
    cols: usize,
    rows: usize,
    cell: f64,
    covered: Vec<bool>,
}

impl Coverage {
    fn new(env: &PointEnv, cell: f64) -> Self {
        let arena = env.arena();
        let cols = (arena.width / cell).ceil().max(1.0) as usize;
        let rows = (arena.height / cell).ceil().max(1.0) as usize;
        Coverage {
            cols,
            rows,
            cell,
            covered: vec![false; cols * rows],
        }
    }

    /// Marks every cell whose centre is within `radius` of `p`.
    fn cover(&mut self, p: Point, radius: f64) {
        let span = |c: f64, n: usize| {
            let lo = ((c - radius) / self.cell - 0.5).ceil().max(0.0) as usize;
            let hi = (((c + radius) / self.cell - 0.5).floor().max(-1.0) + 1.0) as usize;
            lo..hi.min(n)
        };
        for j in span(p.y, self.rows) {
            for i in span(p.x, self.cols) {
                let centre = Point::new((i as f64 + 0.5) * self.cell, (j as f64 + 0.5) * self.cell);
                if centre.distance(p) <= radius {
                    self.covered[j * self.cols + i] = true;
                }
            }
        }
    }

    fn share(&self) -> f64 {
        self.covered.iter().filter(|&&c| c).count() as f64 / self.covered.len() as f64
    }
}

/// The share of `env`'s grid covered by `states` ([`DiagnoseOptions`]).
fn coverage<'a>(
    env: &PointEnv,
    states: impl IntoIterator<Item = &'a [f32]>,
    cell: f64,
    radius: f64,
) -> f64 {
    let mut grid = Coverage::new(env, cell);
    for s in states {
        if let Some(p) = Point::from_f32_slice(s) {
            grid.cover(p, radius);
        }
    }
    grid.share()
}

fn point_of(s: &[f32], what: &str, path: &Path) -> Result<Point> {
    Point::from_f32_slice(s).ok_or_else(|| Error::Snapshot {
        path: path.to_path_buf(),
        reason: format!("{what} is not a PointEnv state (x, y)"),
        source: None,
    })
}

fn node_point(graph: &Graph, id: usize, path: &Path) -> Result<Point> {
    let state = graph.state(NodeIndex::new(id)).unwrap_or_default();
    point_of(state, &format!("node {id}"), path)
}

/// The row of one snapshot of a run on `env`.
pub fn row(
    env: &PointEnv,
    snap: &Snapshot,
    graph: &Graph,
    path: &Path,
    opts: &DiagnoseOptions,
) -> Result<Row> {
    let crosses = |a: usize, b: usize| -> Result<bool> {
        Ok(env.crosses_wall(node_point(graph, a, path)?, node_point(graph, b, path)?))
    };
    let mut wall_edges = 0;
    for (a, b, _) in graph.edges() {
        wall_edges += crosses(a.index(), b.index())? as usize;
    }
    let mut plan_wall_edges = 0;
    for w in snap.plan.windows(2) {
        plan_wall_edges += crosses(w[0], w[1])? as usize;
    }
    let goal = point_of(&snap.goal, "the goal", path)?;
    let (first, last) = match (snap.trajectory.first(), snap.trajectory.last()) {
        (Some(a), Some(b)) => (a, b),
        _ => {
            return Err(Error::Snapshot {
                path: path.to_path_buf(),
                reason: "its trajectory is empty".into(),
                source: None,
            });
        }
    };
    let geodesic = |s: &[f32]| -> Result<f64> {
        Ok(env.geodesic_length(point_of(s, "a state of the trajectory", path)?, goal))
    };
    let found = |i: usize| snap.ends.map(|e| e[i].is_some() as u8);
    Ok(Row {
        episode: snap.episode,
        success: snap.success as u8,
        steps: snap.steps,
        nodes: graph.node_count(),
        edges: graph.edge_count(),
        wall_edges,
        graph_coverage: coverage(env, graph.nodes().map(|(_, s)| s), opts.cell, opts.radius),
        buffer_coverage: coverage(
            env,
            snap.buffer.iter().map(Vec::as_slice),
            opts.cell,
            opts.radius,
        ),
        start_found: found(0),
        goal_found: found(1),
        planned: !snap.plan.is_empty() as u8,
        plan_waypoints: snap.plan.len(),
        plan_wall_edges,
        waypoints_reached: snap.waypoints_reached,
        removed_edges: snap.removed.len(),
        start_to_goal: geodesic(first)?,
        end_to_goal: geodesic(last)?,
    })
}

/// The rows of every snapshot of the run in `dir`, written to `dir/diagnostics.csv`.
pub fn diagnose_run(dir: &Path, opts: &DiagnoseOptions) -> Result<Vec<Row>> {
    let (_, env) = crate::run::dir::read_env(dir)?;
    let snapshots = snapshot::list(dir)?;
    if snapshots.is_empty() {
        return Err(Error::Run {
            path: dir.to_path_buf(),
            reason: "no snapshots to diagnose: train it with --snapshot-every 1".into(),
        });
    }
    let mut rows = Vec::with_capacity(snapshots.len());
    for (_, path) in &snapshots {
        let (snap, graph) = Snapshot::read(path)?;
        rows.push(row(&env, &snap, &graph, path, opts)?);
    }
    let path = dir.join("diagnostics.csv");
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in &rows {
        w.serialize(r).map_err(|e| csv_error(&path, e))?;
    }
    let bytes = w.into_inner().map_err(|e| Error::Io {
        path: path.clone(),
        source: e.into_error(),
    })?;
    crate::run::dir::write_atomic(&path, &bytes)?;
    Ok(rows)
}

/// The means over the runs' rows of one window of episodes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Window {
    /// The first and last episode of the window.
    pub episodes: (usize, usize),
    /// Rows in the window, over all runs.
    pub rows: usize,
    pub success: f64,
    pub planned: f64,
    /// Over the rows that record it (`None` when none does).
    pub start_found: Option<f64>,
    pub goal_found: Option<f64>,
    /// Over the rows with a plan (`None` when none has one).
    pub plan_waypoints: Option<f64>,
    pub plan_wall_edges: Option<f64>,
    pub waypoints_reached: f64,
    pub removed_edges: f64,
    pub nodes: f64,
    pub edges: f64,
    /// Wall-crossing edges as a share of the edges.
    pub wall_edge_share: f64,
    pub graph_coverage: f64,
    pub buffer_coverage: f64,
    pub end_to_goal: f64,
}

fn mean(values: impl Iterator<Item = f64>) -> Option<f64> {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    (n > 0).then(|| sum / n as f64)
}

/// The rows of all runs in windows of `window` episodes, each with its means.
pub fn windows(runs: &[Vec<Row>], window: usize) -> Vec<Window> {
    let window = window.max(1);
    let last = runs.iter().flatten().map(|r| r.episode).max();
    let Some(last) = last else {
        return Vec::new();
    };
    (0..=last / window)
        .filter_map(|k| {
            let (lo, hi) = (k * window, (k + 1) * window - 1);
            let rows: Vec<&Row> = runs
                .iter()
                .flatten()
                .filter(|r| (lo..=hi).contains(&r.episode))
                .collect();
            let of = |f: fn(&Row) -> f64| mean(rows.iter().map(|r| f(r)));
            let planned: Vec<&&Row> = rows.iter().filter(|r| r.planned == 1).collect();
            let of_planned = |f: fn(&Row) -> f64| mean(planned.iter().map(|r| f(r)));
            let edges: usize = rows.iter().map(|r| r.edges).sum();
            let wall: usize = rows.iter().map(|r| r.wall_edges).sum();
            Some(Window {
                episodes: (lo, hi.min(last)),
                rows: rows.len(),
                success: of(|r| r.success as f64)?,
                planned: of(|r| r.planned as f64)?,
                start_found: mean(rows.iter().filter_map(|r| r.start_found.map(f64::from))),
                goal_found: mean(rows.iter().filter_map(|r| r.goal_found.map(f64::from))),
                plan_waypoints: of_planned(|r| r.plan_waypoints as f64),
                plan_wall_edges: of_planned(|r| r.plan_wall_edges as f64),
                waypoints_reached: of(|r| r.waypoints_reached as f64)?,
                removed_edges: of(|r| r.removed_edges as f64)?,
                nodes: of(|r| r.nodes as f64)?,
                edges: of(|r| r.edges as f64)?,
                wall_edge_share: if edges == 0 {
                    0.0
                } else {
                    wall as f64 / edges as f64
                },
                graph_coverage: of(|r| r.graph_coverage)?,
                buffer_coverage: of(|r| r.buffer_coverage)?,
                end_to_goal: of(|r| r.end_to_goal)?,
            })
        })
        .collect()
}

/// What `hgb diagnose` found: the windows over all runs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    pub runs: usize,
    pub windows: Vec<Window>,
}

impl fmt::Display for Report {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let opt = |v: Option<f64>, digits: usize| {
            v.map_or_else(|| "-".to_string(), |v| format!("{v:.digits$}"))
        };
        writeln!(
            f,
            "Means over {} run(s), per window of episodes:",
            self.runs
        )?;
        writeln!(f)?;
        writeln!(
            f,
            "| episodes | success | plan made | start found | goal found | plan waypoints | \
             plan wall edges | waypoints reached | edges removed | nodes | edges | wall edges \
             | graph coverage | buffer coverage | end to goal |"
        )?;
        writeln!(f, "|{}", "---|".repeat(15))?;
        for w in &self.windows {
            writeln!(
                f,
                "| {}-{} | {:.3} | {:.3} | {} | {} | {} | {} | {:.2} | {:.2} | {:.0} | {:.0} | \
                 {:.3} | {:.3} | {:.3} | {:.2} |",
                w.episodes.0,
                w.episodes.1,
                w.success,
                w.planned,
                opt(w.start_found, 3),
                opt(w.goal_found, 3),
                opt(w.plan_waypoints, 1),
                opt(w.plan_wall_edges, 2),
                w.waypoints_reached,
                w.removed_edges,
                w.nodes,
                w.edges,
                w.wall_edge_share,
                w.graph_coverage,
                w.buffer_coverage,
                w.end_to_goal,
            )?;
        }
        Ok(())
    }
}

/// Diagnoses every run of `opts` (each run's `diagnostics.csv`), and draws the plot.
pub fn diagnose(opts: &DiagnoseOptions) -> Result<Report> {
    if !(opts.cell > 0.0 && opts.cell.is_finite() && opts.radius >= 0.0 && opts.radius.is_finite())
    {
        return Err(Error::Config(format!(
            "--cell must be positive and --radius not negative, both finite (got {} and {})",
            opts.cell, opts.radius
        )));
    }
    let runs = opts
        .run_dirs
        .iter()
        .map(|dir| diagnose_run(dir, opts))
        .collect::<Result<Vec<_>>>()?;
    let report = Report {
        runs: runs.len(),
        windows: windows(&runs, opts.window),
    };
    if let Some(path) = &opts.plot {
        crate::run::dir::write_atomic(path, plot(&report.windows)?.as_bytes())?;
    }
    Ok(report)
}

/// One share of a window, `None` where the window has no value.
type Share = fn(&Window) -> Option<f64>;

/// The shares per window, one line each, as SVG text.
pub fn plot(windows: &[Window]) -> Result<String> {
    register_font()?;
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, (900, 500)).into_drawing_area();
        root.fill(&WHITE).map_err(fail)?;
        let end = windows.last().map_or(1, |w| w.episodes.1 + 1) as f64;
        let mut chart = ChartBuilder::on(&root)
            .caption("per window of episodes", ("sans-serif", 18).into_font())
            .margin(12)
            .x_label_area_size(32)
            .y_label_area_size(44)
            .build_cartesian_2d(0f64..end, 0f64..1.0)
            .map_err(fail)?;
        chart
            .configure_mesh()
            .x_desc("episode")
            .y_desc("share")
            .draw()
            .map_err(fail)?;
        let series: [(&str, RGBColor, Share); 5] = [
            ("success", RGBColor(31, 119, 180), |w| Some(w.success)),
            ("plan made", RGBColor(255, 127, 14), |w| Some(w.planned)),
            ("goal found", RGBColor(44, 160, 44), |w| w.goal_found),
            ("graph coverage", RGBColor(214, 39, 40), |w| {
                Some(w.graph_coverage)
            }),
            ("buffer coverage", RGBColor(148, 103, 189), |w| {
                Some(w.buffer_coverage)
            }),
        ];
        for (name, colour, value) in series {
            let points: Vec<(f64, f64)> = windows
                .iter()
                .filter_map(|w| {
                    let mid = (w.episodes.0 + w.episodes.1) as f64 / 2.0;
                    value(w).map(|v| (mid, v))
                })
                .collect();
            chart
                .draw_series(std::iter::once(PathElement::new(
                    points,
                    colour.stroke_width(2),
                )))
                .map_err(fail)?
                .label(name)
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], colour));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::MiddleLeft)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(fail)?;
        root.present().map_err(fail)?;
    }
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn opts() -> DiagnoseOptions {
        DiagnoseOptions {
            run_dirs: vec![],
            cell: 1.0,
            radius: 0.5,
            window: 2,
            plot: None,
        }
    }

    #[test]
    fn coverage_counts_the_cells_whose_centre_is_within_the_radius() {
        // empty-far's arena is 10 x 10 (see hgb envs): 100 unit cells
        let env = PointEnv::variant("empty-far").unwrap();
        assert_eq!(env.arena().width, 10.0);
        // (0.5, 0.5) is the centre of the first cell: with radius 0.5 only it
        assert_eq!(coverage(&env, [[0.5f32, 0.5].as_slice()], 1.0, 0.5), 0.01);
        // (1, 1) is 0.707 from four centres: with 0.75 all four, with 0.7 none
        assert_eq!(coverage(&env, [[1.0f32, 1.0].as_slice()], 1.0, 0.75), 0.04);
        assert_eq!(coverage(&env, [[1.0f32, 1.0].as_slice()], 1.0, 0.7), 0.0);
        // a radius over the whole arena covers it all, from a corner too
        assert_eq!(coverage(&env, [[0.0f32, 0.0].as_slice()], 1.0, 15.0), 1.0);
        // the same cell twice counts once; states outside the arena cover what they reach
        let twice = [[0.5f32, 0.5].as_slice(), [0.5, 0.6].as_slice()];
        assert_eq!(coverage(&env, twice, 1.0, 0.3), 0.01);
        assert_eq!(coverage(&env, [[-0.4f32, 0.5].as_slice()], 1.0, 1.0), 0.01);
    }

    fn snapshot(graph: &Graph, plan: Vec<usize>, ends: Option<[Option<usize>; 2]>) -> Snapshot {
        Snapshot {
            episode: 3,
            env: "oneline-far".into(),
            success: false,
            steps: 2,
            goal: vec![5.0, 9.0],
            trajectory: vec![vec![5.0, 1.0], vec![5.0, 2.0], vec![9.0, 5.0]],
            plan,
            removed: vec![[0, 1]],
            ends,
            waypoints_reached: 1,
            buffer_len: 2,
            buffer: vec![vec![5.5, 1.5], vec![5.5, 1.6]],
            graph: hgb_core::graph_file::GraphFile::from_graph(
                graph,
                "oneline-far",
                hgb_core::distance::DistanceKind::True,
            ),
        }
    }

    #[test]
    fn a_row_counts_the_wall_edges_of_the_graph_and_of_the_plan() {
        // oneline's wall runs from (0, 5) to (8, 5); every node at a cell's centre
        let env = PointEnv::variant("oneline-far").unwrap();
        let mut g = Graph::new();
        let ids: Vec<_> = [[5.5, 4.5], [5.5, 5.5], [6.5, 5.5]]
            .map(|s| g.add_node(s.to_vec()))
            .into();
        for (a, b) in [(0, 1), (1, 0), (1, 2), (2, 1)] {
            g.set_edge(ids[a], ids[b], 1.0).unwrap();
        }
        let snap = snapshot(&g, vec![0, 1, 2], Some([Some(0), None]));
        let r = row(&env, &snap, &g, Path::new("s.json"), &opts()).unwrap();
        assert_eq!((r.nodes, r.edges, r.wall_edges), (3, 4, 2));
        assert_eq!((r.planned, r.plan_waypoints, r.plan_wall_edges), (1, 3, 1));
        assert_eq!((r.start_found, r.goal_found), (Some(1), Some(0)));
        assert_eq!((r.waypoints_reached, r.removed_edges), (1, 1));
        // three nodes in three cells, the buffer's two states in one
        assert_eq!(r.graph_coverage, 0.03);
        assert_eq!(r.buffer_coverage, 0.01);
        // the start goes round the wall's free end at (8, 5): 5 + 5; the last state, past
        // it, sees the goal
        assert!((r.start_to_goal - 10.0).abs() < 1e-9, "{}", r.start_to_goal);
        assert!(
            (r.end_to_goal - 32f64.sqrt()).abs() < 1e-9,
            "{}",
            r.end_to_goal
        );
        // no attempt recorded: empty
        let r = row(
            &env,
            &snapshot(&g, vec![], None),
            &g,
            Path::new("s"),
            &opts(),
        )
        .unwrap();
        assert_eq!((r.start_found, r.planned, r.plan_wall_edges), (None, 0, 0));
    }

    fn plain(episode: usize, success: u8, planned: u8, goal_found: Option<u8>) -> Row {
        Row {
            episode,
            success,
            steps: 10,
            nodes: 4,
            edges: 10,
            wall_edges: episode,
            graph_coverage: 0.5,
            buffer_coverage: 0.25,
            start_found: Some(1),
            goal_found,
            planned,
            plan_waypoints: 2 + planned as usize,
            plan_wall_edges: 0,
            waypoints_reached: 1,
            removed_edges: 0,
            start_to_goal: 5.0,
            end_to_goal: 1.0,
        }
    }

    #[test]
    fn windows_mean_over_runs_and_over_the_rows_that_record_a_value() {
        let a = vec![
            plain(0, 1, 1, Some(1)),
            plain(1, 0, 0, Some(0)),
            plain(2, 0, 1, None),
        ];
        let b = vec![plain(0, 1, 1, Some(1)), plain(1, 1, 1, Some(1))];
        let w = windows(&[a, b], 2);
        assert_eq!(w.len(), 2);
        assert_eq!((w[0].episodes, w[0].rows), ((0, 1), 4));
        assert_eq!((w[0].success, w[0].planned), (0.75, 0.75));
        assert_eq!(w[0].goal_found, Some(0.75));
        // plan length over the three planned rows only
        assert_eq!(w[0].plan_waypoints, Some(3.0));
        // wall edges 0 + 1 + 0 + 1 of 40
        assert_eq!(w[0].wall_edge_share, 0.05);
        assert_eq!((w[1].episodes, w[1].rows), ((2, 2), 1));
        assert_eq!(w[1].goal_found, None);
        let text = Report {
            runs: 2,
            windows: w.clone(),
        }
        .to_string();
        assert!(
            text.contains("| 0-1 | 0.750 | 0.750 | 1.000 | 0.750 | 3.0 |"),
            "{text}"
        );
        assert!(text.contains("| 2-2 |") && text.contains("| - |"), "{text}");
        let svg = plot(&w).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("buffer coverage"));
    }
}
