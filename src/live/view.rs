//! `hgb view`: one self-contained HTML page (no network, no CDN) to look inside a run: the
//! env, the graph and the plan in SVG, a slider over the snapshots, edges selected by a click
//! and deleted, and a button that downloads the edited graph as a graph file that
//! `hgb eval --graph` accepts.
//!
//! The page is `view.html` (its script and style inline) with the run's data inserted as
//! JSON: the env (arena, walls, start and goal disks), then one frame per snapshot and one
//! for the final `graph.json` (or `--graph FILE`), each with its graph in the file format,
//! the indices of its edges that cross a wall ([`crate::commands::graph::wall_crossings`]), and,
//! for snapshots, the trajectory, plan, removed edges and buffer sample. The env and the
//! colours of start and goal are [`crate::picture::env`]'s, as in `hgb render`.

use std::path::{Path, PathBuf};

use hgb_core::experiment::EpisodeRecord;
use hgb_core::graph::Graph;
use hgb_core::graph_file::GraphFile;
use serde::Serialize;

use crate::error::{Error, Result};
use crate::picture::env::{EnvPicture, GOAL, REGION_ALPHA, START};
use crate::picture::snapshot::{self, Snapshot};

/// The page, with `__HGB_DATA__` where the data goes and `__HGB_*__` colour placeholders in
/// its style (see [`colours`]).
const TEMPLATE: &str = include_str!("view.html");
const PLACEHOLDER: &str = "__HGB_DATA__";
const NONCE: &str = "__HGB_NONCE__";
const CSP: &str = "__HGB_CSP__";

/// A page's HTML, and the Content-Security-Policy that lets its own script and style run and
/// nothing else (a fresh nonce each time a page is made): the page carries it in a meta tag,
/// and a server sends it as a header too.
#[derive(Debug, Clone)]
pub struct PageHtml {
    pub html: String,
    pub csp: String,
}

/// The policy of a page whose script and style carry `nonce`: nothing loaded from anywhere,
/// requests only to the server that served it.
fn csp(nonce: &str) -> String {
    format!(
        "default-src 'none'; script-src 'nonce-{nonce}'; style-src 'nonce-{nonce}'; \
         connect-src 'self'; img-src 'self' data: blob:; base-uri 'none'; form-action 'none'"
    )
}

/// The colours of the page's style shared with `hgb render`, by their placeholders.
fn colours() -> [(&'static str, String); 4] {
    [
        ("__HGB_START_REGION__", START.css_alpha(REGION_ALPHA)),
        ("__HGB_GOAL_REGION__", GOAL.css_alpha(REGION_ALPHA)),
        ("__HGB_START__", START.css()),
        ("__HGB_GOAL__", GOAL.css()),
    ]
}

/// What to show, and where.
#[derive(Debug, Clone, clap::Args)]
pub struct ViewOptions {
    /// The run directory; without one, `--graph` alone shows a saved memory.
    #[arg(required_unless_present = "graph")]
    pub run_dir: Option<PathBuf>,
    /// The page to write.
    #[arg(long, value_name = "FILE.html")]
    pub out: PathBuf,
    /// Show and edit this graph file as the last frame instead of the run's graph.json; with
    /// no run directory, a saved memory (`hgb.Memory.save`) alone, over its env's walls.
    #[arg(long, value_name = "GRAPH.json")]
    pub graph: Option<PathBuf>,
}

#[derive(Debug, Clone, Serialize)]
pub struct Frame {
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
    env: EnvPicture,
    frames: Vec<Frame>,
    /// The run's episodes so far, for the learning curves.
    records: Vec<EpisodeRecord>,
    /// Whether the page takes its frames from the server that serves it (`hgb train
    /// --serve`) and sends it edits, pause and resume.
    live: bool,
    /// Whether the page offers edits (deletion and download, or, live, edits of the run).
    editable: bool,
}

impl Frame {
    /// The frame of a snapshot whose graph is `graph` (as [`Snapshot::read`] gives it).
    pub fn of_snapshot(
        snap: Snapshot,
        graph: &Graph,
        env: &EnvPicture,
        source: String,
        download: String,
    ) -> Result<Frame> {
        Ok(Frame {
            label: format!(
                "episode {} ({})",
                snap.episode,
                if snap.success { "success" } else { "failure" }
            ),
            source,
            download,
            episode: Some(snap.episode),
            success: Some(snap.success),
            steps: Some(snap.steps),
            crossing: crossing(graph, env)?,
            // the file as validated, ids and edge order kept
            graph: GraphFile::from_graph(graph, &snap.graph.env, snap.graph.distance),
            trajectory: snap.trajectory,
            goal: Some(snap.goal),
            plan: snap.plan,
            removed: snap.removed,
            buffer: snap.buffer,
            buffer_len: snap.buffer_len,
        })
    }

    /// The frame of a live run's picture (`hgb train --serve`).
    pub fn live(picture: &Snapshot, env: &EnvPicture) -> Result<Frame> {
        let graph = picture.graph.to_graph()?;
        Frame::of_snapshot(
            picture.clone(),
            &graph,
            env,
            "the running training".into(),
            format!("{}-episode-{:04}-graph.json", picture.env, picture.episode),
        )
    }
}

/// The indices of the edges of `graph` (in its file's order) that cross a wall of `env`.
fn crossing(graph: &Graph, env: &EnvPicture) -> Result<Vec<usize>> {
    Ok(env
        .crossings(graph)?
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

/// The frame of the graph file `path` as the last one, its paths relative to `base`.
fn file_frame(path: &Path, base: &Path, env: &EnvPicture) -> Result<Frame> {
    let loaded = crate::commands::graph::read(path)?;
    let stem = path
        .file_stem()
        .map_or_else(|| "graph".to_string(), |s| s.to_string_lossy().into_owned());
    Ok(Frame {
        label: format!("final: {}", relative(path, base)),
        source: relative(path, base),
        download: format!("{stem}-edited.json"),
        episode: None,
        success: None,
        steps: None,
        crossing: crossing(&loaded.graph, env)?,
        graph: loaded.file_of(&loaded.graph),
        trajectory: Vec::new(),
        goal: None,
        plan: Vec::new(),
        removed: Vec::new(),
        buffer: Vec::new(),
        buffer_len: 0,
    })
}

/// The page of a saved memory, the graph file `path` alone, drawn over the env it names.
fn memory_page(path: &Path) -> Result<Page> {
    let loaded = crate::commands::graph::read(path)?;
    let mut env = EnvPicture::named(&loaded.env)?;
    let base = path.parent().unwrap_or(Path::new(""));
    let frame = file_frame(path, base, &env)?;
    env.fit(frame.graph.nodes.iter().map(|n| n.state.as_slice()));
    Ok(Page {
        run: path.display().to_string(),
        env,
        frames: vec![frame],
        records: Vec::new(),
        live: false,
        editable: true,
    })
}

/// The page's data for `opts`.
fn page(opts: &ViewOptions) -> Result<Page> {
    let run_dir = match (&opts.run_dir, &opts.graph) {
        (Some(dir), _) => dir,
        (None, Some(graph)) => return memory_page(graph),
        (None, None) => {
            return Err(Error::Usage(
                "give a run directory, or --graph GRAPH.json for a saved memory".into(),
            ));
        }
    };
    let (config, mut env) = crate::run::dir::read_picture(run_dir)?;
    let env_name = config.run.env_name().to_string();
    let mut frames = Vec::new();
    for (episode, path) in snapshot::list(run_dir)? {
        let (snap, graph) = Snapshot::read(&path)?;
        frames.push(Frame::of_snapshot(
            snap,
            &graph,
            &env,
            relative(&path, run_dir),
            format!("{env_name}-episode-{episode:04}-graph-edited.json"),
        )?);
    }
    let last = match &opts.graph {
        Some(path) => Some(path.clone()),
        None => Some(run_dir.join("graph.json")).filter(|p| p.exists()),
    };
    if let Some(path) = last {
        frames.push(file_frame(&path, run_dir, &env)?);
    }
    if frames.is_empty() {
        return Err(Error::Run {
            path: run_dir.clone(),
            reason: "nothing to show: no snapshots and no graph.json".into(),
        });
    }
    env.fit(frames.iter().flat_map(|f| {
        let nodes = f.graph.nodes.iter().map(|n| n.state.as_slice());
        f.trajectory.iter().map(Vec::as_slice).chain(nodes)
    }));
    Ok(Page {
        run: run_dir.display().to_string(),
        env,
        frames,
        records: crate::run::dir::read_episodes(run_dir)?,
        live: false,
        editable: true,
    })
}

fn to_html(page: &Page) -> Result<PageHtml> {
    let data = serde_json::to_string(page).map_err(Error::json_write("the page's data"))?;
    // inside <script type="application/json">: no `</script>`, no HTML parsing surprises
    let data = data
        .replace('<', "\\u003c")
        .replace('>', "\\u003e")
        .replace('&', "\\u0026");
    // the colours and the policy first: the data may hold any text
    let nonce = format!("{:032x}", rand::random::<u128>());
    let csp = csp(&nonce);
    let styled = colours()
        .iter()
        .fold(TEMPLATE.to_string(), |page, (placeholder, colour)| {
            page.replacen(placeholder, colour, 1)
        })
        .replacen(CSP, &csp, 1)
        .replace(NONCE, &nonce);
    Ok(PageHtml {
        html: styled.replacen(PLACEHOLDER, &data, 1),
        csp,
    })
}

/// The HTML text of the page for `opts`; without the edit controls unless `editable`.
pub fn html(opts: &ViewOptions, editable: bool) -> Result<PageHtml> {
    to_html(&Page {
        editable,
        ..page(opts)?
    })
}

/// The HTML text of the live page of a training run (`hgb train --serve`): no frames yet,
/// they come from the server that serves it.
pub fn live_html(run: &Path, env: &EnvPicture) -> Result<PageHtml> {
    to_html(&Page {
        run: run.display().to_string(),
        env: env.clone(),
        frames: Vec::new(),
        records: Vec::new(),
        live: true,
        editable: true,
    })
}

/// Writes the page to `opts.out`, atomically; returns the number of frames (snapshots and
/// the final graph).
pub fn view(opts: &ViewOptions) -> Result<usize> {
    let page = page(opts)?;
    crate::run::dir::write_atomic(&opts.out, to_html(&page)?.html.as_bytes())?;
    Ok(page.frames.len())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_template_has_one_placeholder_and_loads_nothing_from_the_network() {
        assert_eq!(TEMPLATE.matches(PLACEHOLDER).count(), 1);
        assert_eq!(TEMPLATE.matches(CSP).count(), 1);
        // the one style and the one script (the data block does not run)
        assert_eq!(TEMPLATE.matches(NONCE).count(), 2);
        assert_eq!(TEMPLATE.matches("<script").count(), 2);
        assert_eq!(TEMPLATE.matches("<style").count(), 1);
        for (placeholder, _) in colours() {
            assert_eq!(TEMPLATE.matches(placeholder).count(), 1, "{placeholder}");
        }
        for needle in ["<link", "src=", "@import", "url("] {
            assert!(!TEMPLATE.contains(needle), "the page refers to {needle}");
        }
        // one absolute address, the SVG namespace's name; the live page's requests go to the
        // server that served it, by relative paths
        assert_eq!(
            TEMPLATE.matches("http").count() - TEMPLATE.matches("http-equiv").count(),
            1
        );
        assert_eq!(TEMPLATE.matches("fetch(").count(), 1);
        assert!(TEMPLATE.contains("fetch(path + query,"));
        assert!(TEMPLATE.contains("new EventSource(\"events\" + query)"));
    }
}
