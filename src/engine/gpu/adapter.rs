//! Finding the adapter: wgpu's environment conventions, and what `pantosweep adapters` shows.

use crate::error::SimError;

/// What `pantosweep adapters` shows of one adapter.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AdapterSummary {
    pub name: String,
    /// `Vulkan`, `Metal`, `Dx12`, `Gl`.
    pub backend: String,
    /// `DiscreteGpu`, `IntegratedGpu`, `VirtualGpu`, `Cpu` (a software rasteriser), `Other`.
    pub device_type: String,
    /// The driver and its version, where the backend reports them.
    pub driver: String,
    /// Whether the adapter offers `SHADER_F64` (`--precision f64` on the GPU).
    pub shader_f64: bool,
    /// Whether it runs compute shaders at all.
    pub compute: bool,
}

impl AdapterSummary {
    fn of(adapter: &wgpu::Adapter) -> Self {
        let info = adapter.get_info();
        let driver = [info.driver.as_str(), info.driver_info.as_str()]
            .iter()
            .filter(|s| !s.is_empty())
            .cloned()
            .collect::<Vec<_>>()
            .join(" ");
        AdapterSummary {
            name: info.name.clone(),
            backend: format!("{:?}", info.backend),
            device_type: format!("{:?}", info.device_type),
            driver,
            shader_f64: adapter.features().contains(wgpu::Features::SHADER_F64),
            compute: has_compute(adapter),
        }
    }
}

pub(super) fn has_compute(adapter: &wgpu::Adapter) -> bool {
    adapter
        .get_downlevel_capabilities()
        .flags
        .contains(wgpu::DownlevelFlags::COMPUTE_SHADERS)
}

/// A wgpu instance with its options from the environment (`WGPU_BACKEND`, …).
pub(super) fn new_instance() -> wgpu::Instance {
    wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env())
}

/// Every adapter wgpu finds (within `WGPU_BACKEND`), in its enumeration order.
pub fn list_adapters() -> Vec<AdapterSummary> {
    let instance = new_instance();
    pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()))
        .iter()
        .map(AdapterSummary::of)
        .collect()
}

/// The adapter the engine uses, by wgpu's environment conventions (see the module doc).
pub(super) fn choose_adapter(instance: &wgpu::Instance) -> Result<wgpu::Adapter, SimError> {
    let adapters: Vec<wgpu::Adapter> =
        pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()));
    if adapters.is_empty() {
        let backends = std::env::var("WGPU_BACKEND")
            .map(|b| format!(" (WGPU_BACKEND={b})"))
            .unwrap_or_default();
        return Err(SimError::Gpu(format!("no GPU adapter found{backends}")));
    }
    let names = || {
        adapters
            .iter()
            .map(|a| {
                let i = a.get_info();
                format!("{} ({:?})", i.name, i.backend)
            })
            .collect::<Vec<_>>()
            .join(", ")
    };
    if let Ok(wanted) = std::env::var("WGPU_ADAPTER_NAME") {
        let needle = wanted.to_lowercase();
        let found = adapters
            .iter()
            .find(|a| a.get_info().name.to_lowercase().contains(&needle) && has_compute(a));
        return match found {
            Some(a) => Ok(a.clone()),
            None => Err(SimError::Gpu(format!(
                "WGPU_ADAPTER_NAME={wanted} matches no adapter with compute shaders; found: {}",
                names()
            ))),
        };
    }
    let low_power = wgpu::PowerPreference::from_env() == Some(wgpu::PowerPreference::LowPower);
    let rank = |a: &wgpu::Adapter| {
        let info = a.get_info();
        let kind = match info.device_type {
            wgpu::DeviceType::DiscreteGpu => {
                if low_power {
                    1
                } else {
                    0
                }
            }
            wgpu::DeviceType::IntegratedGpu => {
                if low_power {
                    0
                } else {
                    1
                }
            }
            wgpu::DeviceType::VirtualGpu => 2,
            wgpu::DeviceType::Other => 3,
            wgpu::DeviceType::Cpu => 4,
        };
        let backend = if info.backend == wgpu::Backend::Gl {
            1
        } else {
            0
        };
        let f64_missing = !a.features().contains(wgpu::Features::SHADER_F64) as u8;
        (kind, backend, f64_missing)
    };
    adapters
        .iter()
        .filter(|a| has_compute(a))
        .min_by_key(|a| rank(a))
        .cloned()
        .ok_or_else(|| {
            SimError::Gpu(format!(
                "no GPU adapter with compute shaders found; found: {}",
                names()
            ))
        })
}
