//! Figure 6.3: source-task utility. Three panels — (a) all curricula, (b) the top 30, (c) the
//! bottom 90 by score — with one row per source task: a dot at the mean score of the category's
//! curricula that contain it, averaged over seeds, and a line of ± one standard deviation over
//! seeds; the 3 highest of each panel in green (the dissertation's colouring). Scores of the test
//! phase when the domain has one (the dissertation's figure uses 1 400 test episodes), else of the
//! training phase.
//!
//! Where the dissertation draws bars, this figure draws dots and intervals: the utilities of one
//! panel lie within a few per cent of each other, so bars would start at an arbitrary value and
//! exaggerate their differences. Source names stand horizontally beside their rows (rotated names
//! under bars were half hidden).

use plotters::prelude::*;

use super::{drawing_error, padded_range, tick_labels, HEIGHT, WIDTH};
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

/// Ticks on each panel's utility axis.
const UTILITY_TICKS: usize = 5;

/// Pixels per character of a source name at the label font, for the width of the name column.
const NAME_CHAR_PIXELS: u32 = 7;

/// Draws the figure; returns (svg, caption).
pub fn draw(report: &ExperimentReport) -> Result<(String, String), ExperimentError> {
    let phase = figure_phase(report);
    let episodes = match phase {
        Phase::Test => report.config.run.settings.test_episodes,
        Phase::Train => report.config.run.settings.target_episodes,
    };
    let caption = format!(
        "Figure 6.3: source task utility, {} ({} phase, {episodes} episodes; dot = mean, line = ± std over {} seeds; green = top 3)",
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
            .titled(&caption, ("sans-serif", 18))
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
            // Row of the source at `index`: the first source on top.
            let row = |index: usize| (count - 1 - index) as f64;
            // The sources with a measurement, by their row.
            let measured: Vec<(usize, &SourceUtilityBar)> = bars
                .iter()
                .copied()
                .enumerate()
                .filter(|(_, bar)| bar.utility.count > 0)
                .collect();
            let longest = names.iter().map(|name| name.chars().count()).max();
            let name_width = longest.unwrap_or(1) as u32 * NAME_CHAR_PIXELS + 16;
            let mut chart = ChartBuilder::on(area)
                .caption(&title, ("sans-serif", 16))
                .margin(12)
                .x_label_area_size(48)
                .y_label_area_size(name_width)
                .build_cartesian_2d(low..high, -0.6..(count as f64 - 0.4))
                .map_err(drawing_error("6.3"))?;
            let utility_label = tick_labels(low, high, UTILITY_TICKS);
            chart
                .configure_mesh()
                .disable_y_mesh()
                .y_labels(count)
                .y_label_formatter(&|value| {
                    let position = value.round();
                    if (value - position).abs() < 0.01 && (0.0..count as f64).contains(&position) {
                        names
                            .get(count - 1 - position as usize)
                            .cloned()
                            .unwrap_or_default()
                    } else {
                        String::new()
                    }
                })
                .y_label_style(("sans-serif", 12))
                .x_labels(UTILITY_TICKS)
                .x_label_formatter(&utility_label)
                .x_desc(format!("utility (mean {} score)", phase.name()))
                .light_line_style(RGBColor(235, 235, 235))
                .draw()
                .map_err(drawing_error("6.3"))?;
            chart
                .draw_series(measured.iter().map(|&(index, bar)| {
                    let (mean, std) = (bar.utility.mean, bar.utility.std);
                    ErrorBar::new_horizontal(
                        row(index),
                        mean - std,
                        mean,
                        mean + std,
                        BLACK.stroke_width(1),
                        8,
                    )
                }))
                .map_err(drawing_error("6.3"))?;
            chart
                .draw_series(measured.iter().map(|&(index, bar)| {
                    let colour = if green.contains(&index) { GREEN } else { GREY };
                    Circle::new((bar.utility.mean, row(index)), 6, colour.filled())
                }))
                .map_err(drawing_error("6.3"))?;
        }
        root.present().map_err(drawing_error("6.3"))?;
    }
    Ok((svg, caption))
}
