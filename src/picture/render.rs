//! `hgb render`: the four panels of the thesis's figure 23 for one snapshot of a run — the
//! env with its walls, start and goal regions and the episode's trajectory (top left); the
//! plan (top right); the replay buffer's states (bottom left); the graph with the plan
//! highlighted (bottom right) — as SVG or PNG.
//!
//! Drawn with plotters: SVG as text, PNG as an RGB bitmap encoded by `png`. Text uses Noto
//! Sans Regular embedded in the binary (ttf-noto-sans, read by ab_glyph), so no system font
//! and no GUI library is needed; an SVG names `sans-serif` and its viewer picks the face.
//!
//! In the graph panel each pair of opposite edges is one line; edges that cross a wall are
//! red, edges cleanup removed during the episode are dashed purple, the plan is yellow. The
//! env (walls, start and goal disks) and the colours of start and goal are
//! [`crate::picture::env`]'s, as in `hgb view`; the crossing edges are
//! [`crate::commands::graph::wall_crossings`].

use std::path::{Path, PathBuf};

use hgb_core::distance::Distance;
use hgb_core::graph::{Graph, NodeIndex, euclidean};
use hgb_core::planner::Plan;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;

use crate::error::{Error, Result};
use crate::picture::env::{self, EnvPicture, REGION_ALPHA, Rgb};
use crate::picture::snapshot::{self, Snapshot};

/// The picture formats, by the output's extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Svg,
    Png,
}

impl Format {
    /// The format of a path ending in `.svg` or `.png`.
    pub fn of(path: &Path) -> Result<Format> {
        match path.extension().and_then(|e| e.to_str()) {
            Some(e) if e.eq_ignore_ascii_case("svg") => Ok(Format::Svg),
            Some(e) if e.eq_ignore_ascii_case("png") => Ok(Format::Png),
            _ => Err(Error::Render(format!(
                "{}: the output must end in .svg or .png",
                path.display()
            ))),
        }
    }
}

/// What to draw, and where.
#[derive(Debug, Clone, clap::Args)]
pub struct RenderOptions {
    /// The run directory; without one, `--graph` alone draws a saved memory.
    #[arg(required_unless_present = "graph")]
    pub run_dir: Option<PathBuf>,
    /// The snapshot's training episode (the last snapshot by default).
    #[arg(long, value_name = "N")]
    pub episode: Option<usize>,
    /// The picture, FILE.svg or FILE.png (RUN_DIR/render-episode-NNNN.png).
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Width in pixels (the panels are square).
    #[arg(long, default_value_t = 1200)]
    pub size: u32,
    /// Draw this graph file instead of the snapshot's, with the plan made on it from the
    /// episode's start to its goal; with no run directory, a saved memory (`hgb.Memory.save`)
    /// alone, over its env's walls (FILE.png beside it by default).
    #[arg(long, value_name = "GRAPH.json")]
    pub graph: Option<PathBuf>,
}

/// The sizes `--size` accepts.
pub const SIZES: std::ops::RangeInclusive<u32> = 300..=4000;

type Xy = (f64, f64);

/// Everything drawn, in the env's coordinates.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Scene {
    pub title: String,
    /// The arena, its walls and the start and goal disks.
    pub env: EnvPicture,
    pub trajectory: Vec<Xy>,
    pub goal: Option<Xy>,
    /// The plan's waypoints, start node first.
    pub plan: Vec<Xy>,
    /// What the plan panel says about where the plan comes from.
    pub plan_note: String,
    pub buffer: Vec<Xy>,
    pub buffer_len: usize,
    pub nodes: Vec<Xy>,
    /// Directed edges in the graph.
    pub edge_count: usize,
    /// Each pair of opposite edges once, with whether it crosses a wall.
    pub edges: Vec<(Xy, Xy, bool)>,
    /// Directed edges that cross a wall.
    pub crossing_count: usize,
    /// Edges cleanup removed during the episode (each pair once).
    pub removed: Vec<(Xy, Xy)>,
}

fn xy(state: &[f32]) -> Xy {
    (
        f64::from(state.first().copied().unwrap_or(f32::NAN)),
        f64::from(state.get(1).copied().unwrap_or(f32::NAN)),
    )
}

/// The scene of `snap` (its graph `graph`) on `env`. With `replan`, the plan is the one the
/// agent makes on `graph` from the episode's start to its goal (`close_enough` as in the
/// run), instead of the recorded one.
pub fn scene(
    snap: &Snapshot,
    graph: &Graph,
    env: &EnvPicture,
    replan: Option<(f32, &str, &dyn Distance)>,
) -> Result<Scene> {
    let crosses = env.crossings(graph)?;
    let mut env = env.clone();
    env.fit(
        snap.trajectory
            .iter()
            .chain(&snap.buffer)
            .map(Vec::as_slice)
            .chain(graph.nodes().map(|(_, s)| s)),
    );
    let state = |id: usize| graph.state(NodeIndex::new(id)).map(xy);
    let (plan, plan_note) = match replan {
        None => (
            snap.plan.iter().filter_map(|&id| state(id)).collect(),
            "the episode's first plan".to_string(),
        ),
        Some((close_enough, name, d)) => {
            let start = snap.trajectory.first().cloned().unwrap_or_default();
            let plan = Plan::new(graph, &start, &snap.goal, d, close_enough)?;
            let ids = plan.map(|p| p.waypoints().to_vec()).unwrap_or_default();
            (
                ids.iter().filter_map(|&n| graph.state(n).map(xy)).collect(),
                format!("planned on {name}"),
            )
        }
    };
    let mut edges = Vec::new();
    let mut crossing_count = 0;
    for ((a, b, _), crossing) in graph.edges().zip(crosses) {
        let (Some(sa), Some(sb)) = (graph.state(a), graph.state(b)) else {
            continue;
        };
        let (pa, pb) = (xy(sa), xy(sb));
        crossing_count += crossing as usize;
        // each pair of opposite edges once: the one from the lower id, or a one-way edge
        if a < b || graph.edge_weight(b, a).is_none() {
            edges.push((pa, pb, crossing));
        }
    }
    let removed = if replan.is_some() {
        Vec::new()
    } else {
        snap.removed
            .iter()
            .filter(|[a, b]| a < b || !snap.removed.contains(&[*b, *a]))
            .filter_map(|&[a, b]| Some((state(a)?, state(b)?)))
            .collect()
    };
    let outcome = if snap.success {
        format!("reached the goal in {} steps", snap.steps)
    } else {
        format!("failed after {} steps", snap.steps)
    };
    Ok(Scene {
        title: format!("{}, training episode {}: {outcome}", snap.env, snap.episode),
        env,
        trajectory: snap.trajectory.iter().map(|s| xy(s)).collect(),
        goal: Some(xy(&snap.goal)),
        plan,
        plan_note,
        buffer: snap.buffer.iter().map(|s| xy(s)).collect(),
        buffer_len: snap.buffer_len,
        nodes: graph.nodes().map(|(_, s)| xy(s)).collect(),
        edge_count: graph.edge_count(),
        edges,
        crossing_count,
        removed,
    })
}

/// Renders as `opts` says; returns the path written.
pub fn render(opts: &RenderOptions) -> Result<PathBuf> {
    if !SIZES.contains(&opts.size) {
        return Err(Error::Render(format!(
            "--size {} is out of range {}..={}",
            opts.size,
            SIZES.start(),
            SIZES.end()
        )));
    }
    let run_dir = match (&opts.run_dir, &opts.graph) {
        (Some(dir), _) => dir,
        (None, Some(graph)) => return render_memory(graph, opts),
        (None, None) => {
            return Err(Error::Usage(
                "give a run directory, or --graph GRAPH.json for a saved memory".into(),
            ));
        }
    };
    let (config, env) = crate::run::dir::read_picture(run_dir)?;
    let (episode, path) = pick(run_dir, opts.episode)?;
    let out = opts
        .out
        .clone()
        .unwrap_or_else(|| run_dir.join(format!("render-episode-{episode:04}.png")));
    let format = Format::of(&out)?;
    let (snap, graph) = Snapshot::read(&path)?;
    let scene = match &opts.graph {
        None => scene(&snap, &graph, &env, None)?,
        Some(file) => {
            let loaded = crate::commands::graph::read(file)?;
            let name = file.file_name().map_or_else(
                || file.display().to_string(),
                |n| n.to_string_lossy().into_owned(),
            );
            let close_enough = config.algorithm.planner.close_enough;
            // the plan on the given graph, with the distance its weights come from
            if loaded.distance.is_learned() {
                crate::run::agent::with_run_distance(run_dir, None, |d, _| {
                    scene(&snap, &loaded.graph, &env, Some((close_enough, &name, d)))
                })?
            } else {
                let d = &euclidean;
                scene(&snap, &loaded.graph, &env, Some((close_enough, &name, d)))?
            }
        }
    };
    let bytes = picture(&scene, format, opts.size)?;
    crate::run::dir::write_atomic(&out, &bytes)?;
    Ok(out)
}

/// Draws the saved memory `graph` alone (no episode: its nodes and edges, the edges that
/// cross a wall marked) over the env its file names ([`EnvPicture::named`]).
fn render_memory(graph: &Path, opts: &RenderOptions) -> Result<PathBuf> {
    let loaded = crate::commands::graph::read(graph)?;
    let env = EnvPicture::named(&loaded.env)?;
    let out = opts
        .out
        .clone()
        .unwrap_or_else(|| graph.with_extension("png"));
    let format = Format::of(&out)?;
    // no episode: nothing travelled, planned or stored
    let empty = Snapshot {
        episode: 0,
        env: loaded.env.clone(),
        success: false,
        steps: 0,
        goal: Vec::new(),
        trajectory: Vec::new(),
        plan: Vec::new(),
        removed: Vec::new(),
        ends: None,
        waypoints_reached: 0,
        buffer_len: 0,
        buffer: Vec::new(),
        graph: loaded.file_of(&loaded.graph),
    };
    let mut scene = scene(&empty, &loaded.graph, &env, None)?;
    scene.title = format!(
        "{} ({} distance): a saved memory, {} nodes, {} edges",
        loaded.env,
        loaded.distance,
        loaded.graph.node_count(),
        loaded.graph.edge_count()
    );
    scene.goal = None;
    scene.plan_note = "no episode".into();
    let bytes = picture(&scene, format, opts.size)?;
    crate::run::dir::write_atomic(&out, &bytes)?;
    Ok(out)
}

/// The snapshot of `episode` (the last one when `None`) in `run_dir`.
pub fn pick(run_dir: &Path, episode: Option<usize>) -> Result<(usize, PathBuf)> {
    let all = snapshot::list(run_dir)?;
    let run_error = |reason: String| Error::Run {
        path: run_dir.to_path_buf(),
        reason,
    };
    if all.is_empty() {
        return Err(run_error(format!(
            "no snapshots in {}/ (train with --snapshot-every K, K >= 1)",
            snapshot::DIR
        )));
    }
    match episode {
        None => Ok(all[all.len() - 1].clone()),
        Some(e) => all.iter().find(|(n, _)| *n == e).cloned().ok_or_else(|| {
            let have: Vec<String> = all.iter().map(|(n, _)| n.to_string()).collect();
            run_error(format!(
                "no snapshot of episode {e}; snapshots: {}",
                have.join(", ")
            ))
        }),
    }
}

/// The picture of `scene` as SVG or PNG bytes, `size` pixels wide.
pub fn picture(scene: &Scene, format: Format, size: u32) -> Result<Vec<u8>> {
    register_font()?;
    let dims = (size, size + size / 10);
    match format {
        Format::Svg => {
            let mut text = String::new();
            {
                let root = SVGBackend::with_string(&mut text, dims).into_drawing_area();
                draw(&root, scene)?;
                root.present().map_err(fail)?;
            }
            Ok(text.into_bytes())
        }
        Format::Png => {
            let mut rgb = vec![255u8; dims.0 as usize * dims.1 as usize * 3];
            {
                let root = BitMapBackend::with_buffer(&mut rgb, dims).into_drawing_area();
                draw(&root, scene)?;
                root.present().map_err(fail)?;
            }
            encode_png(&rgb, dims)
        }
    }
}

pub(crate) fn encode_png(rgb: &[u8], (w, h): (u32, u32)) -> Result<Vec<u8>> {
    let mut bytes = Vec::new();
    let mut encoder = png::Encoder::new(&mut bytes, w, h);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.set_compression(png::Compression::High);
    let mut writer = encoder.write_header().map_err(fail)?;
    writer.write_image_data(rgb).map_err(fail)?;
    writer.finish().map_err(fail)?;
    Ok(bytes)
}

pub(crate) fn fail(e: impl std::fmt::Display) -> Error {
    Error::Render(e.to_string())
}

/// Registers the embedded font as `sans-serif`, once.
pub(crate) fn register_font() -> Result<()> {
    static REGISTERED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, ttf_noto_sans::REGULAR)
            .is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(Error::Render("the embedded font could not be read".into()))
    }
}

const fn rgb(Rgb(r, g, b): Rgb) -> RGBColor {
    RGBColor(r, g, b)
}

const WALL: RGBColor = RGBColor(20, 20, 20);
const START: RGBColor = rgb(env::START);
const GOAL: RGBColor = rgb(env::GOAL);
const TRAJECTORY: RGBColor = RGBColor(30, 90, 200);
const PLAN: RGBColor = RGBColor(240, 190, 0);
const EDGE: RGBColor = RGBColor(150, 150, 150);
const NODE: RGBColor = RGBColor(60, 60, 60);
const CROSSING: RGBColor = RGBColor(220, 20, 20);
const REMOVED: RGBColor = RGBColor(150, 40, 200);
const BUFFER: RGBColor = RGBColor(70, 110, 170);

/// A disk as a polygon in data coordinates.
fn disk(d: &env::Disk) -> Vec<Xy> {
    let ([cx, cy], r) = (d.center, d.radius);
    (0..64)
        .map(|k| {
            let a = std::f64::consts::TAU * f64::from(k) / 64.0;
            (cx + r * a.cos(), cy + r * a.sin())
        })
        .collect()
}

/// A wall `[x0, y0, x1, y1]` as a path.
fn wall(&[x0, y0, x1, y1]: &[f64; 4]) -> Vec<Xy> {
    vec![(x0, y0), (x1, y1)]
}

fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, scene: &Scene) -> Result<()> {
    root.fill(&WHITE).map_err(fail)?;
    let (w, h) = root.dim_in_pixel();
    let px = |f: f64| ((f64::from(w) * f).round() as u32).max(1);
    let title_font = ("sans-serif", px(0.022)).into_font();
    let area = root.titled(&scene.title, title_font).map_err(fail)?;
    let legend_h = px(0.035);
    let (panels, legend) =
        area.split_vertically(h.saturating_sub(legend_h) as i32 - area.get_base_pixel().1);
    let panels = panels.split_evenly((2, 2));
    let plan_len = scene.plan.len();
    let captions = [
        format!(
            "env: walls, start and goal regions, trajectory ({} steps)",
            scene.trajectory.len().saturating_sub(1)
        ),
        if plan_len > 0 {
            format!("plan: {plan_len} waypoints ({})", scene.plan_note)
        } else {
            format!("plan: none ({})", scene.plan_note)
        },
        format!(
            "replay buffer: {} states ({} shown)",
            scene.buffer_len,
            scene.buffer.len()
        ),
        format!(
            "graph: {} nodes, {} edges, {} cross a wall",
            scene.nodes.len(),
            scene.edge_count,
            scene.crossing_count
        ),
    ];
    for (i, (panel, caption)) in panels.iter().zip(&captions).enumerate() {
        let mut chart = ChartBuilder::on(panel)
            .caption(caption, ("sans-serif", px(0.016)))
            .margin(px(0.008))
            .x_label_area_size(px(0.025))
            .y_label_area_size(px(0.025))
            .build_cartesian_2d(
                scene.env.x0..scene.env.x0 + scene.env.width,
                scene.env.y0..scene.env.y0 + scene.env.height,
            )
            .map_err(fail)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_labels(6)
            .y_labels(6)
            .label_style(("sans-serif", px(0.012)))
            .draw()
            .map_err(fail)?;
        let thin = px(0.0012);
        let dot = px(0.0025) as i32;
        match i {
            0 => {
                for (region, color) in [(&scene.env.start, START), (&scene.env.goal, GOAL)] {
                    if let Some(d) = region {
                        chart
                            .draw_series(std::iter::once(Polygon::new(
                                disk(d),
                                color.mix(REGION_ALPHA).filled(),
                            )))
                            .map_err(fail)?;
                    }
                }
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        scene.trajectory.clone(),
                        TRAJECTORY.stroke_width(px(0.002)),
                    )))
                    .map_err(fail)?;
                chart
                    .draw_series(
                        scene
                            .trajectory
                            .iter()
                            .map(|&p| Circle::new(p, dot, TRAJECTORY.filled())),
                    )
                    .map_err(fail)?;
            }
            2 => {
                chart
                    .draw_series(
                        scene
                            .buffer
                            .iter()
                            .map(|&p| Circle::new(p, dot.max(1), BUFFER.mix(0.5).filled())),
                    )
                    .map_err(fail)?;
            }
            3 => {
                chart
                    .draw_series(scene.edges.iter().filter(|e| !e.2).map(|&(a, b, _)| {
                        PathElement::new(vec![a, b], EDGE.mix(0.6).stroke_width(thin))
                    }))
                    .map_err(fail)?;
                chart
                    .draw_series(scene.edges.iter().filter(|e| e.2).map(|&(a, b, _)| {
                        PathElement::new(vec![a, b], CROSSING.stroke_width(thin * 2))
                    }))
                    .map_err(fail)?;
                chart
                    .draw_series(scene.removed.iter().map(|&(a, b)| {
                        DashedPathElement::new(
                            vec![a, b],
                            px(0.006),
                            px(0.004),
                            REMOVED.stroke_width(thin * 2),
                        )
                    }))
                    .map_err(fail)?;
                chart
                    .draw_series(
                        scene
                            .nodes
                            .iter()
                            .map(|&p| Circle::new(p, dot, NODE.filled())),
                    )
                    .map_err(fail)?;
            }
            _ => {}
        }
        // the plan, on its own panel (waypoints outlined) and over the graph
        if i == 1 || i == 3 {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    scene.plan.clone(),
                    PLAN.stroke_width(px(0.004)),
                )))
                .map_err(fail)?;
            chart
                .draw_series(
                    scene
                        .plan
                        .iter()
                        .map(|&p| Circle::new(p, dot * 2, PLAN.filled())),
                )
                .map_err(fail)?;
        }
        if i == 1 {
            chart
                .draw_series(
                    scene
                        .plan
                        .iter()
                        .map(|&p| Circle::new(p, dot * 2, NODE.stroke_width(1))),
                )
                .map_err(fail)?;
        }
        // walls, start and goal on top of everything
        chart
            .draw_series(
                scene
                    .env
                    .walls
                    .iter()
                    .map(|w| PathElement::new(wall(w), WALL.stroke_width(px(0.005)))),
            )
            .map_err(fail)?;
        if let Some(&start) = scene.trajectory.first() {
            chart
                .draw_series(std::iter::once(Circle::new(start, dot * 3, START.filled())))
                .map_err(fail)?;
        }
        if let Some(goal) = scene.goal {
            chart
                .draw_series(std::iter::once(Cross::new(
                    goal,
                    dot * 3,
                    GOAL.stroke_width(px(0.003)),
                )))
                .map_err(fail)?;
        }
    }
    draw_legend(&legend, px(0.014))
}

/// One line of colour samples with their meaning.
fn draw_legend<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, font_px: u32) -> Result<()> {
    let items: [(&str, RGBColor, bool); 8] = [
        ("start", START, true),
        ("goal", GOAL, true),
        ("trajectory", TRAJECTORY, false),
        ("plan", PLAN, false),
        ("graph edge", EDGE, false),
        ("edge across a wall", CROSSING, false),
        ("removed by cleanup", REMOVED, false),
        ("wall", WALL, false),
    ];
    let (w, h) = area.dim_in_pixel();
    let font = ("sans-serif", font_px).into_font().color(&BLACK);
    let slot = w as i32 / items.len() as i32;
    let y = h as i32 / 2;
    for (k, (label, color, dot)) in items.iter().enumerate() {
        let x = slot * k as i32 + font_px as i32;
        let sample = 2 * font_px as i32;
        if *dot {
            area.draw(&Circle::new(
                (x + sample / 2, y),
                font_px as i32 / 3,
                color.filled(),
            ))
            .map_err(fail)?;
        } else {
            area.draw(&PathElement::new(
                vec![(x, y), (x + sample, y)],
                color.stroke_width(3),
            ))
            .map_err(fail)?;
        }
        area.draw(&Text::new(
            label.to_string(),
            (x + sample + font_px as i32 / 2, y - font_px as i32 / 2),
            font.clone(),
        ))
        .map_err(fail)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use hgb_core::agent::EpisodeOutcome;
    use hgb_core::replay::ReplayBuffer;
    use hgb_envs::PointEnv;

    /// A graph on oneline with a path round the wall and one edge through it, and an
    /// episode whose first plan used that edge.
    fn case() -> (Snapshot, Graph, PointEnv) {
        let env = PointEnv::variant("oneline-far").unwrap();
        let mut g = Graph::new();
        let ids: Vec<NodeIndex> = [[1.0, 4.5], [1.0, 5.5], [8.5, 4.5], [8.5, 5.5]]
            .iter()
            .map(|s| g.add_node(s.to_vec()))
            .collect();
        for (a, b) in [(0, 1), (1, 0), (0, 2), (2, 0), (2, 3), (3, 2), (3, 1)] {
            let w = euclidean(g.state(ids[a]).unwrap(), g.state(ids[b]).unwrap());
            g.set_edge(ids[a], ids[b], w).unwrap();
        }
        let outcome = EpisodeOutcome {
            success: false,
            ret: -3.0,
            steps: 2,
            plans: 1,
            removed_edges: 0,
            trajectory: vec![vec![1.0, 4.5], vec![1.0, 4.75], vec![1.0, 4.75]],
            goal: vec![1.0, 5.5],
            first_plan: Some(vec![0, 1]),
            first_ends: None,
            waypoints_reached: 0,
            removed: vec![],
        };
        let snap = Snapshot::new(
            0,
            "oneline-far",
            &outcome,
            Some((&g, hgb_core::distance::DistanceKind::True)),
            &ReplayBuffer::new(10),
        );
        (snap, g, env)
    }

    #[test]
    fn the_scene_marks_the_edges_across_the_wall_and_replans_on_a_pruned_graph() {
        let (snap, g, env) = case();
        let picture = EnvPicture::of(&env);
        let s = scene(&snap, &g, &picture, None).unwrap();
        assert_eq!(s.edge_count, 7);
        assert_eq!(s.crossing_count, 2);
        // pairs drawn once: 0-1 (crossing), 0-2, 2-3, and the one-way 3 -> 1
        assert_eq!(s.edges.len(), 4);
        assert_eq!(s.edges.iter().filter(|e| e.2).count(), 1);
        assert_eq!(s.plan, vec![(1.0, 4.5), (1.0, 5.5)]);
        assert_eq!(s.env.walls, vec![[0.0, 5.0, 8.0, 5.0]]);

        let mut pruned = g.clone();
        crate::commands::graph::prune_walls(&mut pruned, &picture).unwrap();
        let replan = Some((0.5, "pruned.json", &euclidean as &dyn Distance));
        let s = scene(&snap, &pruned, &picture, replan).unwrap();
        assert_eq!(s.crossing_count, 0);
        // the plan now goes round the end of the wall
        assert_eq!(s.plan, vec![(1.0, 4.5), (8.5, 4.5), (8.5, 5.5), (1.0, 5.5)]);
        assert!(s.plan_note.contains("pruned.json"));
    }

    #[test]
    fn svg_and_png_pictures_are_written() {
        let (snap, g, env) = case();
        let s = scene(&snap, &g, &EnvPicture::of(&env), None).unwrap();
        let svg = String::from_utf8(picture(&s, Format::Svg, 600).unwrap()).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.contains("training episode 0"),
            "{}",
            &svg[..200.min(svg.len())]
        );
        let png_bytes = picture(&s, Format::Png, 600).unwrap();
        let decoder = png::Decoder::new(std::io::Cursor::new(png_bytes));
        let reader = decoder.read_info().unwrap();
        assert_eq!((reader.info().width, reader.info().height), (600, 660));
        assert_eq!(Format::of(Path::new("a.PNG")).unwrap(), Format::Png);
        assert!(Format::of(Path::new("a.jpg")).is_err());
    }
}
