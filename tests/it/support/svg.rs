//! Layout checks of the SVG figures Cursus draws with plotters: every text inside the view box
//! (its extent estimated from its font size, anchor, baseline shift and rotation) and the tick
//! labels of each axis distinct. A problem is a line naming the text; none is a readable figure
//! as far as text placement goes (a person still looks at it as a picture).

/// Width of a character as a share of the font size: generous for sans-serif digits and lower
/// case, so a label that would be cut is caught.
const CHARACTER_WIDTH: f64 = 0.6;

/// How far outside the view box a text's estimated extent may reach (anti-aliasing, estimates).
const SLACK: f64 = 2.0;

/// One `<text>` element as plotters writes it.
#[derive(Debug, Clone)]
struct Text {
    x: f64,
    y: f64,
    size: f64,
    anchor: String,
    shift: String,
    rotation: Option<(f64, f64, f64)>,
    content: String,
}

fn attribute<'a>(tag: &'a str, name: &str) -> Option<&'a str> {
    let start = tag.find(&format!(" {name}=\""))? + name.len() + 3;
    let end = start + tag[start..].find('"')?;
    Some(&tag[start..end])
}

fn number(tag: &str, name: &str) -> f64 {
    attribute(tag, name)
        .and_then(|value| value.parse().ok())
        .unwrap_or(0.0)
}

/// `rotate(angle, cx, cy)`.
fn rotation(tag: &str) -> Option<(f64, f64, f64)> {
    let transform = attribute(tag, "transform")?;
    let inner = transform.strip_prefix("rotate(")?.strip_suffix(')')?;
    let parts: Vec<f64> = inner
        .split([',', ' '])
        .filter(|part| !part.is_empty())
        .filter_map(|part| part.parse().ok())
        .collect();
    match parts.as_slice() {
        [angle, cx, cy] => Some((*angle, *cx, *cy)),
        [angle] => Some((*angle, 0.0, 0.0)),
        _ => None,
    }
}

fn unescape(text: &str) -> String {
    text.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&apos;", "'")
        .replace("&amp;", "&")
}

fn texts(svg: &str) -> Vec<Text> {
    let mut found = Vec::new();
    let mut rest = svg;
    while let Some(start) = rest.find("<text") {
        rest = &rest[start..];
        let Some(tag_end) = rest.find('>') else { break };
        let tag = &rest[..tag_end];
        let Some(close) = rest.find("</text>") else {
            break;
        };
        let content = unescape(rest[tag_end + 1..close].trim());
        found.push(Text {
            x: number(tag, "x"),
            y: number(tag, "y"),
            size: number(tag, "font-size"),
            anchor: attribute(tag, "text-anchor").unwrap_or("start").to_string(),
            shift: attribute(tag, "dy").unwrap_or("").to_string(),
            rotation: rotation(tag),
            content,
        });
        rest = &rest[close + "</text>".len()..];
    }
    found
}

/// The view box's width and height.
fn view_box(svg: &str) -> (f64, f64) {
    let tag = &svg[..svg.find('>').unwrap_or(svg.len())];
    let values: Vec<f64> = attribute(tag, "viewBox")
        .unwrap_or("0 0 0 0")
        .split_whitespace()
        .filter_map(|value| value.parse().ok())
        .collect();
    (
        values.get(2).copied().unwrap_or(0.0),
        values.get(3).copied().unwrap_or(0.0),
    )
}

/// The corners of a text's estimated extent, rotation applied.
fn corners(text: &Text) -> [(f64, f64); 4] {
    let width = text.content.chars().count() as f64 * text.size * CHARACTER_WIDTH;
    let height = text.size;
    let (left, right) = match text.anchor.as_str() {
        "middle" => (text.x - width / 2.0, text.x + width / 2.0),
        "end" => (text.x - width, text.x),
        _ => (text.x, text.x + width),
    };
    // plotters' baseline shifts: 0.76em puts the top at y, ±0.5ex centres the text on y or puts
    // its bottom there; no shift: y is the baseline.
    let (top, bottom) = match text.shift.as_str() {
        "0.76em" => (text.y, text.y + height),
        "0.5ex" => (text.y - height / 2.0, text.y + height / 2.0),
        "-0.5ex" => (text.y - height, text.y),
        _ => (text.y - height * 0.8, text.y + height * 0.2),
    };
    let box_corners = [(left, top), (right, top), (right, bottom), (left, bottom)];
    match text.rotation {
        None => box_corners,
        Some((angle, cx, cy)) => {
            let (sin, cos) = angle.to_radians().sin_cos();
            box_corners.map(|(x, y)| {
                let (dx, dy) = (x - cx, y - cy);
                (cx + dx * cos - dy * sin, cy + dx * sin + dy * cos)
            })
        }
    }
}

/// Every layout problem of `svg`: texts reaching outside the view box, and axes where two
/// neighbouring tick labels read the same (in one column of right-aligned labels, or one row of
/// centred labels below a plot).
pub fn layout_problems(svg: &str) -> Vec<String> {
    let (width, height) = view_box(svg);
    let all = texts(svg);
    let mut problems = Vec::new();
    for text in all.iter().filter(|text| !text.content.is_empty()) {
        let outside = corners(text)
            .iter()
            .any(|&(x, y)| x < -SLACK || y < -SLACK || x > width + SLACK || y > height + SLACK);
        if outside {
            problems.push(format!(
                "text `{}` at ({}, {}) reaches outside the {width}×{height} view box",
                text.content, text.x, text.y
            ));
        }
    }
    // Y tick labels: right-aligned, unrotated, centred on their tick (0.5ex), sharing their x.
    // X tick labels: centred, unrotated, hanging below the axis (0.76em), sharing their y (the
    // panels of a figure share the row, so only neighbours must differ: `46k 46k` is the fault).
    let axis_groups = [("end", "0.5ex", true), ("middle", "0.76em", false)];
    for (anchor, shift, by_x) in axis_groups {
        let mut groups: Vec<(f64, Vec<(f64, &str)>)> = Vec::new();
        for text in all.iter().filter(|text| {
            text.anchor == anchor
                && text.shift == shift
                && text.rotation.is_none()
                && !text.content.is_empty()
        }) {
            let (key, along) = if by_x {
                (text.x, text.y)
            } else {
                (text.y, text.x)
            };
            match groups.iter_mut().find(|(at, _)| *at == key) {
                Some((_, labels)) => labels.push((along, &text.content)),
                None => groups.push((key, vec![(along, &text.content)])),
            }
        }
        for (at, labels) in groups.iter_mut().filter(|(_, labels)| labels.len() >= 3) {
            labels.sort_by(|a, b| a.0.total_cmp(&b.0));
            for pair in labels.windows(2) {
                if pair[0].1 == pair[1].1 {
                    problems.push(format!(
                        "neighbouring tick labels `{}` repeat on the axis at {} = {at}",
                        pair[0].1,
                        if by_x { "x" } else { "y" }
                    ));
                }
            }
        }
    }
    problems
}

/// Panics with every layout problem of the figure `name`.
pub fn assert_readable(name: &str, svg: &str) {
    let problems = layout_problems(svg);
    assert!(
        problems.is_empty(),
        "{name}: {} layout problems:\n{}",
        problems.len(),
        problems.join("\n")
    );
}
