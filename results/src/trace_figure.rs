//! The anytime trace of one run as an SVG figure, written beside the results JSON as
//! `<results stem>.trace.svg`: the best score so far (a step line) against the budget spent, with
//! every evaluation's own score as a dot at its cumulative cost. Drawn with `plotters` (SVG backend,
//! no font files needed).

use plotters::coord::types::RangedCoordf64;
use plotters::coord::{CoordTranslate, Shift};
use plotters::prelude::*;

use crate::results_file::EvaluationRecord;

/// Figure size in pixels.
const SIZE: (u32, u32) = (900, 540);
/// The best-so-far line.
const LINE: RGBColor = RGBColor(31, 119, 180);
/// The evaluations' dots.
const DOTS: RGBColor = RGBColor(170, 170, 170);

/// Why the figure could not be drawn.
#[derive(Debug, thiserror::Error)]
#[error("cannot draw the anytime trace figure: {0}")]
pub struct FigureError(String);

/// The SVG text of the anytime trace of `evaluations`; `unit` labels the x axis.
pub fn trace_figure(
    title: &str,
    unit: &str,
    evaluations: &[EvaluationRecord],
) -> Result<String, FigureError> {
    let mut svg = String::new();
    draw(&mut svg, title, unit, evaluations).map_err(|error| FigureError(error.to_string()))?;
    Ok(svg)
}

fn draw(
    svg: &mut String,
    title: &str,
    unit: &str,
    evaluations: &[EvaluationRecord],
) -> Result<(), DrawingAreaErrorKind<std::io::Error>> {
    let root = SVGBackend::with_string(svg, SIZE).into_drawing_area();
    root.fill(&WHITE)?;
    let x_high = evaluations
        .last()
        .map_or(1.0, |last| last.cumulative_cost as f64)
        .max(1.0);
    let (y_low, y_high) = score_range(evaluations);
    let x_desc = format!("budget spent ({unit})");
    let mut chart = line_chart(
        &root,
        title,
        x_high,
        (y_low, y_high),
        (&x_desc, "score"),
        (&|value| axis_number(*value), &|value| axis_number(*value)),
    )?;
    chart
        .draw_series(evaluations.iter().map(|record| {
            Circle::new(
                (record.cumulative_cost as f64, record.result.score),
                2,
                DOTS.filled(),
            )
        }))?
        .label("evaluation")
        .legend(|(x, y)| Circle::new((x + 11, y), 3, DOTS.filled()));
    chart
        .draw_series(LineSeries::new(
            best_steps(evaluations),
            LINE.stroke_width(2),
        ))?
        .label("best so far")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 22, y)], LINE.stroke_width(2)));
    draw_legend(&mut chart)?;
    root.present()?;
    Ok(())
}

/// The chart of every Cursus line figure (this one and the budget curves of `cursus experiment`):
/// `title` above; x from 0 to 2 % past `x_high`, y over `y_range`; the axes described by
/// `descriptions` (x, y) and labelled eight times each by `labels` (x, y), over a light grey grid.
pub fn line_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    title: &str,
    x_high: f64,
    y_range: (f64, f64),
    descriptions: (&str, &str),
    labels: (&TickLabel<'_>, &TickLabel<'_>),
) -> Result<LineChart<'a, DB>, DrawingAreaErrorKind<DB::ErrorType>> {
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .build_cartesian_2d(0.0..x_high * 1.02, y_range.0..y_range.1)?;
    chart
        .configure_mesh()
        .x_desc(descriptions.0)
        .y_desc(descriptions.1)
        .x_labels(8)
        .y_labels(8)
        .x_label_formatter(labels.0)
        .y_label_formatter(labels.1)
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    Ok(chart)
}

/// How an axis writes the number at a tick.
pub type TickLabel<'a> = dyn Fn(&f64) -> String + 'a;

/// A chart of [`line_chart`]: both axes continuous.
pub type LineChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Draws the legend of `chart` as every Cursus figure does (this one and the chapter-6 figures of
/// `cursus experiment`): lower right, on a translucent white box with a grey border.
pub fn draw_legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(160, 160, 160))
        .label_font(("sans-serif", 13))
        .draw()
}

/// An axis label: whole numbers from 100 on, two decimals below.
fn axis_number(value: f64) -> String {
    if value.abs() >= 100.0 {
        format!("{value:.0}")
    } else {
        format!("{value:.2}")
    }
}

/// The best-so-far step line: it holds each best until the cost at which a better one is found.
fn best_steps(evaluations: &[EvaluationRecord]) -> Vec<(f64, f64)> {
    let mut points: Vec<(f64, f64)> = Vec::with_capacity(2 * evaluations.len());
    for record in evaluations {
        let x = record.cumulative_cost as f64;
        match points.last() {
            Some(&(_, previous)) if previous == record.best_score_so_far => {
                points.push((x, previous))
            }
            Some(&(_, previous)) => points.extend([(x, previous), (x, record.best_score_so_far)]),
            None => points.push((x, record.best_score_so_far)),
        }
    }
    points
}

/// The y range: every score, padded by 5 % (a flat or empty trace gets a unit range).
fn score_range(evaluations: &[EvaluationRecord]) -> (f64, f64) {
    let (low, high) = evaluations
        .iter()
        .map(|record| record.result.score)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(low, high), score| {
            (low.min(score), high.max(score))
        });
    if !low.is_finite() || !high.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((high - low) * 0.05).max(0.5);
    (low - pad, high + pad)
}

#[cfg(test)]
mod tests {
    use super::*;
    use cursus_common::node_result::NodeResult;

    fn record(cumulative_cost: u64, score: f64, best_score_so_far: f64) -> EvaluationRecord {
        EvaluationRecord {
            index: 0,
            curriculum: Vec::new(),
            result: NodeResult {
                score,
                ..NodeResult::default()
            },
            cost: 0,
            cumulative_cost,
            best_score_so_far,
            from_cache: false,
        }
    }

    /// Scores 1, 0.5, 3 at cumulative costs 10, 25, 40.
    fn three_evaluations() -> [EvaluationRecord; 3] {
        [
            record(10, 1.0, 1.0),
            record(25, 0.5, 1.0),
            record(40, 3.0, 3.0),
        ]
    }

    #[test]
    fn the_best_line_steps_up_only_where_a_better_node_is_found() {
        let trace = three_evaluations();
        // (10, 1) starts it; at 25 the best stays 1; it holds 1 up to 40, then rises to 3.
        assert_eq!(
            best_steps(&trace),
            [(10.0, 1.0), (25.0, 1.0), (40.0, 1.0), (40.0, 3.0)]
        );
    }

    #[test]
    fn the_figure_is_an_svg_with_one_dot_per_evaluation() {
        let trace = three_evaluations();
        let svg = trace_figure("run abc", "steps", &trace).unwrap();
        assert!(svg.starts_with("<svg"), "{}", &svg[..60]);
        assert!(svg.contains("budget spent (steps)") && svg.contains("best so far"));
        // Three evaluation dots plus the legend's dot.
        assert_eq!(svg.matches("<circle").count(), 4, "{svg}");
        let empty = trace_figure("empty", "steps", &[]).unwrap();
        assert!(empty.contains("</svg>"));
    }
}
