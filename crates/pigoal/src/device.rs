//! `--device`: where the networks run, one flag shared by every command that builds an agent
//! (train, eval, collect, viz and sweep).

use burn::tensor::Device;
use clap::ValueEnum;

/// The burn backends this build can run on.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum DeviceChoice {
    /// burn's pure-Rust CPU backend (deterministic, needs nothing but Rust).
    Flex,
    /// burn's LibTorch backend on the CPU (a build with `--features libtorch`).
    #[cfg(feature = "libtorch")]
    Libtorch,
}

impl DeviceChoice {
    /// The flag's value, as `--device` takes it.
    pub fn name(self) -> String {
        self.to_possible_value().expect("no variant is skipped").get_name().to_string()
    }

    pub fn device(self) -> Device {
        match self {
            DeviceChoice::Flex => Device::flex(),
            // burn-tch is deprecated upstream (gone in burn 0.23); kept as an optional feature.
            #[cfg(feature = "libtorch")]
            #[allow(deprecated)]
            DeviceChoice::Libtorch => Device::libtorch(),
        }
    }
}
