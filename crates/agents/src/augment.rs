//! The data augmentations of RAD and CURL on goal inputs (section V-B): random translation for
//! image goals (RAD's pad-and-crop: shift by up to `shift` pixels, edges replicated), random
//! amplitude scaling for vector goals (each row times α ~ U(lo, hi)).

use rand::RngExt;

use pigoal_envs::{EpisodeRng, InputForm};

/// Returns an augmented copy of a batch of goal inputs (`rows × form.len()`).
pub fn augment(
    goals: &[f32],
    form: InputForm,
    shift: usize,
    amplitude: (f32, f32),
    rng: &mut EpisodeRng,
) -> Vec<f32> {
    match form {
        InputForm::Image(shape) => {
            let mut out = vec![0.0; goals.len()];
            for (image, shifted) in goals.chunks_exact(shape.len()).zip(out.chunks_exact_mut(shape.len())) {
                let span = shift as i64;
                let (dx, dy) = (rng.random_range(-span..=span), rng.random_range(-span..=span));
                for y in 0..shape.height {
                    let source_y = (y as i64 + dy).clamp(0, shape.height as i64 - 1) as usize;
                    for x in 0..shape.width {
                        let source_x = (x as i64 + dx).clamp(0, shape.width as i64 - 1) as usize;
                        let (to, from) = (y * shape.width + x, source_y * shape.width + source_x);
                        let c = shape.channels;
                        shifted[to * c..][..c].copy_from_slice(&image[from * c..][..c]);
                    }
                }
            }
            out
        }
        InputForm::Vector { dim } => goals
            .chunks_exact(dim)
            .flat_map(|row| {
                let alpha = rng.random_range(amplitude.0..=amplitude.1);
                row.iter().map(move |v| v * alpha)
            })
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;

    use super::*;
    use pigoal_envs::ImageShape;

    #[test]
    fn translation_shifts_the_image_and_replicates_its_edges() {
        let shape = ImageShape::new(3, 3);
        let image: Vec<f32> = (0..9).map(|v| v as f32).collect();
        let mut rng = EpisodeRng::seed_from_u64(0);
        for _ in 0..20 {
            let out = augment(&image, InputForm::Image(shape), 1, (1.0, 1.0), &mut rng);
            // Some shift (dx, dy) in [-1, 1]² explains every output pixel.
            let explained = (-1i64..=1).any(|dx| {
                (-1i64..=1).any(|dy| {
                    (0..9).all(|i| {
                        let (x, y) = ((i % 3) as i64, (i / 3) as i64);
                        let source = (y + dy).clamp(0, 2) * 3 + (x + dx).clamp(0, 2);
                        out[i as usize] == image[source as usize]
                    })
                })
            });
            assert!(explained, "{out:?}");
        }
    }

    #[test]
    fn amplitude_scaling_scales_each_row_by_one_factor_in_range() {
        let goals = vec![1.0, 2.0, -1.0, 4.0];
        let out =
            augment(&goals, InputForm::Vector { dim: 2 }, 0, (0.6, 1.4), &mut EpisodeRng::seed_from_u64(1));
        for (row, scaled) in goals.chunks(2).zip(out.chunks(2)) {
            let alpha = scaled[0] / row[0];
            assert!((0.6..=1.4).contains(&alpha));
            assert!((scaled[1] - row[1] * alpha).abs() < 1e-6);
        }
    }
}
