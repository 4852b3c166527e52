//! The floor plan: rooms on a grid of cells joined by doors, furniture against their walls or
//! standing free, products on the furniture, and pictures on some walls as landmarks.
//!
//! Everything is drawn from one layout seed. A cell is [`CELL_METRES`] on a side; the robot
//! stands on the centre of a free cell. Furniture is placed only where every free cell stays
//! reachable from every other, so every state of the apartment is one world.

use std::collections::{HashMap, VecDeque};

use rand::RngExt;
use rand::seq::SliceRandom;

use super::catalogue::{FurnitureKind, Pattern, Product, ROOM_KINDS, RoomKind};
use crate::env::EpisodeRng;

/// The side of a grid cell in metres.
pub const CELL_METRES: f32 = 0.5;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Cell {
    Wall,
    Floor { room: u8 },
    Furniture { room: u8, piece: u16 },
}

/// A room: its kind and its interior, `size` × `size` cells from (`x0`, `y0`).
#[derive(Clone, Debug)]
pub struct Room {
    pub kind: &'static RoomKind,
    pub x0: usize,
    pub y0: usize,
    pub size: usize,
}

/// A placed piece of furniture covering the cells `x0..x0 + width`, `y0..y0 + height`.
#[derive(Clone, Debug)]
pub struct Piece {
    pub kind: &'static FurnitureKind,
    pub room: u8,
    pub x0: usize,
    pub y0: usize,
    pub width: usize,
    pub height: usize,
}

/// A product standing on a piece of furniture; `x`, `y` in metres, `base` the height it stands at.
#[derive(Clone, Debug)]
pub struct PlacedObject {
    pub product: Product,
    pub piece: u16,
    pub room: u8,
    pub x: f32,
    pub y: f32,
    pub base: f32,
}

/// Which side of a wall cell a picture hangs on: the direction from the wall to the room.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Face {
    East,
    South,
    West,
    North,
}

/// A framed picture on a wall face, a landmark.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Picture {
    pub grey: f32,
    pub pattern: Pattern,
}

#[derive(Clone, Debug)]
pub struct Layout {
    pub width: usize,
    pub height: usize,
    cells: Vec<Cell>,
    pub rooms: Vec<Room>,
    pub pieces: Vec<Piece>,
    pub objects: Vec<PlacedObject>,
    pub pictures: HashMap<(usize, usize, Face), Picture>,
    /// A brightness factor per wall face (0.88 to 1.12), so that no two stretches of one
    /// room's wall look alike up close.
    pub wall_tones: HashMap<(usize, usize, Face), f32>,
}

/// Why a layout cannot hold what was asked of it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LayoutError(pub String);

impl Layout {
    /// `rooms` rooms of `room_cells` × `room_cells` cells, with `products` on their furniture.
    pub fn generate(
        rooms: usize,
        room_cells: usize,
        products: &[Product],
        rng: &mut EpisodeRng,
    ) -> Result<Self, LayoutError> {
        let columns = (rooms as f64).sqrt().ceil() as usize;
        let rows = rooms.div_ceil(columns);
        let width = columns * (room_cells + 1) + 1;
        let height = rows * (room_cells + 1) + 1;
        let mut kinds: Vec<&'static RoomKind> = ROOM_KINDS.iter().collect();
        kinds.shuffle(rng);
        let mut layout = Layout {
            width,
            height,
            cells: vec![Cell::Wall; width * height],
            rooms: Vec::new(),
            pieces: Vec::new(),
            objects: Vec::new(),
            pictures: HashMap::new(),
            wall_tones: HashMap::new(),
        };
        for (index, &kind) in kinds.iter().enumerate().take(rooms) {
            let room = Room {
                kind,
                x0: 1 + (index % columns) * (room_cells + 1),
                y0: 1 + (index / columns) * (room_cells + 1),
                size: room_cells,
            };
            for y in room.y0..room.y0 + room_cells {
                for x in room.x0..room.x0 + room_cells {
                    layout.set(x, y, Cell::Floor { room: index as u8 });
                }
            }
            layout.rooms.push(room);
        }
        layout.add_doors(columns, rng);
        for room in 0..rooms {
            layout.furnish(room, rng);
        }
        layout.place_products(products, rng)?;
        layout.hang_pictures(rng);
        Ok(layout)
    }

    pub fn cell(&self, x: usize, y: usize) -> Cell {
        self.cells[y * self.width + x]
    }

    /// The cell at (x, y), with everything outside the grid a wall.
    pub fn cell_at(&self, x: i64, y: i64) -> Cell {
        if x < 0 || y < 0 || x as usize >= self.width || y as usize >= self.height {
            Cell::Wall
        } else {
            self.cell(x as usize, y as usize)
        }
    }

    fn set(&mut self, x: usize, y: usize, cell: Cell) {
        self.cells[y * self.width + x] = cell;
    }

    /// The free cells (floor, not furniture), row by row: where the robot can stand.
    pub fn free_cells(&self) -> Vec<(usize, usize)> {
        (0..self.height)
            .flat_map(|y| (0..self.width).map(move |x| (x, y)))
            .filter(|&(x, y)| matches!(self.cell(x, y), Cell::Floor { .. }))
            .collect()
    }

    /// Doors of two cells between neighbouring rooms: a random spanning tree, so every room
    /// is reachable, plus each remaining wall with probability 1/4.
    fn add_doors(&mut self, columns: usize, rng: &mut EpisodeRng) {
        let n = self.rooms.len();
        let mut walls: Vec<(usize, usize)> = (0..n)
            .flat_map(|a| {
                let right = (a % columns + 1 < columns && a + 1 < n).then_some((a, a + 1));
                let below = (a + columns < n).then_some((a, a + columns));
                right.into_iter().chain(below)
            })
            .collect();
        walls.shuffle(rng);
        let mut component: Vec<usize> = (0..n).collect();
        for (a, b) in walls {
            let (ca, cb) = (component[a], component[b]);
            if ca != cb || rng.random_bool(0.25) {
                component.iter_mut().filter(|c| **c == cb).for_each(|c| *c = ca);
                self.open_door(a, b, rng);
            }
        }
    }

    fn open_door(&mut self, a: usize, b: usize, rng: &mut EpisodeRng) {
        let (x0, y0, size) = (self.rooms[a].x0, self.rooms[a].y0, self.rooms[a].size);
        let offset = rng.random_range(0..size.saturating_sub(1).max(1));
        let width = 2.min(size);
        for i in offset..offset + width {
            let (x, y) = if self.rooms[b].y0 == y0 {
                (x0 + size, y0 + i) // b is to the east
            } else {
                (x0 + i, y0 + size) // b is to the south
            };
            self.set(x, y, Cell::Floor { room: a as u8 });
        }
    }

    /// Places each furniture kind of the room once where it fits: tables stand free with a
    /// cell around them, the rest against a wall; never in front of a door, never cutting the
    /// free cells apart, and leaving at least half of the room free.
    fn furnish(&mut self, room: usize, rng: &mut EpisodeRng) {
        let (kind, x0, y0, size) = {
            let r = &self.rooms[room];
            (r.kind, r.x0, r.y0, r.size)
        };
        let mut free = size * size;
        for furniture in kind.furniture {
            for _attempt in 0..40 {
                let along_x = rng.random_bool(0.5);
                let (w, h) = if along_x {
                    (furniture.length, furniture.depth)
                } else {
                    (furniture.depth, furniture.length)
                };
                if w > size || h > size || free < w * h || (free - w * h) * 2 < size * size {
                    break;
                }
                let free_standing = furniture.name.contains("table") && size >= w + 2 && size >= h + 2;
                let (px, py) = if free_standing {
                    (x0 + rng.random_range(1..=size - w - 1), y0 + rng.random_range(1..=size - h - 1))
                } else {
                    match rng.random_range(0..4) {
                        0 => (x0 + rng.random_range(0..=size - w), y0),
                        1 => (x0 + rng.random_range(0..=size - w), y0 + size - h),
                        2 => (x0, y0 + rng.random_range(0..=size - h)),
                        _ => (x0 + size - w, y0 + rng.random_range(0..=size - h)),
                    }
                };
                if self.can_place(room, (px, py, w, h)) {
                    let piece = self.pieces.len() as u16;
                    for y in py..py + h {
                        for x in px..px + w {
                            self.set(x, y, Cell::Furniture { room: room as u8, piece });
                        }
                    }
                    self.pieces.push(Piece {
                        kind: furniture,
                        room: room as u8,
                        x0: px,
                        y0: py,
                        width: w,
                        height: h,
                    });
                    free -= w * h;
                    break;
                }
            }
        }
    }

    fn can_place(&self, room: usize, (px, py, w, h): (usize, usize, usize, usize)) -> bool {
        let inside = |x: usize, y: usize| self.cell(x, y) == Cell::Floor { room: room as u8 };
        let footprint = (py..py + h).flat_map(|y| (px..px + w).map(move |x| (x, y)));
        if !footprint.clone().all(|(x, y)| inside(x, y)) {
            return false;
        }
        let blocks_door = footprint.clone().any(|(x, y)| {
            [(1, 0), (-1, 0), (0, 1), (0, -1)].iter().any(|&(dx, dy)| {
                let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                // A floor cell in the wall line between rooms is a doorway.
                matches!(self.cell_at(nx, ny), Cell::Floor { .. }) && !self.in_room_interior(nx, ny)
            })
        });
        if blocks_door {
            return false;
        }
        let mut trial = self.clone();
        for (x, y) in footprint {
            trial.set(x, y, Cell::Wall);
        }
        trial.free_cells_connected()
    }

    fn in_room_interior(&self, x: i64, y: i64) -> bool {
        self.rooms.iter().any(|r| {
            (r.x0 as i64..(r.x0 + r.size) as i64).contains(&x)
                && (r.y0 as i64..(r.y0 + r.size) as i64).contains(&y)
        })
    }

    fn free_cells_connected(&self) -> bool {
        let free = self.free_cells();
        let Some(&first) = free.first() else { return true };
        let mut seen = vec![false; self.width * self.height];
        let mut queue = VecDeque::from([first]);
        seen[first.1 * self.width + first.0] = true;
        let mut reached = 1;
        while let Some((x, y)) = queue.pop_front() {
            for (dx, dy) in [(1i64, 0i64), (-1, 0), (0, 1), (0, -1)] {
                let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                if matches!(self.cell_at(nx, ny), Cell::Floor { .. })
                    && !seen[ny as usize * self.width + nx as usize]
                {
                    seen[ny as usize * self.width + nx as usize] = true;
                    reached += 1;
                    queue.push_back((nx as usize, ny as usize));
                }
            }
        }
        reached == free.len()
    }

    /// Puts each product on its own furniture cell with room to be seen (a free cell beside
    /// it), keeping products of one family in different rooms while there are rooms to spare.
    fn place_products(&mut self, products: &[Product], rng: &mut EpisodeRng) -> Result<(), LayoutError> {
        let mut places: Vec<(usize, usize, u16)> = Vec::new();
        for (index, piece) in self.pieces.iter().enumerate() {
            if !piece.kind.surface {
                continue;
            }
            for y in piece.y0..piece.y0 + piece.height {
                for x in piece.x0..piece.x0 + piece.width {
                    let beside_free = [(1i64, 0i64), (-1, 0), (0, 1), (0, -1)].iter().any(|&(dx, dy)| {
                        matches!(self.cell_at(x as i64 + dx, y as i64 + dy), Cell::Floor { .. })
                    });
                    if beside_free {
                        places.push((x, y, index as u16));
                    }
                }
            }
        }
        if places.len() < products.len() {
            return Err(LayoutError(format!(
                "the apartment has {} places on furniture for {} objects",
                places.len(),
                products.len()
            )));
        }
        places.shuffle(rng);
        for product in products {
            let family_rooms: Vec<u8> =
                self.objects.iter().filter(|o| o.product.family == product.family).map(|o| o.room).collect();
            let pick = places
                .iter()
                .position(|&(_, _, piece)| !family_rooms.contains(&self.pieces[piece as usize].room))
                .unwrap_or(0);
            let (x, y, piece) = places.remove(pick);
            let mut jitter = || rng.random_range(-0.08f32..0.08);
            let (jx, jy) = (jitter(), jitter());
            self.objects.push(PlacedObject {
                product: product.clone(),
                piece,
                room: self.pieces[piece as usize].room,
                x: (x as f32 + 0.5) * CELL_METRES + jx,
                y: (y as f32 + 0.5) * CELL_METRES + jy,
                base: self.pieces[piece as usize].kind.height,
            });
        }
        Ok(())
    }

    /// A tone for every wall face that faces a free cell, and a picture on about one in four.
    fn hang_pictures(&mut self, rng: &mut EpisodeRng) {
        let patterns = [
            Pattern::Plain,
            Pattern::Stripes { period: 0.08 },
            Pattern::Bands { period: 0.08 },
            Pattern::Checks { size: 0.1 },
        ];
        for y in 0..self.height {
            for x in 0..self.width {
                if self.cell(x, y) != Cell::Wall {
                    continue;
                }
                for (face, (dx, dy)) in [
                    (Face::East, (1i64, 0i64)),
                    (Face::South, (0, 1)),
                    (Face::West, (-1, 0)),
                    (Face::North, (0, -1)),
                ] {
                    let facing_free =
                        matches!(self.cell_at(x as i64 + dx, y as i64 + dy), Cell::Floor { .. });
                    if !facing_free {
                        continue;
                    }
                    self.wall_tones.insert((x, y, face), rng.random_range(0.88f32..1.12));
                    if rng.random_bool(0.25) {
                        let grey = rng.random_range(0.05f32..0.95);
                        let pattern = patterns[rng.random_range(0..patterns.len())];
                        self.pictures.insert((x, y, face), Picture { grey, pattern });
                    }
                }
            }
        }
    }
}
