//! The manipulated object: a procedurally built clothes iron.
//!
//! The paper's object is an iron (Fig. 2). Ours is built from prisms: a pointed soleplate, a
//! tapered body, a handle on two posts, and — to break the left–right mirror symmetry of a
//! real iron, which would make some rotations look alike — a dial on the left, a cord leaving
//! the back on the right and a button at the front right. Each part has its own albedo, and
//! the soleplate is the brightest, so upside-down poses read differently from upright ones.

use super::geometry::{Vec3, vec3};

/// A flat-shaded triangle with its surface brightness in [0, 1].
#[derive(Clone, Copy, Debug)]
pub struct Triangle {
    pub vertices: [Vec3; 3],
    pub albedo: f32,
}

/// The iron, centred on its bounding box and scaled to fit the unit sphere.
pub fn iron() -> Vec<Triangle> {
    let sole = [(-1.0, -0.55), (0.35, -0.55), (1.15, 0.0), (0.35, 0.55), (-1.0, 0.55)];
    let mut mesh = Vec::new();
    // Soleplate and body: the pointed footprint, tapering upwards.
    prism(&mut mesh, &sole, 1.0, 0.0, 1.0, 0.08, 0.95);
    prism(&mut mesh, &sole, 0.97, 0.08, 0.72, 0.42, 0.62);
    // Handle: rear post, front post and grip.
    cuboid(&mut mesh, vec3(-0.62, 0.62, 0.0), vec3(0.1, 0.21, 0.1), 0.32);
    cuboid(&mut mesh, vec3(0.22, 0.6, 0.0), vec3(0.08, 0.19, 0.09), 0.32);
    cuboid(&mut mesh, vec3(-0.2, 0.88, 0.0), vec3(0.62, 0.07, 0.12), 0.22);
    // Asymmetric details: dial (left), cord (back right), button (front right).
    cylinder(&mut mesh, vec3(-0.4, 0.42, 0.27), 0.13, 0.09, 12, 0.88);
    cuboid(&mut mesh, vec3(-1.22, 0.2, -0.28), vec3(0.24, 0.05, 0.05), 0.12);
    cuboid(&mut mesh, vec3(0.3, 0.45, -0.17), vec3(0.07, 0.03, 0.07), 1.0);
    normalize(&mut mesh);
    mesh
}

/// Extrudes a convex footprint in the x–z plane from height `y0` to `y1`, the footprint
/// scaled by `scale0` at the bottom and `scale1` at the top (about the origin).
fn prism(
    mesh: &mut Vec<Triangle>,
    footprint: &[(f32, f32)],
    scale0: f32,
    y0: f32,
    scale1: f32,
    y1: f32,
    albedo: f32,
) {
    let ring = |scale: f32, y: f32| -> Vec<Vec3> {
        footprint.iter().map(|&(x, z)| vec3(x * scale, y, z * scale)).collect()
    };
    let bottom = ring(scale0, y0);
    let top = ring(scale1, y1);
    let n = footprint.len();
    for i in 1..n - 1 {
        mesh.push(Triangle { vertices: [bottom[0], bottom[i], bottom[i + 1]], albedo });
        mesh.push(Triangle { vertices: [top[0], top[i + 1], top[i]], albedo });
    }
    for i in 0..n {
        let j = (i + 1) % n;
        mesh.push(Triangle { vertices: [bottom[i], bottom[j], top[j]], albedo });
        mesh.push(Triangle { vertices: [bottom[i], top[j], top[i]], albedo });
    }
}

fn cuboid(mesh: &mut Vec<Triangle>, centre: Vec3, half: Vec3, albedo: f32) {
    let rect = [(-half.x, -half.z), (half.x, -half.z), (half.x, half.z), (-half.x, half.z)];
    let start = mesh.len();
    prism(mesh, &rect, 1.0, -half.y, 1.0, half.y, albedo);
    translate(&mut mesh[start..], centre);
}

/// A vertical cylinder of `segments` sides standing on `base`.
fn cylinder(mesh: &mut Vec<Triangle>, base: Vec3, radius: f32, height: f32, segments: usize, albedo: f32) {
    let ring: Vec<(f32, f32)> = (0..segments)
        .map(|i| {
            let angle = i as f32 * std::f32::consts::TAU / segments as f32;
            (radius * angle.cos(), radius * angle.sin())
        })
        .collect();
    let start = mesh.len();
    prism(mesh, &ring, 1.0, 0.0, 1.0, height, albedo);
    translate(&mut mesh[start..], base);
}

fn translate(triangles: &mut [Triangle], offset: Vec3) {
    for vertex in triangles.iter_mut().flat_map(|t| t.vertices.iter_mut()) {
        *vertex = *vertex + offset;
    }
}

/// Centres the mesh on its bounding box and scales it into the unit sphere.
fn normalize(mesh: &mut [Triangle]) {
    let vertices = || mesh.iter().flat_map(|t| t.vertices);
    let (mut lo, mut hi) = (vec3(f32::MAX, f32::MAX, f32::MAX), vec3(f32::MIN, f32::MIN, f32::MIN));
    for v in vertices() {
        lo = vec3(lo.x.min(v.x), lo.y.min(v.y), lo.z.min(v.z));
        hi = vec3(hi.x.max(v.x), hi.y.max(v.y), hi.z.max(v.z));
    }
    let centre = (lo + hi) * 0.5;
    let radius = vertices().map(|v| (v - centre).length()).fold(0.0, f32::max);
    for vertex in mesh.iter_mut().flat_map(|t| t.vertices.iter_mut()) {
        *vertex = (*vertex - centre) * (1.0 / radius);
    }
}
