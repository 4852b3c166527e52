//! The scenes the object is shown in: the agent's own, fixed scene, and one procedurally
//! generated scene per goal, fixed like the entry of a dataset.
//!
//! A goal image shows the goal pose against its own background texture, under its own light,
//! slightly scaled and shifted, with pixel noise: the goal input is noisy, and two goals with
//! similar poses can look very different (section V-A).

use rand::RngExt;
use rand_distr::{Distribution, Normal};

use super::geometry::{Vec3, vec3};
use crate::env::EpisodeRng;

/// How the object is lit and framed, and what lies behind it.
#[derive(Clone, Debug)]
pub struct Scene {
    /// Unit vector towards the light, in camera coordinates (x right, y up, z to the camera).
    pub light: Vec3,
    /// Share of the brightness that does not depend on the light direction.
    pub ambient: f32,
    /// Object size relative to the agent's scene.
    pub scale: f32,
    /// Shift of the object's centre, as a fraction of the image width and height.
    pub offset: (f32, f32),
    pub background: Background,
    /// Standard deviation of the pixel noise added after rendering, in grey levels.
    pub pixel_noise: f32,
}

/// A grey background as a function of image coordinates in [0, 1]².
#[derive(Clone, Debug)]
pub enum Background {
    /// A plain vertical gradient.
    Gradient { top: f32, bottom: f32 },
    /// A sum of sinusoidal gratings and a rotated checkerboard around a base level.
    Texture { base: f32, gratings: Vec<Grating>, checker: Option<Checker> },
}

#[derive(Clone, Debug)]
pub struct Grating {
    pub frequency: (f32, f32),
    pub phase: f32,
    pub amplitude: f32,
}

#[derive(Clone, Debug)]
pub struct Checker {
    pub cells: f32,
    pub angle: f32,
    pub amplitude: f32,
}

impl Background {
    pub fn value(&self, u: f32, v: f32) -> f32 {
        match self {
            Background::Gradient { top, bottom } => top + (bottom - top) * v,
            Background::Texture { base, gratings, checker } => {
                let waves: f32 = gratings
                    .iter()
                    .map(|g| {
                        g.amplitude
                            * (std::f32::consts::TAU * (g.frequency.0 * u + g.frequency.1 * v) + g.phase)
                                .sin()
                    })
                    .sum();
                let squares = checker.as_ref().map_or(0.0, |c| {
                    let (s, co) = c.angle.sin_cos();
                    let (a, b) = ((co * u - s * v) * c.cells, (s * u + co * v) * c.cells);
                    let parity = (a.floor() as i64 + b.floor() as i64).rem_euclid(2);
                    if parity == 0 { c.amplitude } else { -c.amplitude }
                });
                base + waves + squares
            }
        }
    }
}

impl Scene {
    /// The agent's own scene: the same for every state, lit from the upper left front.
    pub fn agent() -> Self {
        Scene {
            light: vec3(-0.45, 0.6, 0.66).normalized(),
            ambient: 0.3,
            scale: 1.0,
            offset: (0.0, 0.0),
            background: Background::Gradient { top: 34.0, bottom: 70.0 },
            pixel_noise: 0.0,
        }
    }

    /// A goal's scene: its own background texture, light, scale and offset jitter.
    pub fn random_goal_scene(rng: &mut EpisodeRng) -> Self {
        let azimuth = rng.random_range(-70f32..70.0).to_radians();
        let elevation = rng.random_range(10f32..70.0).to_radians();
        let light = vec3(azimuth.sin() * elevation.cos(), elevation.sin(), azimuth.cos() * elevation.cos());
        let gratings = (0..rng.random_range(1..=3))
            .map(|_| Grating {
                frequency: (rng.random_range(-6f32..6.0), rng.random_range(-6f32..6.0)),
                phase: rng.random_range(0f32..std::f32::consts::TAU),
                amplitude: rng.random_range(5f32..22.0),
            })
            .collect();
        let checker = rng.random_bool(0.5).then(|| Checker {
            cells: rng.random_range(3f32..10.0),
            angle: rng.random_range(0f32..std::f32::consts::PI),
            amplitude: rng.random_range(6f32..20.0),
        });
        Scene {
            light,
            ambient: rng.random_range(0.2..0.45),
            scale: rng.random_range(0.85..1.12),
            offset: (rng.random_range(-0.06..0.06), rng.random_range(-0.06..0.06)),
            background: Background::Texture { base: rng.random_range(30f32..190.0), gratings, checker },
            pixel_noise: rng.random_range(2f32..8.0),
        }
    }

    /// Adds this scene's Gaussian pixel noise to a rendered image.
    pub fn add_pixel_noise(&self, image: &mut [u8], rng: &mut EpisodeRng) {
        let Ok(noise) = Normal::new(0.0, self.pixel_noise) else { return };
        for pixel in image {
            let noisy: f32 = *pixel as f32 + noise.sample(rng);
            *pixel = noisy.round().clamp(0.0, 255.0) as u8;
        }
    }
}
