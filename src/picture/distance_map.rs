//! A heat map of a distance to one goal over the arena: `d(cell centre, goal)` on a grid of
//! cells, a colour bar, the interior walls drawn over it and the goal marked, as PNG and SVG.
//!
//! Drawn as [`crate::picture::render`] draws (plotters, the embedded font, PNG encoded by `png`),
//! written atomically as [`crate::run::dir::write_atomic`] writes.

use std::path::Path;

use hgb_envs::PointEnv;
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::error::{Error, Result};
use crate::picture::env::GOAL;
use crate::picture::render::{encode_png, fail, register_font};

/// The size of both pictures in pixels, `(width, height)`.
pub const HEAT_MAP_SIZE: (u32, u32) = (900, 800);

/// The grid sizes [`heat_map`] accepts (cells per side).
pub const CELLS: std::ops::RangeInclusive<usize> = 1..=1000;

/// The values of a distance on a grid over the arena.
#[derive(Debug, Clone, PartialEq)]
pub struct HeatGrid {
    /// Cells per side.
    pub cells: usize,
    /// The arena is `[0, width] x [0, height]`.
    pub width: f64,
    pub height: f64,
    /// `cells * cells` values, row by row from the bottom (y), each row from the left (x).
    pub values: Vec<f32>,
    /// The interior walls, `[x0, y0, x1, y1]`.
    pub walls: Vec<[f64; 4]>,
    pub goal: [f32; 2],
    pub title: String,
}

impl HeatGrid {
    /// The centre of cell `(i, j)` (column `i` from the left, row `j` from the bottom).
    pub fn centre(&self, i: usize, j: usize) -> [f32; 2] {
        let (w, h) = (
            self.width / self.cells as f64,
            self.height / self.cells as f64,
        );
        [((i as f64 + 0.5) * w) as f32, ((j as f64 + 0.5) * h) as f32]
    }

    /// The least and greatest finite values, or `None` when none is finite.
    pub fn range(&self) -> Option<(f32, f32)> {
        self.values
            .iter()
            .filter(|v| v.is_finite())
            .fold(None, |acc, &v| match acc {
                None => Some((v, v)),
                Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
            })
    }
}

/// Draws `d(cell centre, goal)` on `cells x cells` cells over `env`'s arena into `png` and
/// `svg` (both [`HEAT_MAP_SIZE`]), titled `title` with the range of the values.
///
/// `d` is called once, with all `cells * cells` pairs `(cell centre, goal)`, row by row from
/// the bottom, and must return one distance per pair; its error is converted into
/// [`Error`]. The colours run from dark blue (the least value) to yellow (the greatest); a
/// value that is not finite is grey. Cells whose centre lies on a wall are drawn like any
/// other; the interior walls are drawn over the cells in black and the goal as a red cross.
/// Each file is written to a temporary file beside it and renamed, so a reader never sees
/// half a picture.
pub fn heat_map<E: Into<Error>>(
    env: &PointEnv,
    goal: [f32; 2],
    mut d: impl FnMut(&[(&[f32], &[f32])]) -> std::result::Result<Vec<f32>, E>,
    cells: usize,
    png: &Path,
    svg: &Path,
    title: &str,
) -> Result<()> {
    if !CELLS.contains(&cells) {
        return Err(Error::Render(format!(
            "a heat map has {}..={} cells per side, not {cells}",
            CELLS.start(),
            CELLS.end()
        )));
    }
    let arena = env.arena();
    let mut grid = HeatGrid {
        cells,
        width: arena.width,
        height: arena.height,
        values: Vec::new(),
        walls: env
            .walls()
            .iter()
            .map(|w| [w.from.x, w.from.y, w.to.x, w.to.y])
            .collect(),
        goal,
        title: title.to_owned(),
    };
    let centres: Vec<[f32; 2]> = (0..cells)
        .flat_map(|j| (0..cells).map(move |i| (i, j)))
        .map(|(i, j)| grid.centre(i, j))
        .collect();
    let batch: Vec<(&[f32], &[f32])> = centres
        .iter()
        .map(|c| (c.as_slice(), goal.as_slice()))
        .collect();
    grid.values = d(&batch).map_err(Into::into)?;
    if grid.values.len() != batch.len() {
        return Err(Error::Render(format!(
            "the distance returned {} values for {} cells",
            grid.values.len(),
            batch.len()
        )));
    }
    let png_bytes = picture(&grid, false)?;
    let svg_bytes = picture(&grid, true)?;
    crate::run::dir::write_atomic(png, &png_bytes)?;
    crate::run::dir::write_atomic(svg, &svg_bytes)
}

/// The picture of `grid`, as SVG text or PNG bytes.
pub fn picture(grid: &HeatGrid, svg: bool) -> Result<Vec<u8>> {
    register_font()?;
    let dims = HEAT_MAP_SIZE;
    if svg {
        let mut text = String::new();
        {
            let root = SVGBackend::with_string(&mut text, dims).into_drawing_area();
            draw(&root, grid)?;
            root.present().map_err(fail)?;
        }
        Ok(text.into_bytes())
    } else {
        let mut rgb = vec![255u8; dims.0 as usize * dims.1 as usize * 3];
        {
            let root = BitMapBackend::with_buffer(&mut rgb, dims).into_drawing_area();
            draw(&root, grid)?;
            root.present().map_err(fail)?;
        }
        encode_png(&rgb, dims)
    }
}

/// Viridis, sampled at 0, 1/4, 1/2, 3/4 and 1.
const STOPS: [(u8, u8, u8); 5] = [
    (68, 1, 84),
    (59, 82, 139),
    (33, 145, 140),
    (94, 201, 98),
    (253, 231, 37),
];

/// The colour of `t` in [0, 1] (clamped): viridis, interpolated linearly between its values
/// at 0, 1/4, 1/2, 3/4 and 1.
pub fn colour(t: f64) -> RGBColor {
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    let x = t * (STOPS.len() - 1) as f64;
    let k = (x.floor() as usize).min(STOPS.len() - 2);
    let f = x - k as f64;
    let (a, b) = (STOPS[k], STOPS[k + 1]);
    let mix = |p: u8, q: u8| (f64::from(p) + f * (f64::from(q) - f64::from(p))).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

const NOT_FINITE: RGBColor = RGBColor(170, 170, 170);
const WALL: RGBColor = RGBColor(0, 0, 0);

fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, grid: &HeatGrid) -> Result<()> {
    root.fill(&WHITE).map_err(fail)?;
    let range = grid.range();
    let title = match range {
        Some((lo, hi)) => format!("{} (min {lo:.3}, max {hi:.3})", grid.title),
        None => format!("{} (no finite values)", grid.title),
    };
    let area = root
        .titled(&title, ("sans-serif", 22).into_font())
        .map_err(fail)?;
    let (w, _) = area.dim_in_pixel();
    let (map_area, bar_area) = area.split_horizontally(w.saturating_sub(150));
    let (lo, hi) = range.map_or((0.0, 1.0), |(lo, hi)| (f64::from(lo), f64::from(hi)));
    // A constant map still gets a bar of some height.
    let (bar_lo, bar_hi) = if hi > lo {
        (lo, hi)
    } else {
        (lo - 0.5, lo + 0.5)
    };

    let mut chart = ChartBuilder::on(&map_area)
        .margin(15)
        .x_label_area_size(35)
        .y_label_area_size(40)
        .build_cartesian_2d(0.0..grid.width, 0.0..grid.height)
        .map_err(fail)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_labels(6)
        .y_labels(6)
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(fail)?;
    let (cw, ch) = (
        grid.width / grid.cells as f64,
        grid.height / grid.cells as f64,
    );
    let cells = grid.values.iter().enumerate().map(|(k, &v)| {
        let (i, j) = ((k % grid.cells) as f64, (k / grid.cells) as f64);
        let fill = if v.is_finite() {
            colour((f64::from(v) - bar_lo) / (bar_hi - bar_lo))
        } else {
            NOT_FINITE
        };
        Rectangle::new(
            [(i * cw, j * ch), ((i + 1.0) * cw, (j + 1.0) * ch)],
            fill.filled(),
        )
    });
    chart.draw_series(cells).map_err(fail)?;
    chart
        .draw_series(grid.walls.iter().map(|&[x0, y0, x1, y1]| {
            PathElement::new(vec![(x0, y0), (x1, y1)], WALL.stroke_width(6))
        }))
        .map_err(fail)?;
    let goal = (f64::from(grid.goal[0]), f64::from(grid.goal[1]));
    let goal_colour = RGBColor(GOAL.0, GOAL.1, GOAL.2);
    chart
        .draw_series([
            Circle::new(goal, 11, WHITE.filled()),
            Circle::new(goal, 11, goal_colour.stroke_width(2)),
        ])
        .map_err(fail)?;
    chart
        .draw_series([Cross::new(goal, 7, goal_colour.stroke_width(3))])
        .map_err(fail)?;

    let mut bar = ChartBuilder::on(&bar_area)
        .margin_top(15)
        .margin_bottom(50)
        .margin_right(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..1.0, bar_lo..bar_hi)
        .map_err(fail)?;
    bar.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_labels(8)
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(fail)?;
    let steps = 100;
    let slice = (bar_hi - bar_lo) / f64::from(steps);
    bar.draw_series((0..steps).map(|k| {
        let y0 = bar_lo + slice * f64::from(k);
        Rectangle::new(
            [(0.0, y0), (1.0, y0 + slice)],
            colour((f64::from(k) + 0.5) / f64::from(steps)).filled(),
        )
    }))
    .map_err(fail)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::commands::distance_quality::Batch;

    fn euclidean(batch: &[(&[f32], &[f32])]) -> Result<Vec<f32>> {
        Ok(batch
            .iter()
            .map(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1]))
            .collect())
    }

    #[test]
    fn a_heat_map_of_the_euclidean_distance_is_drawn() {
        let env = PointEnv::variant("hooks-far").unwrap();
        let dir = tempfile::tempdir().unwrap();
        let (png_path, svg_path) = (dir.path().join("d.png"), dir.path().join("d.svg"));
        let mut calls = 0;
        let d = |batch: &[(&[f32], &[f32])]| {
            calls += 1;
            assert_eq!(batch.len(), 40 * 40);
            // Row by row from the bottom left.
            assert_eq!(batch[0].0, &[0.125, 0.125]);
            assert_eq!(batch[1].0, &[0.375, 0.125]);
            assert_eq!(batch[40].0, &[0.125, 0.375]);
            euclidean(batch)
        };
        heat_map(
            &env,
            [9.5, 9.5],
            d,
            40,
            &png_path,
            &svg_path,
            "euclidean to (9.5, 9.5)",
        )
        .unwrap();
        assert_eq!(calls, 1);
        let svg = std::fs::read_to_string(&svg_path).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("euclidean to (9.5, 9.5)"));
        assert!(svg.contains("min 0.177"), "the title gives the range");
        let decoder = png::Decoder::new(std::io::BufReader::new(
            std::fs::File::open(&png_path).unwrap(),
        ));
        let mut reader = decoder.read_info().unwrap();
        let (width, height) = (reader.info().width, reader.info().height);
        assert_eq!((width, height), HEAT_MAP_SIZE);
        let mut pixels = vec![0; reader.output_buffer_size().unwrap()];
        reader.next_frame(&mut pixels).unwrap();
        // Some pixels are the walls' black, some the far end's yellow.
        let rgb: Vec<&[u8]> = pixels.chunks(3).collect();
        assert!(rgb.iter().any(|p| *p == [0, 0, 0]));
        assert!(rgb.iter().any(|p| p[0] > 200 && p[1] > 200 && p[2] < 80));
        // Only the two pictures, no temporary files left behind.
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
    }

    #[test]
    fn bad_grids_and_failing_distances_are_errors() {
        let env = PointEnv::variant("oneline-far").unwrap();
        let dir = tempfile::tempdir().unwrap();
        let (png_path, svg_path) = (dir.path().join("d.png"), dir.path().join("d.svg"));
        let run = |cells, d: &dyn Fn(&Batch) -> Result<Vec<f32>>| {
            heat_map(&env, [1.0, 1.0], d, cells, &png_path, &svg_path, "t")
        };
        assert!(matches!(run(0, &euclidean), Err(Error::Render(_))));
        assert!(matches!(
            run(4, &|_| Ok(vec![1.0; 3])),
            Err(Error::Render(m)) if m.contains("3 values for 16 cells")
        ));
        assert!(matches!(
            run(4, &|_| Err(Error::Config("no model".into()))),
            Err(Error::Config(_))
        ));
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
        // Not finite and constant values still draw.
        run(3, &|_| Ok(vec![f32::NAN; 9])).unwrap();
        run(3, &|_| Ok(vec![2.0; 9])).unwrap();
        assert_eq!(colour(0.0), RGBColor(68, 1, 84));
        assert_eq!(colour(1.0), RGBColor(253, 231, 37));
        assert_eq!(colour(0.5), RGBColor(33, 145, 140));
    }
}
