//! `adapters`: the GPU adapters wgpu finds, and which one the GPU engine would take.

use anyhow::Result;
use pantosweep::engine::gpu;

/// Lists the adapters (name, backend, device type, SHADER_F64), or says none was found.
pub fn adapters() -> Result<()> {
    let found = gpu::list_adapters();
    if found.is_empty() {
        let backends = std::env::var("WGPU_BACKEND")
            .map(|b| format!(" (WGPU_BACKEND={b})"))
            .unwrap_or_default();
        println!("no GPU adapter found{backends}; --engine auto uses the CPU engine");
        return Ok(());
    }
    println!(
        "{:<3} {:<40} {:<8} {:<14} {:<10} {:<8} driver",
        "#", "name", "backend", "type", "SHADER_F64", "compute"
    );
    for (i, a) in found.iter().enumerate() {
        println!(
            "{:<3} {:<40} {:<8} {:<14} {:<10} {:<8} {}",
            i,
            a.name,
            a.backend,
            a.device_type,
            if a.shader_f64 { "yes" } else { "no" },
            if a.compute { "yes" } else { "no" },
            a.driver
        );
    }
    match gpu::GpuEngine::new() {
        Ok(engine) => println!(
            "--engine gpu uses: {} ({:?}){}",
            engine.adapter_name(),
            engine.adapter_info().backend,
            if engine.is_software() {
                "; a software adapter: --engine auto uses the CPU engine instead"
            } else {
                ""
            }
        ),
        Err(e) => println!("--engine gpu: {e}"),
    }
    println!("(WGPU_BACKEND limits the backends, e.g. vulkan; WGPU_ADAPTER_NAME picks an adapter by name)");
    Ok(())
}
