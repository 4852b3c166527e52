//! A small software renderer: z-buffered, flat Lambert-shaded triangles in perspective,
//! supersampled for smooth edges, drawn to grey `u8` images.

use super::geometry::{Rotation, Vec3, vec3};
use super::mesh::Triangle;
use super::scene::Scene;
use crate::spec::ImageShape;

/// Each output pixel averages `SUPERSAMPLING²` samples.
const SUPERSAMPLING: usize = 3;
/// Distance from the camera to the object's centre, in object radii.
const CAMERA_DISTANCE: f32 = 4.0;
/// Radius of the unjittered object's image, as a fraction of the shorter image side.
const IMAGE_RADIUS: f32 = 0.44;

/// Renders one mesh at many poses and scenes, reusing its buffers.
pub struct Renderer {
    mesh: Vec<Triangle>,
    shape: ImageShape,
    colour: Vec<f32>,
    depth: Vec<f32>,
}

impl Renderer {
    pub fn new(mesh: Vec<Triangle>, shape: ImageShape) -> Self {
        let samples = shape.len() * SUPERSAMPLING * SUPERSAMPLING;
        Self { mesh, shape, colour: vec![0.0; samples], depth: vec![0.0; samples] }
    }

    /// Draws the mesh rotated by `rotation` in `scene` into `out` (`shape.len()` pixels).
    pub fn render(&mut self, rotation: &Rotation, scene: &Scene, out: &mut [u8]) {
        let (width, height) = (self.shape.width * SUPERSAMPLING, self.shape.height * SUPERSAMPLING);
        for y in 0..height {
            for x in 0..width {
                let (u, v) = ((x as f32 + 0.5) / width as f32, (y as f32 + 0.5) / height as f32);
                self.colour[y * width + x] = scene.background.value(u, v);
            }
        }
        self.depth.fill(0.0);
        let focal = IMAGE_RADIUS * width.min(height) as f32 * CAMERA_DISTANCE * scene.scale;
        let centre = (width as f32 * (0.5 + scene.offset.0), height as f32 * (0.5 + scene.offset.1));
        let project = |p: Vec3| {
            let inverse_depth = 1.0 / (CAMERA_DISTANCE - p.z);
            vec3(
                centre.0 + focal * p.x * inverse_depth,
                centre.1 - focal * p.y * inverse_depth,
                inverse_depth,
            )
        };
        for triangle in &self.mesh {
            let [a, b, c] = triangle.vertices.map(|v| rotation.apply(v));
            let mut normal = (b - a).cross(c - a).normalized();
            if normal.dot(vec3(0.0, 0.0, CAMERA_DISTANCE) - a) < 0.0 {
                normal = normal * -1.0; // the side the camera sees
            }
            let lambert = normal.dot(scene.light).max(0.0);
            let shade = 255.0 * triangle.albedo * (scene.ambient + (1.0 - scene.ambient) * lambert);
            fill_triangle(
                [project(a), project(b), project(c)],
                shade,
                (width, height),
                &mut self.colour,
                &mut self.depth,
            );
        }
        downsample(&self.colour, self.shape, out);
    }
}

/// Fills a projected triangle (screen x, screen y, 1/depth) where it is nearer than what
/// is drawn; the depth test compares 1/depth, which is linear in screen space.
fn fill_triangle(
    p: [Vec3; 3],
    shade: f32,
    (width, height): (usize, usize),
    colour: &mut [f32],
    depth: &mut [f32],
) {
    let area = edge(p[0], p[1], p[2].x, p[2].y);
    if area.abs() < 1e-9 {
        return;
    }
    let x0 = p.iter().map(|v| v.x).fold(f32::MAX, f32::min).floor().max(0.0) as usize;
    let x1 = (p.iter().map(|v| v.x).fold(f32::MIN, f32::max).ceil().max(0.0) as usize).min(width);
    let y0 = p.iter().map(|v| v.y).fold(f32::MAX, f32::min).floor().max(0.0) as usize;
    let y1 = (p.iter().map(|v| v.y).fold(f32::MIN, f32::max).ceil().max(0.0) as usize).min(height);
    for y in y0..y1 {
        for x in x0..x1 {
            let (px, py) = (x as f32 + 0.5, y as f32 + 0.5);
            let w0 = edge(p[1], p[2], px, py) / area;
            let w1 = edge(p[2], p[0], px, py) / area;
            let w2 = 1.0 - w0 - w1;
            if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
                continue;
            }
            let inverse_depth = w0 * p[0].z + w1 * p[1].z + w2 * p[2].z;
            let index = y * width + x;
            if inverse_depth > depth[index] {
                depth[index] = inverse_depth;
                colour[index] = shade;
            }
        }
    }
}

fn edge(a: Vec3, b: Vec3, x: f32, y: f32) -> f32 {
    (b.x - a.x) * (y - a.y) - (b.y - a.y) * (x - a.x)
}

fn downsample(colour: &[f32], shape: ImageShape, out: &mut [u8]) {
    let width = shape.width * SUPERSAMPLING;
    for y in 0..shape.height {
        for x in 0..shape.width {
            let mut sum = 0.0;
            for dy in 0..SUPERSAMPLING {
                let row = (y * SUPERSAMPLING + dy) * width + x * SUPERSAMPLING;
                sum += colour[row..row + SUPERSAMPLING].iter().sum::<f32>();
            }
            let mean = sum / (SUPERSAMPLING * SUPERSAMPLING) as f32;
            out[y * shape.width + x] = mean.round().clamp(0.0, 255.0) as u8;
        }
    }
}
