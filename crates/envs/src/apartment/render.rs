//! The robot's camera: a first-person grey image of the apartment, by ray casting.
//!
//! For every image column a ray walks the grid (Amanatides–Woo traversal) until it meets a
//! wall, noting the furniture cells it crosses. Floor and ceiling are cast per pixel, walls
//! and furniture fronts are vertical spans, furniture tops are floor-like planes at their
//! height, and products are billboards standing on the furniture; a depth buffer orders them
//! all. Textures differ per room and per furniture kind, pictures hang on some walls, faces
//! facing east–west are darker than those facing north–south, and everything dims with
//! distance, so a learner can tell where it is and which way it looks.
//!
//! Each view also reports, for every product in it, how many of its pixels are drawn and how
//! many it would cover unoccluded: the goal rules of Object Search and Embodied QA are read
//! off these.

use super::catalogue::{Pattern, Shape, grey_of};
use super::layout::{CELL_METRES, Cell, Face, Layout};
use crate::spec::ImageShape;

const CAMERA_HEIGHT: f32 = 1.0;
const WALL_HEIGHT: f32 = 2.4;
const FIELD_OF_VIEW_DEGREES: f32 = 60.0;
/// The horizon sits above the image centre: the camera looks slightly down.
const HORIZON: f32 = 0.42;
const CEILING_GREY: f32 = 0.9;

/// Where the camera stands (metres) and which way it looks (radians, clockwise from east on
/// the map, whose y axis points south).
#[derive(Clone, Copy, Debug)]
pub struct Camera {
    pub x: f32,
    pub y: f32,
    pub heading: f32,
}

/// How a product appears in one view.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObjectView {
    pub object: u16,
    /// Pixels of the product drawn (not hidden, inside the image).
    pub drawn: u32,
    /// Pixels it would cover in a boundless image with nothing in front of it.
    pub full: u32,
    /// Column of its centre, in pixels from the left edge (may lie outside the image).
    pub centre_x: f32,
    /// Distance from the camera to its centre on the floor plan, in metres.
    pub distance: f32,
}

impl ObjectView {
    /// The share of its pixels that are seen.
    pub fn visible_fraction(&self) -> f32 {
        if self.full == 0 { 0.0 } else { self.drawn as f32 / self.full as f32 }
    }
}

pub struct Renderer<'a> {
    layout: &'a Layout,
    shape: ImageShape,
    focal: f32,
    horizon: f32,
    depth: Vec<f32>,
    grey: Vec<f32>,
}

impl<'a> Renderer<'a> {
    pub fn new(layout: &'a Layout, shape: ImageShape) -> Self {
        let focal = shape.width as f32 / 2.0 / (FIELD_OF_VIEW_DEGREES.to_radians() / 2.0).tan();
        Self {
            layout,
            shape,
            focal,
            horizon: shape.height as f32 * HORIZON,
            depth: vec![f32::INFINITY; shape.len()],
            grey: vec![0.0; shape.len()],
        }
    }

    /// Draws the view from `camera` into `image` and lists the products it shows.
    pub fn render(&mut self, camera: Camera, image: &mut [u8], views: &mut Vec<ObjectView>) {
        self.depth.fill(f32::INFINITY);
        for column in 0..self.shape.width {
            self.render_column(camera, column);
        }
        views.clear();
        for index in 0..self.layout.objects.len() {
            if let Some(view) = self.draw_object(camera, index) {
                views.push(view);
            }
        }
        for (pixel, grey) in image.iter_mut().zip(&self.grey) {
            *pixel = (grey.clamp(0.0, 1.0) * 255.0).round() as u8;
        }
    }

    /// Screen row of height `z` at perpendicular depth `depth`.
    fn row_of(&self, z: f32, depth: f32) -> f32 {
        self.horizon - (z - CAMERA_HEIGHT) * self.focal / depth
    }

    fn put(&mut self, column: usize, row: usize, depth: f32, grey: f32) {
        let i = row * self.shape.width + column;
        if depth < self.depth[i] {
            self.depth[i] = depth;
            self.grey[i] = grey * fog(depth);
        }
    }

    fn render_column(&mut self, camera: Camera, column: usize) {
        let offset = ((column as f32 + 0.5) - self.shape.width as f32 / 2.0) / self.focal;
        let angle = camera.heading + offset.atan();
        let (dx, dy) = (angle.cos(), angle.sin());
        let cos_offset = 1.0 / (1.0 + offset * offset).sqrt();
        self.floor_and_ceiling(camera, column, (dx, dy), cos_offset);
        let hits = self.trace(camera, (dx, dy));
        for hit in hits.iter().rev() {
            self.draw_hit(camera, column, (dx, dy), cos_offset, hit);
        }
    }

    fn floor_and_ceiling(&mut self, camera: Camera, column: usize, (dx, dy): (f32, f32), cos_offset: f32) {
        for row in 0..self.shape.height {
            let below = row as f32 + 0.5 - self.horizon;
            if below > 0.0 {
                let depth = CAMERA_HEIGHT * self.focal / below;
                let distance = depth / cos_offset;
                let (x, y) = (camera.x + dx * distance, camera.y + dy * distance);
                let grey = self.floor_grey(x, y);
                self.put(column, row, depth, grey);
            } else {
                let depth = (WALL_HEIGHT - CAMERA_HEIGHT) * self.focal / (-below).max(1e-3);
                self.put(column, row, depth, CEILING_GREY);
            }
        }
    }

    fn floor_grey(&self, x: f32, y: f32) -> f32 {
        let (cx, cy) = ((x / CELL_METRES).floor() as i64, (y / CELL_METRES).floor() as i64);
        match self.layout.cell_at(cx, cy) {
            Cell::Floor { room } | Cell::Furniture { room, .. } => {
                let kind = self.layout.rooms[room as usize].kind;
                kind.floor_grey * shade(kind.floor, x, y)
            }
            Cell::Wall => 0.3,
        }
    }

    /// The cells a ray crosses up to the first wall: (entry distance, exit distance, cell,
    /// face entered through, position along that face in metres).
    fn trace(&self, camera: Camera, (dx, dy): (f32, f32)) -> Vec<Hit> {
        let (mut cx, mut cy) =
            ((camera.x / CELL_METRES).floor() as i64, (camera.y / CELL_METRES).floor() as i64);
        let step_x = if dx > 0.0 { 1 } else { -1 };
        let step_y = if dy > 0.0 { 1 } else { -1 };
        let delta_x = if dx == 0.0 { f32::INFINITY } else { CELL_METRES / dx.abs() };
        let delta_y = if dy == 0.0 { f32::INFINITY } else { CELL_METRES / dy.abs() };
        let next_boundary = |c: i64, step: i64| (c + (step > 0) as i64) as f32 * CELL_METRES;
        let mut t_x = if dx == 0.0 { f32::INFINITY } else { (next_boundary(cx, step_x) - camera.x) / dx };
        let mut t_y = if dy == 0.0 { f32::INFINITY } else { (next_boundary(cy, step_y) - camera.y) / dy };
        let mut hits = Vec::new();
        let mut open: Option<Hit> = None;
        for _ in 0..4 * (self.layout.width + self.layout.height) {
            let (t, face) = if t_x < t_y {
                cx += step_x;
                let t = t_x;
                t_x += delta_x;
                (t, if step_x > 0 { Face::West } else { Face::East })
            } else {
                cy += step_y;
                let t = t_y;
                t_y += delta_y;
                (t, if step_y > 0 { Face::North } else { Face::South })
            };
            if let Some(mut hit) = open.take() {
                hit.exit = t;
                hits.push(hit);
            }
            let along = match face {
                Face::East | Face::West => camera.y + dy * t,
                Face::North | Face::South => camera.x + dx * t,
            };
            let cell = self.layout.cell_at(cx, cy);
            let hit = Hit { entry: t, exit: f32::INFINITY, cell, at: (cx, cy), face, along };
            match cell {
                Cell::Wall => {
                    hits.push(hit);
                    break;
                }
                Cell::Furniture { .. } => open = Some(hit),
                Cell::Floor { .. } => {}
            }
        }
        hits
    }

    fn draw_hit(&mut self, camera: Camera, column: usize, (dx, dy): (f32, f32), cos_offset: f32, hit: &Hit) {
        let near = hit.entry * cos_offset;
        let light = match hit.face {
            Face::East | Face::West => 0.8,
            Face::North | Face::South => 1.0,
        };
        let (height, grey, pattern, picture) = match hit.cell {
            Cell::Wall => {
                let kind = self.wall_room(hit).map(|room| self.layout.rooms[room].kind);
                let (grey, pattern) = kind.map_or((0.5, Pattern::Plain), |k| (k.wall_grey, k.wall));
                let face = (hit.at.0 as usize, hit.at.1 as usize, hit.face);
                let tone = self.layout.wall_tones.get(&face).copied().unwrap_or(1.0);
                (WALL_HEIGHT, grey * tone, pattern, self.layout.pictures.get(&face).copied())
            }
            Cell::Furniture { piece, .. } => {
                let kind = self.layout.pieces[piece as usize].kind;
                (kind.height, kind.grey, kind.pattern, None)
            }
            Cell::Floor { .. } => return,
        };
        let top = self.row_of(height, near).max(0.0) as usize;
        let bottom = (self.row_of(0.0, near).ceil().max(0.0) as usize).min(self.shape.height);
        let u = hit.along.rem_euclid(CELL_METRES);
        for row in top..bottom {
            let z = CAMERA_HEIGHT + (self.horizon - (row as f32 + 0.5)) * near / self.focal;
            if !(0.0..=height).contains(&z) {
                continue;
            }
            let mut value = grey * shade(pattern, hit.along, z);
            if let Some(picture) = picture {
                let inner = (0.1..CELL_METRES - 0.1).contains(&u) && (1.1..1.7).contains(&z);
                let frame = (0.06..CELL_METRES - 0.06).contains(&u) && (1.06..1.74).contains(&z);
                if inner {
                    value = picture.grey * shade(picture.pattern, u, z);
                } else if frame {
                    value = 0.1;
                }
            }
            self.put(column, row, near, value * light);
        }
        // The top of furniture lower than the camera, between its near and far edge.
        if let (Cell::Furniture { .. }, true) = (hit.cell, height < CAMERA_HEIGHT && hit.exit.is_finite()) {
            let far = hit.exit * cos_offset;
            let (first, last) =
                (self.row_of(height, far).max(0.0) as usize, self.row_of(height, near).ceil() as usize);
            for row in first..last.min(self.shape.height) {
                let below = row as f32 + 0.5 - self.horizon;
                if below <= 0.0 {
                    continue;
                }
                let depth = (CAMERA_HEIGHT - height) * self.focal / below;
                let distance = depth / cos_offset;
                let (x, y) = (camera.x + dx * distance, camera.y + dy * distance);
                self.put(column, row, depth, (grey * 1.15).min(1.0) * shade(pattern, x + y, 0.0));
            }
        }
    }

    /// The room a wall face looks into.
    fn wall_room(&self, hit: &Hit) -> Option<usize> {
        let (x, y) = hit.at;
        let (nx, ny) = match hit.face {
            Face::East => (x + 1, y),
            Face::West => (x - 1, y),
            Face::South => (x, y + 1),
            Face::North => (x, y - 1),
        };
        match self.layout.cell_at(nx, ny) {
            Cell::Floor { room } | Cell::Furniture { room, .. } => Some(room as usize),
            Cell::Wall => None,
        }
    }

    /// Draws product `index` as a billboard facing the camera; `None` when it is behind it.
    fn draw_object(&mut self, camera: Camera, index: usize) -> Option<ObjectView> {
        let object = &self.layout.objects[index];
        let (ox, oy) = (object.x - camera.x, object.y - camera.y);
        let (hx, hy) = (camera.heading.cos(), camera.heading.sin());
        let depth = ox * hx + oy * hy;
        if depth < 0.1 {
            return None;
        }
        let lateral = -ox * hy + oy * hx;
        let centre_x = self.shape.width as f32 / 2.0 + lateral * self.focal / depth;
        let (width, height) = object.product.size;
        let half = width / 2.0 * self.focal / depth;
        let (left, right) = (centre_x - half, centre_x + half);
        let (top, bottom) = (self.row_of(object.base + height, depth), self.row_of(object.base, depth));
        let grey = grey_of(object.product.color);
        let (mut drawn, mut full) = (0, 0);
        // Pixel centres inside the billboard; the depth test allows for the product's thickness.
        for row in (top - 0.5).ceil() as i64..(bottom - 0.5).ceil() as i64 {
            let v = (row as f32 + 0.5 - top) / (bottom - top);
            for column in (left - 0.5).ceil() as i64..(right - 0.5).ceil() as i64 {
                let u = (column as f32 + 0.5 - left) / (right - left);
                let Some(value) = silhouette(object.product.shape, u, v, grey) else { continue };
                full += 1;
                let inside = (0..self.shape.width as i64).contains(&column)
                    && (0..self.shape.height as i64).contains(&row);
                if inside {
                    let i = row as usize * self.shape.width + column as usize;
                    if depth - 0.15 < self.depth[i] {
                        self.depth[i] = depth - 0.15;
                        self.grey[i] = value * fog(depth);
                        drawn += 1;
                    }
                }
            }
        }
        let distance = (ox * ox + oy * oy).sqrt();
        (full > 0).then_some(ObjectView { object: index as u16, drawn, full, centre_x, distance })
    }
}

struct Hit {
    entry: f32,
    exit: f32,
    cell: Cell,
    at: (i64, i64),
    face: Face,
    along: f32,
}

/// Dimming with distance, so that depth shows.
fn fog(depth: f32) -> f32 {
    1.0 / (1.0 + 0.07 * depth)
}

/// The brightness factor of `pattern` at surface coordinates (`u`, `v`) in metres.
pub fn shade(pattern: Pattern, u: f32, v: f32) -> f32 {
    let dark = match pattern {
        Pattern::Plain => false,
        Pattern::Stripes { period } => (u / period).floor() as i64 % 2 == 0,
        Pattern::Bands { period } => (v / period).floor() as i64 % 2 == 0,
        Pattern::Checks { size } => ((u / size).floor() as i64 + (v / size).floor() as i64) % 2 == 0,
        Pattern::Bricks { height } => {
            let course = (v / height).floor() as i64;
            let shifted = u / (2.0 * height) + if course % 2 == 0 { 0.0 } else { 0.5 };
            (v / height).fract() < 0.15 || shifted.fract() < 0.08
        }
        Pattern::Planks { width } => {
            let plank = (u / width).floor();
            let seam = (v / (4.0 * width) + plank * 0.37).fract() < 0.04;
            (u / width).fract() < 0.08 || seam
        }
    };
    if dark { 0.78 } else { 1.0 }
}

/// The grey of a product's silhouette at (`u`, `v`) in its billboard (0..1 each, `v` down), or
/// `None` outside it.
fn silhouette(shape: Shape, u: f32, v: f32, grey: f32) -> Option<f32> {
    let label = |from: f32, to: f32| if (from..to).contains(&v) { 1.0 - 0.55 * grey.round() } else { grey };
    let edge = (u - 0.5).abs();
    match shape {
        Shape::Bottle => {
            let neck = v < 0.3;
            if neck && edge > 0.18 {
                return None;
            }
            Some(if neck { grey * 0.7 } else { label(0.45, 0.7) })
        }
        Shape::Can => Some(if (0.08..=0.92).contains(&v) { label(0.3, 0.6) } else { 0.8 }),
        Shape::Box => {
            Some(if (0.1..0.9).contains(&u) && (0.35..0.65).contains(&v) { label(0.0, 1.0) } else { grey })
        }
        Shape::Jar => {
            if v < 0.2 {
                return (edge < 0.42).then_some(grey * 0.5);
            }
            Some(label(0.4, 0.75))
        }
        // The right fifth is the handle, a ring beside the cup's body.
        Shape::Cup if u > 0.8 => {
            ((0.25..0.7).contains(&v) && (u > 0.92 || !(0.35..0.6).contains(&v))).then_some(grey * 0.8)
        }
        Shape::Cup => Some(grey),
    }
}
