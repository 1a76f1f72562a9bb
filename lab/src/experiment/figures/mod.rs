//! The chapter-6 figures as SVG files, drawn with `plotters` (SVG backend, its built-in font
//! metrics: no font files or system libraries). Laid out like the dissertation's:
//! - figure 6.3 ([`source_utility`]): source-task utility bars (all curricula, top 30, bottom 90),
//!   mean ± std over seeds, the top 3 of each category in green;
//! - figures 6.4 (top 3 of the 25 generators), 6.5 (Block Dude) / 6.7 (KeyCorridor) (the compared
//!   generators) ([`budget_curves`]): utility vs budget in the training and the test phase, mean ±
//!   std error bars over seeds, with the best, worst and empty curriculum as dashed lines;
//! - figures 6.6 (Block Dude) / 6.8 (KeyCorridor) ([`learning_curves`]): the test-phase learning
//!   curves at the fixed budget, mean ± std band over seeds, untrained and worst as references.
//!
//! One file per figure (both phases side by side in one file). The synthetic domain has no test
//! phase: its figures have the training panel only and there is no learning-curve figure.

pub mod budget_curves;
pub mod learning_curves;
pub mod source_utility;

use std::path::Path;

use cursus_common::registry::DomainKind;
use plotters::style::RGBColor;

use super::error::ExperimentError;
use super::ExperimentReport;

/// Width of a two-panel figure, pixels.
pub const WIDTH: u32 = 1400;
/// Height of a figure, pixels.
pub const HEIGHT: u32 = 560;

/// Series colours, in order: the Okabe–Ito palette (colour-blind safe) as its published hex
/// codes, then grey.
pub const PALETTE: [RGBColor; 7] = hex_colours([
    0x0072B2, 0xD55E00, 0x009E73, 0xCC79A7, 0xE69F00, 0x56B4E9, 0x787878,
]);

/// Reference-line colours: best, worst, empty, then the verified references of the test phase
/// (`--verify-seeds`): V(B) and the held-out best.
pub const REFERENCE_COLOURS: [RGBColor; 5] =
    hex_colours([0x008200, 0xC80000, 0x3C3C3C, 0x8C3CAA, 0xE68C00]);

/// The colours of `0xRRGGBB` codes.
const fn hex_colours<const N: usize>(codes: [u32; N]) -> [RGBColor; N] {
    let mut colours = [RGBColor(0, 0, 0); N];
    let mut index = 0;
    while index < N {
        let [_, red, green, blue] = codes[index].to_be_bytes();
        colours[index] = RGBColor(red, green, blue);
        index += 1;
    }
    colours
}

/// A figure written to the output directory.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Figure {
    /// The dissertation's figure number, e.g. `6.5`.
    pub number: &'static str,
    /// The file name in the output directory.
    pub file: String,
    /// One-line caption.
    pub caption: String,
}

/// The unit of a budget axis.
pub fn budget_axis(report: &ExperimentReport) -> String {
    format!("training budget ({})", report.config.run.unit.name())
}

/// A short number for tick labels: 1.2M, 350k, 12.
pub fn short_number(value: f64) -> String {
    let magnitude = value.abs();
    if magnitude >= 1e9 {
        format!("{:.3}G", value / 1e9)
    } else if magnitude >= 1e6 {
        format!("{:.2}M", value / 1e6)
    } else if magnitude >= 1e4 {
        format!("{:.0}k", value / 1e3)
    } else if magnitude >= 100.0 {
        format!("{value:.0}")
    } else {
        format!("{value:.1}")
    }
}

/// The labels of an axis from `low` to `high` that shows at most `ticks` tick labels: each in
/// the unit of the axis's largest magnitude (k above 10 000, M above a million, as
/// [`short_number`]), with as many decimals as the step between ticks needs, so that neighbouring
/// labels always differ (`45.9k 46.0k 46.1k`, where [`short_number`] would write `46k` three
/// times). Plotters places at most `ticks` labels, so the step is at least `(high − low) / ticks`.
pub fn tick_labels(low: f64, high: f64, ticks: usize) -> impl Fn(&f64) -> String {
    let magnitude = low.abs().max(high.abs());
    let (scale, suffix) = if magnitude >= 1e6 {
        (1e6, "M")
    } else if magnitude >= 1e4 {
        (1e3, "k")
    } else {
        (1.0, "")
    };
    let step = (high - low) / ticks.max(1) as f64 / scale;
    let decimals = if step.is_finite() && step > 0.0 && step < 1.0 {
        (-step.log10()).ceil().clamp(0.0, 6.0) as usize
    } else {
        0
    };
    move |value| {
        let text = format!("{:.decimals$}", value / scale);
        if text
            .trim_start_matches('-')
            .bytes()
            .all(|b| b == b'0' || b == b'.')
        {
            "0".to_string()
        } else {
            format!("{text}{suffix}")
        }
    }
}

/// A y range covering `values` with 5 % padding (a unit range around a single value).
pub fn padded_range(values: impl IntoIterator<Item = f64>) -> (f64, f64) {
    let (mut low, mut high) = (f64::INFINITY, f64::NEG_INFINITY);
    for value in values.into_iter().filter(|value| value.is_finite()) {
        low = low.min(value);
        high = high.max(value);
    }
    if !low.is_finite() {
        return (0.0, 1.0);
    }
    let pad = if high > low {
        (high - low) * 0.05
    } else {
        low.abs().max(1.0) * 0.05
    };
    (low - pad, high + pad)
}

/// The dissertation's numbers of the utility-vs-budget and learning-curve figures for the domain.
fn compared_numbers(domain: DomainKind) -> (&'static str, &'static str) {
    match domain {
        DomainKind::KeyCorridor => ("6.7", "6.8"),
        _ => ("6.5", "6.6"),
    }
}

fn write_svg(directory: &Path, file: &str, svg: &str) -> Result<(), ExperimentError> {
    let path = directory.join(file);
    std::fs::write(&path, svg).map_err(|source| ExperimentError::Output { path, source })
}

/// Draws every figure of the report into `directory`.
pub fn write_figures(
    report: &ExperimentReport,
    directory: &Path,
) -> Result<Vec<Figure>, ExperimentError> {
    let domain = report.config.run.task_set.kind;
    let (compared_number, curves_number) = compared_numbers(domain);
    let mut figures = Vec::new();
    let mut add = |number: &'static str, file: String, caption: String, svg: String| {
        write_svg(directory, &file, &svg)?;
        figures.push(Figure {
            number,
            file,
            caption,
        });
        Ok::<(), ExperimentError>(())
    };
    let (svg, caption) = source_utility::draw(report)?;
    add("6.3", "figure_6_3_source_utility.svg".into(), caption, svg)?;
    let (svg, caption) = budget_curves::draw_top3(report)?;
    add("6.4", "figure_6_4_top3.svg".into(), caption, svg)?;
    let (svg, caption) = budget_curves::draw_compared(report, compared_number)?;
    add(
        compared_number,
        format!("figure_{}_compared.svg", compared_number.replace('.', "_")),
        caption,
        svg,
    )?;
    if let Some((svg, caption)) = learning_curves::draw(report, curves_number)? {
        add(
            curves_number,
            format!(
                "figure_{}_learning_curves.svg",
                curves_number.replace('.', "_")
            ),
            caption,
            svg,
        )?;
    }
    Ok(figures)
}

/// Maps a plotters drawing error of figure `number` to the experiment's error.
pub fn drawing_error<E: std::error::Error + Send + Sync + 'static>(
    number: &'static str,
) -> impl Fn(E) -> ExperimentError {
    move |error| ExperimentError::Figure {
        figure: number,
        source: Box::new(error),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hex_codes_are_red_green_blue() {
        assert_eq!(PALETTE[0], RGBColor(0, 114, 178));
        assert_eq!(PALETTE[6], RGBColor(120, 120, 120));
        assert_eq!(REFERENCE_COLOURS[3], RGBColor(140, 60, 170));
    }

    #[test]
    fn tick_labels_are_short_and_ranges_padded() {
        assert_eq!(short_number(2_000_000.0), "2.00M");
        assert_eq!(short_number(350_000.0), "350k");
        assert_eq!(short_number(12.0), "12.0");
        assert_eq!(padded_range([0.0, 100.0]), (-5.0, 105.0));
        assert_eq!(padded_range([f64::NAN]), (0.0, 1.0));
        let (low, high) = padded_range([10.0]);
        assert!(low < 10.0 && high > 10.0);
    }

    #[test]
    fn tick_labels_have_the_decimals_their_step_needs() {
        // Figure 6.3 (b) of the 50-seed Block Dude report: 45.8k to 47.6k, 8 ticks (step ≥ 225):
        // short_number gave `46k` for 45.9k, 46.0k and 46.2k alike.
        let label = tick_labels(45_800.0, 47_600.0, 8);
        let texts: Vec<String> = [45_800.0, 46_000.0, 46_200.0, 46_400.0]
            .iter()
            .map(&label)
            .collect();
        assert_eq!(texts, ["45.8k", "46.0k", "46.2k", "46.4k"]);
        // A budget axis 0–300k in 8 ticks needs no decimals; zero is written plainly.
        let budget = tick_labels(0.0, 300_000.0, 8);
        assert_eq!(
            (budget(&50_000.0), budget(&0.0)),
            ("50k".into(), "0".into())
        );
        // Returns between −120 and 60 stay in their own unit.
        let returns = tick_labels(-120.0, 60.0, 8);
        assert_eq!(
            (returns(&-100.0), returns(&-0.0)),
            ("-100".into(), "0".into())
        );
        // Millions, and a narrow range of them.
        assert_eq!(tick_labels(0.0, 6e6, 8)(&1.5e6), "1.5M");
        assert_eq!(tick_labels(1.0e6, 1.08e6, 8)(&1.01e6), "1.01M");
        // A policy-change axis in [0, 1].
        assert_eq!(tick_labels(0.0, 1.0, 10)(&0.3), "0.3");
    }
}
