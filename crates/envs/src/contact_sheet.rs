//! A contact sheet of goals beside their goal states (the paper's Fig. 2), so a person can
//! look at what the agent is given and where it must get to.

use crate::env::{GoalId, GoalPool, InputRow};
use crate::spec::{ImageShape, InputForm};
use crate::tabular::GoalMdp;

/// A grey image, row-major.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GreyImage {
    pub width: usize,
    pub height: usize,
    pub pixels: Vec<u8>,
}

const MARGIN: usize = 6;
const BACKDROP: u8 = 255;

/// Lays out `columns` training goals, spread evenly over the goal set: the top row shows each
/// goal's input, the row below the goal's first goal state as the agent observes it, each row
/// where its inputs are grey images; every image is magnified `zoom` times without smoothing.
/// Returns the sheet and the goals shown, left to right; none where neither is an image.
pub fn contact_sheet(mdp: &GoalMdp, columns: usize, zoom: usize) -> Option<(GreyImage, Vec<GoalId>)> {
    let goals = mdp.goals(GoalPool::Train);
    let columns = columns.clamp(1, goals.len());
    let shown: Vec<GoalId> = (0..columns).map(|i| goals[i * goals.len() / columns]).collect();
    let spec = mdp.spec();
    let tiles: Vec<ImageShape> = [spec.goal, spec.observation]
        .iter()
        .filter_map(InputForm::image)
        .filter(ImageShape::is_grey)
        .collect();
    let tile_w = tiles.iter().map(|t| t.width * zoom).max()?;
    let mut sheet = GreyImage {
        width: MARGIN + columns * (tile_w + MARGIN),
        height: MARGIN + tiles.iter().map(|t| t.height * zoom + MARGIN).sum::<usize>(),
        pixels: Vec::new(),
    };
    sheet.pixels = vec![BACKDROP; sheet.width * sheet.height];
    for (column, &goal) in shown.iter().enumerate() {
        let x = MARGIN + column * (tile_w + MARGIN);
        let goal_state = mdp.goal_states(goal)[0];
        let mut y = MARGIN;
        for (row, form) in
            [(mdp.goal_input(goal), spec.goal), (mdp.observation(goal_state), spec.observation)]
        {
            if let (InputRow::Image(pixels), InputForm::Image(shape)) = (row, form)
                && shape.is_grey()
            {
                blit(&mut sheet, pixels, shape, zoom, (x, y));
                y += shape.height * zoom + MARGIN;
            }
        }
    }
    Some((sheet, shown))
}

fn blit(sheet: &mut GreyImage, image: &[u8], shape: ImageShape, zoom: usize, (x0, y0): (usize, usize)) {
    for y in 0..shape.height * zoom {
        let source = &image[(y / zoom) * shape.width..][..shape.width];
        let row = &mut sheet.pixels[(y0 + y) * sheet.width + x0..][..shape.width * zoom];
        for (x, pixel) in row.iter_mut().enumerate() {
            *pixel = source[x / zoom];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tabular::{corridor, vector_corridor};

    #[test]
    fn a_sheet_has_a_row_for_each_image_form_and_none_without_one() {
        // Vector goals above one-pixel observations: the sheet is the row of goal states alone.
        let (sheet, shown) = contact_sheet(&corridor(6, &[5, 0], 8, &[]), 2, 4).unwrap();
        assert_eq!(shown, [GoalId(0), GoalId(1)]);
        assert_eq!((sheet.width, sheet.height), (MARGIN + 2 * (4 + MARGIN), MARGIN + 4 + MARGIN));
        // The goal state of goal 0 is cell 5: its pixel, magnified, at the first column.
        assert_eq!(sheet.pixels[MARGIN * sheet.width + MARGIN], 5);
        assert!(contact_sheet(&vector_corridor(6, &[5, 0], 8, &[]), 2, 4).is_none());
    }
}
