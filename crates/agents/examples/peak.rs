//! The core's limits that docs/performance.md's roofline divides by: the single-precision
//! matmul peak of burn-flex (a 1024³ matmul, the best of several) and the memory bandwidth of a
//! stream that reads and writes (Adam's kind: a 64 MB buffer updated in place, read and written
//! once per pass), on the threads rayon is given (RAYON_NUM_THREADS=1 for one core).
//!
//!     RAYON_NUM_THREADS=1 cargo run --release -p pigoal-agents --example peak
//!
//! Prints `matmul_gflops <value>` and `bandwidth_gbs <value>` (bench/roofline.sh reads them).

use std::hint::black_box;
use std::time::Instant;

use burn::tensor::{Device, Tensor, TensorData};

const SIDE: usize = 1024;
const TRIES: usize = 7;
/// 64 MB of f32: far beyond the caches.
const STREAM_VALUES: usize = 16 << 20;

fn main() {
    let device = Device::flex();
    let values: Vec<f32> = (0..SIDE * SIDE).map(|i| ((i % 97) as f32 - 48.0) / 97.0).collect();
    let a = Tensor::<2>::from_data(TensorData::new(values.clone(), [SIDE, SIDE]), &device);
    let b = Tensor::<2>::from_data(TensorData::new(values, [SIDE, SIDE]), &device);
    let best = (0..TRIES)
        .map(|_| {
            let start = Instant::now();
            black_box(a.clone().matmul(b.clone()).into_data());
            start.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min);
    println!("matmul_gflops {:.1}", 2.0 * (SIDE as f64).powi(3) / best / 1e9);

    let mut stream: Vec<f32> = (0..STREAM_VALUES).map(|i| i as f32).collect();
    let best = (0..TRIES)
        .map(|pass| {
            let start = Instant::now();
            let scale = 1.0 + pass as f32 * 1e-7;
            for value in stream.iter_mut() {
                *value = *value * scale + 1e-7;
            }
            black_box(&stream);
            start.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min);
    let bytes = 2.0 * (STREAM_VALUES * std::mem::size_of::<f32>()) as f64;
    println!("bandwidth_gbs {:.1}", bytes / best / 1e9);
}
