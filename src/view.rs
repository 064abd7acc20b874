//! `hgb view`: one self-contained HTML page (no network, no CDN) to look inside a run: the
//! env, the graph and the plan in SVG, a slider over the snapshots, edges selected by a click
//! and deleted, and a button that downloads the edited graph as a graph file that
//! `hgb eval --graph` accepts.
//!
//! The page is `view.html` (its script and style inline) with the run's data inserted as
//! JSON: the env (arena, walls, start and goal disks), then one frame per snapshot and one
//! for the final `graph.json` (or `--graph FILE`), each with its graph in the file format,
//! the indices of its edges that cross a wall ([`crate::graph_cmd::wall_crossings`]), and,
//! for snapshots, the trajectory, plan, removed edges and buffer sample.

use std::path::{Path, PathBuf};

use hgb_core::graph::Graph;
use hgb_core::graph_file::GraphFile;
use hgb_envs::{PointEnv, Sampling};
use serde::Serialize;

use crate::error::{Error, Result};
use crate::snapshot::{self, Snapshot};

/// The page, with `__HGB_DATA__` where the data goes.
const TEMPLATE: &str = include_str!("view.html");
const PLACEHOLDER: &str = "__HGB_DATA__";

/// What to show, and where.
#[derive(Debug, Clone)]
pub struct ViewOptions {
    pub run_dir: PathBuf,
    pub out: PathBuf,
    /// A graph file to show (and edit) as the last frame instead of the run's `graph.json`.
    pub graph: Option<PathBuf>,
}

#[derive(Debug, Clone, Serialize)]
struct Disk {
    center: [f64; 2],
    radius: f64,
}

#[derive(Debug, Clone, Serialize)]
struct EnvData {
    name: String,
    width: f64,
    height: f64,
    /// `[x0, y0, x1, y1]`.
    walls: Vec<[f64; 4]>,
    start: Option<Disk>,
    goal: Option<Disk>,
}

#[derive(Debug, Clone, Serialize)]
struct Frame {
    /// What the slider shows.
    label: String,
    /// The file the frame comes from, relative to the run directory when inside it.
    source: String,
    /// The name the edited graph downloads as.
    download: String,
    episode: Option<usize>,
    success: Option<bool>,
    steps: Option<usize>,
    trajectory: Vec<Vec<f32>>,
    goal: Option<Vec<f32>>,
    plan: Vec<usize>,
    removed: Vec<[usize; 2]>,
    buffer: Vec<Vec<f32>>,
    buffer_len: usize,
    graph: GraphFile,
    /// Indices into `graph.edges` of the edges that cross a wall.
    crossing: Vec<usize>,
}

#[derive(Debug, Clone, Serialize)]
struct Page {
    run: String,
    env: EnvData,
    frames: Vec<Frame>,
}

fn env_data(env: &PointEnv) -> EnvData {
    let c = env.config();
    let (start, goal) = match c.sampling {
        Sampling::Disks {
            start_center,
            goal_center,
            radius,
        } => (
            Some(Disk {
                center: start_center,
                radius,
            }),
            Some(Disk {
                center: goal_center,
                radius,
            }),
        ),
        Sampling::Collection { .. } => (None, None),
    };
    EnvData {
        name: c.name.clone(),
        width: c.width,
        height: c.height,
        walls: env
            .walls()
            .iter()
            .map(|w| [w.from.x, w.from.y, w.to.x, w.to.y])
            .collect(),
        start,
        goal,
    }
}

/// The indices of the edges of `graph` (in its file's order) that cross a wall of `env`.
fn crossing(graph: &Graph, env: &PointEnv) -> Result<Vec<usize>> {
    Ok(crate::graph_cmd::wall_crossings(graph, env)?
        .into_iter()
        .enumerate()
        .filter_map(|(i, crosses)| crosses.then_some(i))
        .collect())
}

fn relative(path: &Path, run_dir: &Path) -> String {
    path.strip_prefix(run_dir)
        .unwrap_or(path)
        .display()
        .to_string()
}

/// The page's data for `opts`.
fn page(opts: &ViewOptions) -> Result<Page> {
    let config = crate::eval::run_config(&opts.run_dir)?;
    let env = PointEnv::new(config.run.env_config()?)?;
    let env_name = config.run.env_name().to_string();
    let mut frames = Vec::new();
    for (episode, path) in snapshot::list(&opts.run_dir)? {
        let (snap, graph) = Snapshot::read(&path)?;
        frames.push(Frame {
            label: format!(
                "episode {episode} ({})",
                if snap.success { "success" } else { "failure" }
            ),
            source: relative(&path, &opts.run_dir),
            download: format!("{env_name}-episode-{episode:04}-graph-edited.json"),
            episode: Some(episode),
            success: Some(snap.success),
            steps: Some(snap.steps),
            crossing: crossing(&graph, &env)?,
            // the file as validated, ids and edge order kept
            graph: GraphFile::from_graph(&graph, &snap.graph.env, &snap.graph.distance),
            trajectory: snap.trajectory,
            goal: Some(snap.goal),
            plan: snap.plan,
            removed: snap.removed,
            buffer: snap.buffer,
            buffer_len: snap.buffer_len,
        });
    }
    let last = match &opts.graph {
        Some(path) => Some(path.clone()),
        None => Some(opts.run_dir.join("graph.json")).filter(|p| p.exists()),
    };
    if let Some(path) = last {
        let loaded = crate::graph_cmd::read(&path)?;
        let stem = path
            .file_stem()
            .map_or_else(|| "graph".to_string(), |s| s.to_string_lossy().into_owned());
        frames.push(Frame {
            label: format!("final: {}", relative(&path, &opts.run_dir)),
            source: relative(&path, &opts.run_dir),
            download: format!("{stem}-edited.json"),
            episode: None,
            success: None,
            steps: None,
            crossing: crossing(&loaded.graph, &env)?,
            graph: loaded.file_of(&loaded.graph),
            trajectory: Vec::new(),
            goal: None,
            plan: Vec::new(),
            removed: Vec::new(),
            buffer: Vec::new(),
            buffer_len: 0,
        });
    }
    if frames.is_empty() {
        return Err(Error::Run {
            path: opts.run_dir.clone(),
            reason: "nothing to show: no snapshots and no graph.json".into(),
        });
    }
    Ok(Page {
        run: opts.run_dir.display().to_string(),
        env: env_data(&env),
        frames,
    })
}

fn to_html(page: &Page) -> Result<String> {
    let data = serde_json::to_string(page).map_err(|e| Error::Config(e.to_string()))?;
    // inside <script type="application/json">: no `</script>`, no HTML parsing surprises
    let data = data
        .replace('<', "\\u003c")
        .replace('>', "\\u003e")
        .replace('&', "\\u0026");
    Ok(TEMPLATE.replacen(PLACEHOLDER, &data, 1))
}

/// The HTML text of the page for `opts`.
pub fn html(opts: &ViewOptions) -> Result<String> {
    to_html(&page(opts)?)
}

/// Writes the page to `opts.out`, atomically; returns the number of frames (snapshots and
/// the final graph).
pub fn view(opts: &ViewOptions) -> Result<usize> {
    let page = page(opts)?;
    crate::run_dir::write_atomic(&opts.out, to_html(&page)?.as_bytes())?;
    Ok(page.frames.len())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_template_has_one_placeholder_and_loads_nothing_from_the_network() {
        assert_eq!(TEMPLATE.matches(PLACEHOLDER).count(), 1);
        for needle in [
            "<link",
            "src=\"http",
            "src='http",
            "@import",
            "url(http",
            "fetch(",
        ] {
            assert!(!TEMPLATE.contains(needle), "the page refers to {needle}");
        }
    }
}
