//! Figures 6.6 (Block Dude) / 6.8 (KeyCorridor): the test-phase learning curves after the
//! curriculum each compared generator returns at the fixed budget, after no curriculum
//! (`untrained`) and after the worst test-phase curriculum (`worst`). x = test episode, y = the
//! episode's return (mean over the target test tasks), averaged over seeds.
//!
//! Drawn for the eye, stated in the caption: each curve is a centred moving mean over
//! [`SMOOTHING_EPISODES`] episodes (a single episode's return swings by tens of points), with a
//! light band of the 95 % interval of the seed mean (± 1.96 standard errors, smoothed alike; a
//! ± std band over seeds covers every curve and hides their differences), at most
//! [`MAX_POINTS`] points per curve. Series equal on every seed (two generators that returned the
//! same curriculum on each seed) are drawn once and named together, so none hides under another.
//! The CSV keeps every episode, unsmoothed.

use cursus_results::trace_figure::draw_legend;
use plotters::prelude::*;

use super::{drawing_error, padded_range, short_number, tick_labels, HEIGHT, PALETTE, WIDTH};
use crate::experiment::error::ExperimentError;
use crate::experiment::statistics::MeanStd;
use crate::experiment::ExperimentReport;

/// Tick labels on each axis.
const AXIS_TICKS: usize = 8;

/// Most points drawn per curve.
pub const MAX_POINTS: usize = 300;

/// Episodes in each curve's centred moving mean.
pub const SMOOTHING_EPISODES: usize = 25;

/// The 95 % normal quantile: the band is ± this many standard errors of the seed mean.
const Z_95: f64 = 1.96;

/// (episode, smoothed mean, smoothed half-width of the 95 % interval of the seed mean) for at
/// most [`MAX_POINTS`] episodes (1-based, evenly spaced): the centred moving mean over
/// [`SMOOTHING_EPISODES`] episodes, truncated at both ends, of the episodes measured.
pub fn smoothed(episodes: &[MeanStd]) -> Vec<(f64, f64, f64)> {
    let half = SMOOTHING_EPISODES / 2;
    let stride = episodes.len().div_ceil(MAX_POINTS).max(1);
    (0..episodes.len())
        .step_by(stride)
        .filter_map(|episode| {
            let window =
                &episodes[episode.saturating_sub(half)..(episode + half + 1).min(episodes.len())];
            let present: Vec<&MeanStd> = window.iter().filter(|value| value.count > 0).collect();
            if present.is_empty() {
                return None;
            }
            let n = present.len() as f64;
            let mean = present.iter().map(|value| value.mean).sum::<f64>() / n;
            let half_width = present
                .iter()
                .map(|value| Z_95 * value.std / (value.count as f64).sqrt())
                .sum::<f64>()
                / n;
            Some(((episode + 1) as f64, mean, half_width))
        })
        .collect()
}

/// The series' groups of equal series: per seed, the series' curves are the same. Each group
/// lists indices into `series` in their order; the first of a group is drawn.
fn identical_groups(report: &ExperimentReport, series: &[&str]) -> Vec<Vec<usize>> {
    let per_seed = |name: &str| -> Vec<Option<&Vec<f64>>> {
        report
            .seeds
            .iter()
            .map(|seed| {
                seed.learning_curves
                    .iter()
                    .find(|curve| curve.series == name)
                    .map(|curve| &curve.curve)
            })
            .collect()
    };
    let curves: Vec<Vec<Option<&Vec<f64>>>> = series.iter().map(|name| per_seed(name)).collect();
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for index in 0..series.len() {
        match groups
            .iter_mut()
            .find(|group| curves[group[0]] == curves[index])
        {
            Some(group) => group.push(index),
            None => groups.push(vec![index]),
        }
    }
    groups
}

/// The legend label of a series: its name, and its curriculum when every seed returned the same.
fn label(report: &ExperimentReport, series: &str) -> String {
    let curricula: Vec<&Vec<u16>> = report
        .seeds
        .iter()
        .filter_map(|seed| {
            seed.learning_curves
                .iter()
                .find(|curve| curve.series == series)
                .map(|curve| &curve.curriculum)
        })
        .collect();
    let names = &report.config.run.task_set.source_names;
    match curricula.first() {
        Some(first) if curricula.iter().all(|other| other == first) => {
            let text: Vec<String> = first
                .iter()
                .map(|&task| names.get(task as usize).cloned().unwrap_or_default())
                .collect();
            let text = if text.is_empty() {
                "no curriculum".to_string()
            } else {
                text.join(" > ")
            };
            format!("{series} ({text})")
        }
        Some(_) => format!("{series} (curriculum varies by seed)"),
        None => series.to_string(),
    }
}

/// One drawn point of a learning curve: (episode, mean, half-width of its band).
type SmoothedPoint = (f64, f64, f64);

/// Draws the figure, or `None` without learning curves (no test phase).
pub fn draw(
    report: &ExperimentReport,
    number: &'static str,
) -> Result<Option<(String, String)>, ExperimentError> {
    let curves = &report.aggregates.learning_curves;
    if curves.is_empty() {
        return Ok(None);
    }
    let caption = format!(
        "Figure {number}: test-phase learning curves after each generator's curriculum at the fixed budget {} {} (mean of {} seeds, moving mean of {SMOOTHING_EPISODES} episodes; band: 95 % interval)",
        short_number(report.config.fixed_budget as f64),
        report.config.run.unit.name(),
        report.seeds.len()
    );
    let names: Vec<&str> = curves.iter().map(|curve| curve.series.as_str()).collect();
    let series: Vec<(String, Vec<SmoothedPoint>)> = identical_groups(report, &names)
        .into_iter()
        .map(|group| {
            let first = &curves[group[0]];
            let label = if group.len() == 1 {
                label(report, &first.series)
            } else {
                let together: Vec<&str> = group.iter().map(|&index| names[index]).collect();
                format!(
                    "{} (identical on every seed)",
                    label(report, &together.join(" = "))
                )
            };
            (label, smoothed(&first.episodes))
        })
        .collect();
    let x_high = series
        .iter()
        .flat_map(|(_, points)| points.iter().map(|point| point.0))
        .fold(1.0f64, f64::max);
    let (low, high) = padded_range(
        series
            .iter()
            .flat_map(|(_, points)| points.iter().flat_map(|&(_, m, s)| [m - s, m + s])),
    );
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE).map_err(drawing_error(number))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(&caption, ("sans-serif", 16))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(80)
            .build_cartesian_2d(0.0..x_high * 1.01, low..high)
            .map_err(drawing_error(number))?;
        chart
            .configure_mesh()
            .x_desc("test episode (learning continues; mean over the target test tasks)")
            .y_desc("return per episode")
            .x_labels(AXIS_TICKS)
            .y_labels(AXIS_TICKS)
            .x_label_formatter(&tick_labels(0.0, x_high, AXIS_TICKS))
            .y_label_formatter(&tick_labels(low, high, AXIS_TICKS))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(drawing_error(number))?;
        for (index, (name, points)) in series.iter().enumerate() {
            let colour = PALETTE[index % PALETTE.len()];
            let band: Vec<(f64, f64)> = points
                .iter()
                .map(|&(x, m, s)| (x, m + s))
                .chain(points.iter().rev().map(|&(x, m, s)| (x, m - s)))
                .collect();
            chart
                .draw_series(std::iter::once(Polygon::new(
                    band,
                    colour.mix(0.12).filled(),
                )))
                .map_err(drawing_error(number))?;
            let style = colour.stroke_width(2);
            chart
                .draw_series(LineSeries::new(
                    points.iter().map(|&(x, m, _)| (x, m)),
                    style,
                ))
                .map_err(drawing_error(number))?
                .label(name.clone())
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 22, y)], style));
        }
        draw_legend(&mut chart).map_err(drawing_error(number))?;
        root.present().map_err(drawing_error(number))?;
    }
    Ok(Some((svg, caption)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn constant(episodes: usize, mean: f64) -> Vec<MeanStd> {
        (0..episodes)
            .map(|_| MeanStd {
                mean,
                std: 2.0,
                count: 4,
            })
            .collect()
    }

    #[test]
    fn long_curves_are_smoothed_and_thinned_to_at_most_max_points() {
        let episodes: Vec<MeanStd> = (0..1400)
            .map(|episode| MeanStd {
                mean: episode as f64,
                std: 2.0,
                count: 4,
            })
            .collect();
        let points = smoothed(&episodes);
        // 1400 episodes, every ceil(1400 / 300) = 5th drawn: episodes 1, 6, 11, …: 280 points.
        assert_eq!(points.len(), 280);
        // Episode 1 (index 0): the window holds indices 0..=12, mean 6; the band is
        // 1.96 · 2 / √4 = 1.96.
        assert_eq!((points[0].0, points[0].1), (1.0, 6.0));
        assert!((points[0].2 - 1.96).abs() < 1e-9, "{:?}", points[0]);
        // Index 100 (episode 101): the centred window 88..=112 has mean 100.
        assert_eq!(points[20].0, 101.0);
        assert!((points[20].1 - 100.0).abs() < 1e-9);
        assert_eq!(smoothed(&episodes[..10]).len(), 10);
    }

    #[test]
    fn a_jump_is_smoothed_over_the_stated_window_only() {
        let mut episodes = constant(100, 0.0);
        episodes.extend(constant(100, 100.0));
        let points = smoothed(&episodes);
        let at = |episode: f64| points.iter().find(|point| point.0 == episode).unwrap().1;
        // 12 episodes either side of the jump are mixed; further away the curve is flat.
        assert_eq!(at(88.0), 0.0);
        assert!(at(100.0) > 0.0 && at(101.0) < 100.0);
        assert_eq!(at(113.0), 100.0);
    }
}
