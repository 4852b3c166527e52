//! A contact sheet of goals beside their goal states (the paper's Fig. 2), so a person can
//! look at what the agent is given and where it must get to.

use crate::env::{GoalId, GoalInput, GoalPool};
use crate::spec::ImageShape;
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
/// goal's input (where it is an image), the row below the goal's first goal state as the
/// agent observes it; every image is magnified `zoom` times without smoothing.
/// Returns the sheet and the goals shown, left to right.
pub fn contact_sheet(mdp: &GoalMdp, columns: usize, zoom: usize) -> (GreyImage, Vec<GoalId>) {
    let goals = mdp.goals(GoalPool::Train);
    let columns = columns.clamp(1, goals.len());
    let shown: Vec<GoalId> = (0..columns).map(|i| goals[i * goals.len() / columns]).collect();
    let tile = mdp.spec().observation;
    let (tile_w, tile_h) = (tile.width * zoom, tile.height * zoom);
    let rows = 2;
    let mut sheet = GreyImage {
        width: MARGIN + columns * (tile_w + MARGIN),
        height: MARGIN + rows * (tile_h + MARGIN),
        pixels: Vec::new(),
    };
    sheet.pixels = vec![BACKDROP; sheet.width * sheet.height];
    for (column, &goal) in shown.iter().enumerate() {
        let x = MARGIN + column * (tile_w + MARGIN);
        if let GoalInput::Image(pixels) = mdp.goal_input(goal) {
            blit(&mut sheet, pixels, tile, zoom, (x, MARGIN));
        }
        let goal_state = mdp.goal_states(goal)[0];
        blit(&mut sheet, mdp.observation(goal_state), tile, zoom, (x, 2 * MARGIN + tile_h));
    }
    (sheet, shown)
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
