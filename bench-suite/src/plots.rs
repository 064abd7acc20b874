//! SVG plots: learning curves with standard-error bands (the thesis's figures 17-21: orange
//! H-DDPG, blue HGB-DDPG, one panel per variant) and the speed bar chart.

use std::path::Path;

use anyhow::{Result, anyhow};
use plotters::prelude::*;
use plotters::style::FontStyle;

use crate::merge::Group;

/// The thesis's colours: orange for H-DDPG, blue for HGB-DDPG.
pub const ORANGE: RGBColor = RGBColor(255, 127, 14);
pub const BLUE: RGBColor = RGBColor(31, 119, 180);

fn fail(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow!("plot: {e}")
}

/// Registers the embedded font (Noto Sans) as `sans-serif`, once: no system fonts needed.
fn register_font() -> Result<()> {
    static OK: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *OK.get_or_init(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, ttf_noto_sans::REGULAR)
            .is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(anyhow!("the embedded font could not be read"))
    }
}

/// One panel per variant (3 x 3, the thesis's order), the success rate over episodes of each
/// agent: the mean over runs as a line, the standard error as a band.
pub fn learning_curves(path: &Path, title: &str, groups: &[&Group]) -> Result<()> {
    register_font()?;
    let root = SVGBackend::new(path, (1260, 1060)).into_drawing_area();
    root.fill(&WHITE).map_err(fail)?;
    let root = root
        .titled(title, ("sans-serif", 20).into_font())
        .map_err(fail)?;
    for (panel, env) in root
        .split_evenly((3, 3))
        .iter()
        .zip(crate::thesis::variants())
    {
        let here: Vec<&&Group> = groups.iter().filter(|g| g.env == env).collect();
        let len = here
            .iter()
            .map(|g| g.curve_mean.len())
            .max()
            .unwrap_or(0)
            .max(2);
        let mut chart = ChartBuilder::on(panel)
            .caption(env, ("sans-serif", 16).into_font())
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(40)
            .build_cartesian_2d(0f64..(len - 1) as f64, 0f64..1.0)
            .map_err(fail)?;
        chart
            .configure_mesh()
            .x_desc("episode")
            .y_desc("success rate")
            .label_style(("sans-serif", 11).into_font())
            .axis_desc_style(("sans-serif", 12).into_font())
            .draw()
            .map_err(fail)?;
        for g in here {
            let color = if g.agent == "hddpg" { ORANGE } else { BLUE };
            let name = crate::jobs::agent_title(&g.agent);
            let line: Vec<(f64, f64)> = g
                .curve_mean
                .iter()
                .enumerate()
                .map(|(t, &m)| (t as f64, m))
                .collect();
            let half = |t: usize| g.curve_sem[t].unwrap_or(0.0);
            let mut band: Vec<(f64, f64)> = line
                .iter()
                .enumerate()
                .map(|(t, &(x, m))| (x, (m + half(t)).min(1.0)))
                .collect();
            band.extend(
                line.iter()
                    .enumerate()
                    .rev()
                    .map(|(t, &(x, m))| (x, (m - half(t)).max(0.0))),
            );
            chart
                .draw_series(std::iter::once(Polygon::new(
                    band,
                    color.mix(0.25).filled(),
                )))
                .map_err(fail)?;
            chart
                .draw_series(std::iter::once(PathElement::new(
                    line,
                    color.stroke_width(2),
                )))
                .map_err(fail)?
                .label(format!("{name} (n = {})", g.n))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .label_font(("sans-serif", 11).into_font())
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK.mix(0.3))
            .draw()
            .map_err(fail)?;
    }
    root.present().map_err(fail)?;
    Ok(())
}

/// One bar chart panel per measure: each implementation's median, with a min-max whisker.
pub struct BarPanel {
    pub title: String,
    pub unit: String,
    /// (implementation, median, min, max)
    pub bars: Vec<(String, f64, f64, f64)>,
}

/// The speed bar chart: panels side by side.
pub fn bars(path: &Path, title: &str, panels: &[BarPanel]) -> Result<()> {
    register_font()?;
    let width = 380 * panels.len().max(1) as u32;
    let root = SVGBackend::new(path, (width, 460)).into_drawing_area();
    root.fill(&WHITE).map_err(fail)?;
    let root = root
        .titled(title, ("sans-serif", 20).into_font())
        .map_err(fail)?;
    let palette = [
        BLUE,
        ORANGE,
        RGBColor(44, 160, 44),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
    ];
    for (area, panel) in root
        .split_evenly((1, panels.len().max(1)))
        .iter()
        .zip(panels)
    {
        let top = panel
            .bars
            .iter()
            .map(|b| b.3.max(b.1))
            .fold(0.0f64, f64::max)
            .max(1e-12)
            * 1.15;
        let names: Vec<String> = panel.bars.iter().map(|b| b.0.clone()).collect();
        let mut chart = ChartBuilder::on(area)
            .caption(&panel.title, ("sans-serif", 15).into_font())
            .margin(12)
            .x_label_area_size(30)
            .y_label_area_size(60)
            .build_cartesian_2d(0f64..names.len().max(1) as f64, 0f64..top)
            .map_err(fail)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(names.len().max(1) * 2 + 1)
            .x_label_formatter(&|x| {
                let i = x.floor() as usize;
                if (x - i as f64 - 0.5).abs() < 0.26 {
                    names.get(i).cloned().unwrap_or_default()
                } else {
                    String::new()
                }
            })
            .y_desc(panel.unit.as_str())
            .label_style(("sans-serif", 11).into_font())
            .draw()
            .map_err(fail)?;
        for (i, (_, median, min, max)) in panel.bars.iter().enumerate() {
            let x = i as f64;
            let color = palette[i % palette.len()];
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(x + 0.15, 0.0), (x + 0.85, *median)],
                    color.mix(0.8).filled(),
                )))
                .map_err(fail)?;
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(x + 0.5, *min), (x + 0.5, *max)],
                    BLACK.stroke_width(1),
                )))
                .map_err(fail)?;
        }
    }
    root.present().map_err(fail)?;
    Ok(())
}
