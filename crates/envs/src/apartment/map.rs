//! A picture of an apartment for people: the floor plan seen from above beside the views of
//! some goals' goal states (`pigoal env show`), so one can check where the robot stands and
//! what it looks at.

use super::catalogue::grey_of;
use super::layout::{CELL_METRES, Cell};
use super::{Apartment, ApartmentConfig, HEADINGS, Task, TextGoal};
use crate::error::ConfigError;

/// An RGB image, row-major, three bytes a pixel.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RgbImage {
    pub width: usize,
    pub height: usize,
    pub pixels: Vec<u8>,
}

impl RgbImage {
    fn new(width: usize, height: usize, fill: [u8; 3]) -> Self {
        Self { width, height, pixels: fill.repeat(width * height) }
    }

    fn put(&mut self, x: i64, y: i64, colour: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height {
            let i = (y as usize * self.width + x as usize) * 3;
            self.pixels[i..i + 3].copy_from_slice(&colour);
        }
    }

    fn rect(&mut self, (x, y): (usize, usize), (w, h): (usize, usize), colour: [u8; 3]) {
        for yy in y..y + h {
            for xx in x..x + w {
                self.put(xx as i64, yy as i64, colour);
            }
        }
    }
}

const CELL_PIXELS: usize = 14;
const MARGIN: usize = 10;
const ROOM_TINTS: [[u8; 3]; 6] =
    [[238, 226, 200], [206, 224, 240], [224, 212, 236], [204, 236, 226], [240, 214, 206], [226, 232, 196]];
const MARKERS: [[u8; 3]; 8] = [
    [220, 30, 30],
    [30, 110, 220],
    [20, 150, 60],
    [200, 120, 0],
    [150, 40, 170],
    [0, 150, 160],
    [120, 80, 40],
    [90, 90, 90],
];

/// The floor plan of the apartment of `config`, with up to 8 goals' first goal states marked
/// by numbered arrows, beside those states' views magnified `zoom` times; and one caption per
/// shown goal ("1: what color is the …? (red)").
pub fn overview(
    config: &ApartmentConfig,
    task: Task,
    shown: usize,
    zoom: usize,
) -> Result<(RgbImage, Vec<String>), ConfigError> {
    let (apartment, goals) = config.generate(task)?;
    let count = shown.clamp(1, MARKERS.len()).min(goals.len());
    let shown: Vec<&TextGoal> = (0..count).map(|i| &goals[i * goals.len() / count]).collect();
    let layout = &apartment.layout;
    let (map_w, map_h) = (layout.width * CELL_PIXELS, layout.height * CELL_PIXELS);
    let view = apartment.shape;
    let (tile_w, tile_h) = (view.width * zoom, view.height * zoom + 12);
    let columns = shown.len().div_ceil(2).max(1);
    let width = MARGIN * 3 + map_w + columns * (tile_w + MARGIN);
    let height = MARGIN * 2 + map_h.max(2 * (tile_h + MARGIN));
    let mut image = RgbImage::new(width, height, [255, 255, 255]);
    draw_plan(&mut image, &apartment, (MARGIN, MARGIN));
    let mut captions = Vec::new();
    for (i, goal) in shown.iter().enumerate() {
        let state = goal.states[goal.states.len() / 2];
        let colour = MARKERS[i % MARKERS.len()];
        draw_pose(&mut image, &apartment, state, (MARGIN, MARGIN), colour, i + 1);
        let x = MARGIN * 2 + map_w + (i % columns) * (tile_w + MARGIN);
        let y = MARGIN + (i / columns) * (tile_h + MARGIN);
        digit(&mut image, i + 1, (x, y), colour);
        image.rect((x + 12, y + 3), (tile_w - 12, 3), colour);
        let pixels = &apartment.observations[state as usize * view.len()..][..view.len()];
        for yy in 0..view.height * zoom {
            for xx in 0..view.width * zoom {
                let g = pixels[(yy / zoom) * view.width + xx / zoom];
                image.put((x + xx) as i64, (y + 12 + yy) as i64, [g, g, g]);
            }
        }
        let (cx, cy, heading) = apartment.camera(state);
        captions.push(format!(
            "{}: {} — seen from ({:.1} m, {:.1} m) facing {:.0}°, one of {} goal states",
            i + 1,
            goal.label(),
            cx,
            cy,
            heading.to_degrees(),
            goal.states.len()
        ));
    }
    Ok((image, captions))
}

fn draw_plan(image: &mut RgbImage, apartment: &Apartment, (ox, oy): (usize, usize)) {
    let layout = &apartment.layout;
    for y in 0..layout.height {
        for x in 0..layout.width {
            let colour = match layout.cell(x, y) {
                Cell::Wall => [60, 60, 60],
                Cell::Floor { room } => ROOM_TINTS[room as usize % ROOM_TINTS.len()],
                Cell::Furniture { piece, .. } => {
                    let g = (layout.pieces[piece as usize].kind.grey * 150.0 + 60.0) as u8;
                    [g, (g as f32 * 0.8) as u8, (g as f32 * 0.6) as u8]
                }
            };
            image.rect((ox + x * CELL_PIXELS, oy + y * CELL_PIXELS), (CELL_PIXELS, CELL_PIXELS), colour);
        }
    }
    for object in &layout.objects {
        let g = (grey_of(object.product.color) * 255.0) as u8;
        let (px, py) = (
            ox as f32 + object.x / CELL_METRES * CELL_PIXELS as f32,
            oy as f32 + object.y / CELL_METRES * CELL_PIXELS as f32,
        );
        for dy in -3i64..=3 {
            for dx in -3i64..=3 {
                let ring = dx.abs() == 3 || dy.abs() == 3;
                image.put(px as i64 + dx, py as i64 + dy, if ring { [0, 0, 0] } else { [g, g, g] });
            }
        }
    }
}

/// An arrow from the centre of the state's cell along its heading, and its number.
fn draw_pose(
    image: &mut RgbImage,
    apartment: &Apartment,
    state: u32,
    (ox, oy): (usize, usize),
    colour: [u8; 3],
    number: usize,
) {
    let (x, y) = apartment.cells[state as usize / HEADINGS];
    let heading = (state as usize % HEADINGS) as f32 * std::f32::consts::TAU / HEADINGS as f32;
    let (cx, cy) =
        ((ox + x * CELL_PIXELS + CELL_PIXELS / 2) as f32, (oy + y * CELL_PIXELS + CELL_PIXELS / 2) as f32);
    for step in 0..=(CELL_PIXELS as i64 * 3 / 2) {
        let t = step as f32;
        for w in -1i64..=1 {
            image.put(
                (cx + heading.cos() * t - heading.sin() * w as f32) as i64,
                (cy + heading.sin() * t + heading.cos() * w as f32) as i64,
                colour,
            );
        }
    }
    image.rect((cx as usize - 3, cy as usize - 3), (7, 7), colour);
    digit(image, number, (cx as usize - 12, cy as usize - 14), colour);
}

/// A digit 1–9 drawn 3×5 at twice the size.
fn digit(image: &mut RgbImage, number: usize, (x, y): (usize, usize), colour: [u8; 3]) {
    const GLYPHS: [[u8; 5]; 10] = [
        [7, 5, 5, 5, 7],
        [2, 6, 2, 2, 7],
        [7, 1, 7, 4, 7],
        [7, 1, 7, 1, 7],
        [5, 5, 7, 1, 1],
        [7, 4, 7, 1, 7],
        [7, 4, 7, 5, 7],
        [7, 1, 1, 1, 1],
        [7, 5, 7, 5, 7],
        [7, 5, 7, 1, 7],
    ];
    for (row, bits) in GLYPHS[number % 10].iter().enumerate() {
        for column in 0..3 {
            if bits >> (2 - column) & 1 == 1 {
                image.rect((x + column * 2, y + row * 2), (2, 2), colour);
            }
        }
    }
}
