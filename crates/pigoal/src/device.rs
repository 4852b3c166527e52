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
    /// burn's wgpu backend on the best adapter wgpu finds: a GPU, or Mesa's software Vulkan
    /// (a build with `--features wgpu`).
    #[cfg(feature = "wgpu")]
    Wgpu,
}

impl DeviceChoice {
    /// The flag's value, as `--device` takes it.
    pub fn name(self) -> String {
        self.to_possible_value().expect("no variant is skipped").get_name().to_string()
    }

    /// The device, or why this machine cannot give it (a wgpu build without an adapter).
    pub fn device(self) -> anyhow::Result<Device> {
        Ok(match self {
            DeviceChoice::Flex => Device::flex(),
            // burn-tch is deprecated upstream (gone in burn 0.23); kept as an optional feature.
            #[cfg(feature = "libtorch")]
            #[allow(deprecated)]
            DeviceChoice::Libtorch => Device::libtorch(),
            #[cfg(feature = "wgpu")]
            DeviceChoice::Wgpu => wgpu_device()?,
        })
    }
}

/// wgpu's default adapter, tried with one small tensor: burn sets the device up lazily and
/// panics where wgpu finds no adapter, which here becomes a one-line error.
#[cfg(feature = "wgpu")]
fn wgpu_device() -> anyhow::Result<Device> {
    use burn::tensor::{DeviceKind, Tensor};
    let device = Device::wgpu(DeviceKind::DefaultDevice);
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let probe = std::panic::catch_unwind(|| Tensor::<1>::from_floats([1.0], &device).into_data());
    std::panic::set_hook(hook);
    match probe {
        Ok(_) => Ok(device),
        Err(panic) => {
            let reason = panic
                .downcast_ref::<String>()
                .map(String::as_str)
                .or_else(|| panic.downcast_ref::<&str>().copied())
                .unwrap_or("no reason given");
            let reason = reason.lines().next().unwrap_or_default();
            anyhow::bail!(
                "--device wgpu: wgpu found no adapter to run on (burn: {reason}); it needs a GPU's \
                 Vulkan, Metal or DirectX driver, or Mesa's software Vulkan (Debian and \
                 Ubuntu: apt-get install mesa-vulkan-drivers)"
            )
        }
    }
}
