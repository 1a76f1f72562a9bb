//! Utility-vs-budget figures: 6.4 (the top 3 of the 25 generators by train-phase utility area) and
//! 6.5 / 6.7 (the compared generators). Panel (a) the training phase (train score of the returned
//! curriculum), panel (b) the test phase (its test score); x = the budget in the experiment's unit,
//! y = the seed mean with ± one sample standard deviation error bars; dashed lines = the seed means
//! of the best, worst and empty curriculum of the phase (with `--verify-seeds`, the test panel adds
//! the verified best V(B) and the held-out best).

use cursus_results::trace_figure::{draw_legend, line_chart};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::{budget_axis, drawing_error, padded_range, tick_labels, HEIGHT, PALETTE};
use super::{REFERENCE_COLOURS, WIDTH};
use crate::experiment::aggregate::TOP_GENERATORS;
use crate::experiment::error::ExperimentError;
use crate::experiment::seed_report::Phase;
use crate::experiment::ExperimentReport;

/// The tick labels [`line_chart`] draws on each axis.
const AXIS_TICKS: usize = 8;

/// One curve: a label and (budget, mean, std) points.
struct Curve {
    label: String,
    points: Vec<(f64, f64, f64)>,
}

fn curves(report: &ExperimentReport, generators: &[(String, String)], phase: Phase) -> Vec<Curve> {
    generators
        .iter()
        .filter_map(|(name, label)| {
            let curve = report
                .aggregates
                .utility_vs_budget
                .iter()
                .find(|curve| &curve.generator == name && curve.phase == phase)?;
            Some(Curve {
                label: label.clone(),
                points: curve
                    .points
                    .iter()
                    .filter(|point| point.score.count > 0)
                    .map(|point| (point.budget as f64, point.score.mean, point.score.std))
                    .collect(),
            })
        })
        .collect()
}

/// The phase's reference lines: the seed means of its best, worst and empty curriculum; in the
/// test phase with `--verify-seeds` also the verified best V(B) and, for K ≥ 2, the held-out best
/// V(empty) + H (design.md §8), between which the best a generator can be told to reach lies —
/// the in-seed best is then labelled as such, since it is the most biased of the three.
fn references(report: &ExperimentReport, phase: Phase) -> Vec<(String, f64)> {
    let verification = report
        .aggregates
        .verification
        .as_ref()
        .filter(|_| phase == Phase::Test);
    let mut lines: Vec<(String, f64)> = ["best", "worst", "empty"]
        .iter()
        .filter_map(|name| {
            let line = report
                .aggregates
                .references
                .iter()
                .find(|line| line.phase == phase && line.reference == *name)?;
            let label = match (*name, verification) {
                ("best", Some(_)) => format!("best curriculum, in-seed ({:.0})", line.score.mean),
                _ => format!("{name} curriculum ({:.0})", line.score.mean),
            };
            Some((label, line.score.mean))
        })
        .collect();
    if let Some(verification) = verification {
        lines.push((
            format!("verified best V(B) ({:.0})", verification.best.mean),
            verification.best.mean,
        ));
        if let Some(held_out) = &verification.held_out_gain {
            let value = verification.empty.mean + held_out.mean;
            lines.push((format!("held-out best ({value:.0})"), value));
        }
    }
    lines
}

fn panel(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    title: &str,
    x_desc: &str,
    y_desc: &str,
    curves: &[Curve],
    references: &[(String, f64)],
) -> Result<(), DrawingAreaErrorKind<std::io::Error>> {
    let x_high = curves
        .iter()
        .flat_map(|curve| curve.points.iter().map(|point| point.0))
        .fold(1.0f64, f64::max);
    let (y_low, y_high) = padded_range(
        curves
            .iter()
            .flat_map(|curve| {
                curve
                    .points
                    .iter()
                    .flat_map(|&(_, mean, std)| [mean - std, mean + std])
            })
            .chain(references.iter().map(|reference| reference.1)),
    );
    let mut chart = line_chart(
        area,
        title,
        x_high,
        (y_low, y_high),
        (x_desc, y_desc),
        (
            &tick_labels(0.0, x_high, AXIS_TICKS),
            &tick_labels(y_low, y_high, AXIS_TICKS),
        ),
    )?;
    for ((label, value), colour) in references.iter().zip(REFERENCE_COLOURS) {
        let style = colour.stroke_width(2);
        chart
            .draw_series(DashedLineSeries::new(
                [(0.0, *value), (x_high * 1.02, *value)],
                8,
                6,
                style,
            ))?
            .label(label.clone())
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 22, y)], style));
    }
    for (index, curve) in curves.iter().enumerate() {
        let colour = PALETTE[index % PALETTE.len()];
        let style = colour.stroke_width(2);
        chart
            .draw_series(LineSeries::new(
                curve.points.iter().map(|&(x, mean, _)| (x, mean)),
                style,
            ))?
            .label(curve.label.clone())
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 22, y)], style));
        chart.draw_series(curve.points.iter().map(|&(x, mean, std)| {
            ErrorBar::new_vertical(x, mean - std, mean, mean + std, colour.stroke_width(1), 6)
        }))?;
    }
    draw_legend(&mut chart)?;
    Ok(())
}

/// Draws a two-panel (train, test) figure of `generators` = (name, legend label).
fn draw(
    report: &ExperimentReport,
    number: &'static str,
    title: &str,
    generators: &[(String, String)],
) -> Result<String, ExperimentError> {
    let has_test = report
        .aggregates
        .references
        .iter()
        .any(|line| line.phase == Phase::Test);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE).map_err(drawing_error(number))?;
        let root = root
            .titled(title, ("sans-serif", 22))
            .map_err(drawing_error(number))?;
        let panels = if has_test {
            root.split_evenly((1, 2))
        } else {
            vec![root.clone()]
        };
        let x_desc = budget_axis(report);
        let run = &report.config.run;
        let e_train = run.settings.target_episodes;
        let e_test = run.settings.test_episodes;
        let phases = [
            (
                Phase::Train,
                format!("(a) training phase ({e_train} episodes per target training task)"),
                "train score (sum of returns)".to_string(),
            ),
            (
                Phase::Test,
                format!("(b) test phase ({e_test} episodes per target test task)"),
                "test score (sum of returns)".to_string(),
            ),
        ];
        for (area, (phase, panel_title, y_desc)) in panels.iter().zip(phases) {
            panel(
                area,
                &panel_title,
                &x_desc,
                &y_desc,
                &curves(report, generators, phase),
                &references(report, phase),
            )
            .map_err(drawing_error(number))?;
        }
        root.present().map_err(drawing_error(number))?;
    }
    Ok(svg)
}

fn seeds_phrase(report: &ExperimentReport) -> String {
    format!(
        "mean ± std over {} seeds; {}",
        report.seeds.len(),
        report.config.run.task_set.kind.name()
    )
}

/// The most generators a legend entry names as tied; beyond it the entry counts the rest
/// (`ranking_with_ties.csv` lists them all), so that it fits the panel.
const TIED_NAMES_SHOWN: usize = 2;

/// `A, B` or, with more than [`TIED_NAMES_SHOWN`], `A, B and 17 others`.
fn tied_names(names: &[String]) -> String {
    if names.len() <= TIED_NAMES_SHOWN {
        return names.join(", ");
    }
    format!(
        "{} and {} others",
        names[..TIED_NAMES_SHOWN].join(", "),
        names.len() - TIED_NAMES_SHOWN
    )
}

/// Figure 6.4: the top 3 generators by train-phase utility area (ties named in the legend).
pub fn draw_top3(report: &ExperimentReport) -> Result<(String, String), ExperimentError> {
    let tied = &report.aggregates.ranking_ties;
    let generators: Vec<(String, String)> = report
        .aggregates
        .ranking
        .iter()
        .take(TOP_GENERATORS)
        .map(|ranked| {
            let label = match tied.iter().find(|tie| tie.generator == ranked.generator) {
                Some(tie) if !tie.identical_to.is_empty() => format!(
                    "{}. {} (tied: identical to {})",
                    tie.rank,
                    ranked.generator,
                    tied_names(&tie.identical_to)
                ),
                Some(tie) => format!("{}. {}", tie.rank, ranked.generator),
                None => ranked.generator.clone(),
            };
            (ranked.generator.clone(), label)
        })
        .collect();
    let title = format!(
        "Figure 6.4: top {TOP_GENERATORS} of {} generators by train-phase utility ({})",
        report.config.generators.len(),
        seeds_phrase(report)
    );
    let svg = draw(report, "6.4", &title, &generators)?;
    Ok((svg, title))
}

/// Figure 6.5 (Block Dude) or 6.7 (KeyCorridor): the compared generators.
pub fn draw_compared(
    report: &ExperimentReport,
    number: &'static str,
) -> Result<(String, String), ExperimentError> {
    let generators: Vec<(String, String)> = report
        .config
        .compared
        .iter()
        .map(|generator| (generator.to_string(), generator.to_string()))
        .collect();
    let title = format!(
        "Figure {number}: generated curriculum utility vs training budget ({})",
        seeds_phrase(report)
    );
    let svg = draw(report, number, &title, &generators)?;
    Ok((svg, title))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_long_tie_is_counted_not_listed() {
        let names = |n: usize| (1..=n).map(|i| format!("G{i}")).collect::<Vec<_>>();
        assert_eq!(tied_names(&names(1)), "G1");
        assert_eq!(tied_names(&names(2)), "G1, G2");
        assert_eq!(tied_names(&names(19)), "G1, G2 and 17 others");
    }
}
