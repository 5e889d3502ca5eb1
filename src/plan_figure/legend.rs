//! The plan figure's key: what each mark means, and one colour swatch with the name of every
//! object, drawn in a strip under the views.

use plotters::coord::Shift;
use plotters::prelude::*;

/// Height of the legend strip, pixels, for `objects` objects (one row of marks, then the objects
/// in rows of [`NAMES_PER_ROW`]).
pub(super) fn height(objects: usize) -> u32 {
    let rows = objects.div_ceil(NAMES_PER_ROW).max(1) as u32;
    40 + 26 * rows + 12
}

/// Object names per row of the legend.
const NAMES_PER_ROW: usize = 5;

/// The colour of the object at index `i` of the plan (a cycle of ten colours that are none of
/// the fixed marks' yellow, red, green, black or the cloud's grey).
pub(super) fn object_colour(i: usize) -> RGBColor {
    const PALETTE: [RGBColor; 10] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(23, 190, 207),
        RGBColor(188, 189, 34),
        RGBColor(0, 0, 128),
        RGBColor(0, 128, 128),
        RGBColor(128, 0, 64),
    ];
    PALETTE[i % PALETTE.len()]
}

/// The colour `c` mixed half with white (the hand's palm and wrist beside its pads).
pub(super) fn light(c: RGBColor) -> RGBColor {
    let mix = |v: u8| ((u16::from(v) + 255) / 2) as u8;
    RGBColor(mix(c.0), mix(c.1), mix(c.2))
}

/// The colour of the judge's optimal grasp.
pub(super) const OPTIMAL: RGBColor = RGBColor(255, 0, 255);

type DrawResult = std::result::Result<(), Box<dyn std::error::Error>>;

/// Draws the key into `area`: the marks of every object (cloud, hull, centre, shifted centre,
/// grasp points, hand, and the optimal grasp when `with_optimal`), then each object's colour and
/// name.
pub(super) fn draw(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    names: &[String],
    with_optimal: bool,
    family: &str,
) -> DrawResult {
    let font = (family, 15).into_font();
    let text = |s: &str, at: (i32, i32)| Text::new(s.to_string(), at, font.clone());
    let mut x = 12;
    let y = 18;
    let entry = |label: &str, draw: &dyn Fn((i32, i32)) -> DrawResult, x: &mut i32| -> DrawResult {
        draw((*x + 8, y))?;
        area.draw(&text(label, (*x + 22, y - 8)))?;
        *x += 30 + 8 * label.chars().count() as i32;
        Ok(())
    };
    entry(
        "cloud",
        &|(cx, cy)| {
            Ok(area.draw(&Rectangle::new(
                [(cx - 2, cy - 2), (cx + 2, cy + 2)],
                RGBColor(150, 150, 150).filled(),
            ))?)
        },
        &mut x,
    )?;
    entry(
        "cutting-slab hull (object colour, black corners)",
        &|(cx, cy)| {
            area.draw(&PathElement::new(
                vec![(cx - 8, cy), (cx + 8, cy)],
                object_colour(0).stroke_width(2),
            ))?;
            Ok(area.draw(&Circle::new((cx - 8, cy), 3, BLACK.filled()))?)
        },
        &mut x,
    )?;
    entry(
        "centre c",
        &|c| {
            area.draw(&Circle::new(c, 7, YELLOW.filled()))?;
            Ok(area.draw(&Circle::new(c, 7, BLACK.stroke_width(1)))?)
        },
        &mut x,
    )?;
    entry(
        "shifted centre",
        &|c| Ok(area.draw(&Circle::new(c, 4, RED.filled()))?),
        &mut x,
    )?;
    entry(
        "grasp points",
        &|c| {
            area.draw(&Circle::new(c, 6, GREEN.filled()))?;
            Ok(area.draw(&Circle::new(c, 6, BLACK.stroke_width(1)))?)
        },
        &mut x,
    )?;
    entry(
        "hand at its pose (pads dark, palm light)",
        &|(cx, cy)| {
            area.draw(&Rectangle::new(
                [(cx - 8, cy - 6), (cx - 3, cy + 6)],
                object_colour(0).stroke_width(2),
            ))?;
            Ok(area.draw(&Rectangle::new(
                [(cx - 2, cy - 3), (cx + 8, cy + 3)],
                light(object_colour(0)).stroke_width(2),
            ))?)
        },
        &mut x,
    )?;
    if with_optimal {
        entry(
            "judge's optimal grasp",
            &|(cx, cy)| {
                Ok(area.draw(&PathElement::new(
                    vec![(cx - 8, cy), (cx + 8, cy)],
                    OPTIMAL.stroke_width(3),
                ))?)
            },
            &mut x,
        )?;
    }
    let column = 1600 / NAMES_PER_ROW as i32;
    for (i, name) in names.iter().enumerate() {
        let (row, col) = ((i / NAMES_PER_ROW) as i32, (i % NAMES_PER_ROW) as i32);
        let (cx, cy) = (20 + col * column, 44 + 26 * row);
        area.draw(&Rectangle::new(
            [(cx - 6, cy - 6), (cx + 6, cy + 6)],
            object_colour(i).filled(),
        ))?;
        area.draw(&text(name, (cx + 14, cy - 8)))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn object_colours_differ_from_the_fixed_marks_and_each_other() {
        let fixed = [YELLOW, RED, GREEN, BLACK, RGBColor(150, 150, 150), OPTIMAL];
        let colours: Vec<RGBColor> = (0..10).map(object_colour).collect();
        for (i, c) in colours.iter().enumerate() {
            assert!(!fixed.contains(c));
            assert!(!colours[..i].contains(c));
        }
        assert_eq!(object_colour(10), object_colour(0));
        assert_eq!(light(RGBColor(0, 255, 100)), RGBColor(127, 255, 177));
        assert!(height(12) > height(1));
    }
}
