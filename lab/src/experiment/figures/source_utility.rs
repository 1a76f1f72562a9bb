//! Figure 6.3: source-task utility. Three panels — (a) all curricula, (b) the top 30, (c) the
//! bottom 90 by score — with one bar per source task: the mean score of the category's curricula
//! that contain it, averaged over seeds, ± one standard deviation over seeds; the 3 highest bars of
//! each panel in green (the dissertation's colouring). Scores of the test phase when the domain has
//! one (the dissertation's figure uses 1 400 test episodes), else of the training phase.

use plotters::prelude::*;

use super::{drawing_error, padded_range, short_number, HEIGHT, WIDTH};
use crate::experiment::aggregate::SourceUtilityBar;
use crate::experiment::error::ExperimentError;
use crate::experiment::seed_report::{Phase, BOTTOM_CURRICULA, TOP_CURRICULA};
use crate::experiment::ExperimentReport;

const GREEN: RGBColor = RGBColor(60, 160, 60);
const GREY: RGBColor = RGBColor(120, 140, 170);

/// The phase the figure uses: test if present.
pub fn figure_phase(report: &ExperimentReport) -> Phase {
    if report
        .aggregates
        .source_utility
        .iter()
        .any(|bar| bar.phase == Phase::Test)
    {
        Phase::Test
    } else {
        Phase::Train
    }
}

/// The indices (into `bars`) of the 3 highest utilities.
pub fn top_three(bars: &[&SourceUtilityBar]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..bars.len())
        .filter(|&index| bars[index].utility.count > 0)
        .collect();
    order.sort_by(|&a, &b| bars[b].utility.mean.total_cmp(&bars[a].utility.mean));
    order.truncate(3);
    order
}

/// Draws the figure; returns (svg, caption).
pub fn draw(report: &ExperimentReport) -> Result<(String, String), ExperimentError> {
    let phase = figure_phase(report);
    let episodes = match phase {
        Phase::Test => report.config.run.settings.test_episodes,
        Phase::Train => report.config.run.settings.target_episodes,
    };
    let caption = format!(
        "Figure 6.3: source task utility, {} ({} phase, {episodes} episodes; mean ± std over {} seeds; green = top 3)",
        report.config.run.task_set.kind.name(),
        phase.name(),
        report.seeds.len()
    );
    let categories = [
        ("all", "(a) all curricula".to_string()),
        ("top30", format!("(b) top {TOP_CURRICULA} curricula")),
        (
            "bottom90",
            format!("(c) bottom {BOTTOM_CURRICULA} curricula"),
        ),
    ];
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE).map_err(drawing_error("6.3"))?;
        let root = root
            .titled(&caption, ("sans-serif", 20))
            .map_err(drawing_error("6.3"))?;
        let panels = root.split_evenly((1, 3));
        for (area, (category, title)) in panels.iter().zip(categories) {
            let bars: Vec<&SourceUtilityBar> = report
                .aggregates
                .source_utility
                .iter()
                .filter(|bar| bar.phase == phase && bar.category == category)
                .collect();
            let green = top_three(&bars);
            let (low, high) = padded_range(bars.iter().flat_map(|bar| {
                [
                    bar.utility.mean - bar.utility.std,
                    bar.utility.mean + bar.utility.std,
                ]
            }));
            let names: Vec<String> = bars.iter().map(|bar| bar.source_name.clone()).collect();
            let count = bars.len().max(1);
            // The bars with a measurement, by their position on the x axis.
            let measured: Vec<(usize, &SourceUtilityBar)> = bars
                .iter()
                .copied()
                .enumerate()
                .filter(|(_, bar)| bar.utility.count > 0)
                .collect();
            let mut chart = ChartBuilder::on(area)
                .caption(&title, ("sans-serif", 18))
                .margin(10)
                .x_label_area_size(70)
                .y_label_area_size(70)
                .build_cartesian_2d(-0.6..(count as f64 - 0.4), low..high)
                .map_err(drawing_error("6.3"))?;
            chart
                .configure_mesh()
                .disable_x_mesh()
                .x_labels(count)
                .x_label_formatter(&|value| {
                    let index = value.round();
                    if (value - index).abs() < 0.01 && index >= 0.0 {
                        names.get(index as usize).cloned().unwrap_or_default()
                    } else {
                        String::new()
                    }
                })
                .x_label_style(
                    ("sans-serif", 12)
                        .into_font()
                        .transform(FontTransform::Rotate90),
                )
                .y_desc(format!("utility (mean {} score)", phase.name()))
                .y_label_formatter(&|value| short_number(*value))
                .x_desc("source task")
                .draw()
                .map_err(drawing_error("6.3"))?;
            chart
                .draw_series(measured.iter().map(|&(index, bar)| {
                    let colour = if green.contains(&index) { GREEN } else { GREY };
                    let x = index as f64;
                    Rectangle::new(
                        [(x - 0.35, low), (x + 0.35, bar.utility.mean)],
                        colour.filled(),
                    )
                }))
                .map_err(drawing_error("6.3"))?;
            chart
                .draw_series(measured.iter().map(|&(index, bar)| {
                    let (mean, std) = (bar.utility.mean, bar.utility.std);
                    ErrorBar::new_vertical(
                        index as f64,
                        mean - std,
                        mean,
                        mean + std,
                        BLACK.stroke_width(1),
                        8,
                    )
                }))
                .map_err(drawing_error("6.3"))?;
        }
        root.present().map_err(drawing_error("6.3"))?;
    }
    Ok((svg, caption))
}
