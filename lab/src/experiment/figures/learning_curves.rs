//! Figures 6.6 (Block Dude) / 6.8 (KeyCorridor): the test-phase learning curves after the
//! curriculum each compared generator returns at the fixed budget, after no curriculum
//! (`untrained`) and after the worst test-phase curriculum (`worst`). x = test episode, y = the
//! episode's return (mean over the target test tasks), seed mean with a ± one standard deviation
//! band (the dissertation omits error bars "for readability"; the band is light). Long curves are
//! drawn in at most [`MAX_POINTS`] bins, each the mean of its episodes' seed means and deviations;
//! the CSV keeps every episode.

use cursus_results::trace_figure::draw_legend;
use plotters::prelude::*;

use super::{drawing_error, padded_range, short_number, HEIGHT, PALETTE, WIDTH};
use crate::experiment::error::ExperimentError;
use crate::experiment::statistics::MeanStd;
use crate::experiment::ExperimentReport;

/// Most points drawn per curve.
pub const MAX_POINTS: usize = 300;

/// (episode at the bin's centre, mean, std) of at most `MAX_POINTS` bins.
pub fn binned(episodes: &[MeanStd]) -> Vec<(f64, f64, f64)> {
    let width = episodes.len().div_ceil(MAX_POINTS).max(1);
    episodes
        .chunks(width)
        .enumerate()
        .filter_map(|(bin, chunk)| {
            let present: Vec<&MeanStd> = chunk.iter().filter(|value| value.count > 0).collect();
            if present.is_empty() {
                return None;
            }
            let n = present.len() as f64;
            let mean = present.iter().map(|value| value.mean).sum::<f64>() / n;
            let std = present.iter().map(|value| value.std).sum::<f64>() / n;
            let centre = (bin * width) as f64 + (chunk.len() as f64 + 1.0) / 2.0;
            Some((centre, mean, std))
        })
        .collect()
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

/// One bin of a learning curve: (episode, mean, standard deviation).
type BinnedPoint = (f64, f64, f64);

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
        "Figure {number}: test-phase learning curves after each generator's curriculum at the fixed budget {} {} (mean ± std over {} seeds)",
        short_number(report.config.fixed_budget as f64),
        report.config.run.unit.name(),
        report.seeds.len()
    );
    let series: Vec<(String, Vec<BinnedPoint>)> = curves
        .iter()
        .map(|curve| (label(report, &curve.series), binned(&curve.episodes)))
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
            .caption(&caption, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(80)
            .build_cartesian_2d(0.0..x_high * 1.01, low..high)
            .map_err(drawing_error(number))?;
        chart
            .configure_mesh()
            .x_desc("test episode (learning continues; mean over the target test tasks)")
            .y_desc("return per episode")
            .x_label_formatter(&|value| short_number(*value))
            .y_label_formatter(&|value| short_number(*value))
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

    #[test]
    fn long_curves_are_binned_to_at_most_max_points() {
        let episodes: Vec<MeanStd> = (0..1400)
            .map(|episode| MeanStd {
                mean: episode as f64,
                std: 1.0,
                count: 3,
            })
            .collect();
        let points = binned(&episodes);
        // 1400 episodes in bins of ceil(1400 / 300) = 5: 280 bins; the first covers episodes 1-5.
        assert_eq!(points.len(), 280);
        assert_eq!(points[0], (3.0, 2.0, 1.0));
        let short = binned(&episodes[..10]);
        assert_eq!(short.len(), 10);
    }
}
