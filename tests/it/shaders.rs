//! Every model kernel (`shaders/common.wgsl` + its `shaders/*.wgsl`) parses and validates with
//! naga in both precisions (f32, and f64 with the FLOAT64 capability), on any machine, without a
//! device; and the host's `#[repr(C)]` structs that are uploaded as they are have the shader
//! structs' members, names and offsets.

use pantosweep::engine::gpu::{shader_source, Kernel};
use pantosweep::engine::Precision;
use wgpu::naga;
use wgpu::naga::valid::{Capabilities, ValidationFlags, Validator};

fn shader_files() -> Vec<std::path::PathBuf> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.expect("directory entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "wgsl"))
        .collect();
    files.sort();
    files
}

/// Parses and validates `source` in `precision`, panicking with naga's report.
fn validated(name: &str, source: &str, precision: Precision) -> naga::Module {
    let text = shader_source(source, precision);
    let module = naga::front::wgsl::parse_str(&text).unwrap_or_else(|e| {
        panic!(
            "{name} ({}) does not parse:\n{}",
            precision.name(),
            e.emit_to_string(&text)
        )
    });
    let capabilities = match precision {
        Precision::F32 => Capabilities::default(),
        Precision::F64 => Capabilities::default() | Capabilities::FLOAT64,
    };
    Validator::new(ValidationFlags::all(), capabilities)
        .validate(&module)
        .unwrap_or_else(|e| {
            panic!(
                "{name} ({}) does not validate:\n{}",
                precision.name(),
                e.emit_to_string(&text)
            )
        });
    module
}

#[test]
fn every_shader_is_a_kernel_and_validates_in_both_precisions() {
    let files = shader_files();
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    for path in &files {
        let name = path
            .strip_prefix(dir)
            .expect("under the crate")
            .to_path_buf();
        let known = name == std::path::Path::new("shaders/common.wgsl")
            || Kernel::ALL
                .iter()
                .any(|k| std::path::Path::new(k.file()) == name);
        assert!(
            known,
            "{} is neither common.wgsl nor a Kernel's file",
            name.display()
        );
    }
    for kernel in Kernel::ALL {
        let on_disk = std::fs::read_to_string(dir.join(kernel.file())).expect("readable shader");
        assert_eq!(
            on_disk,
            kernel.source(),
            "{} is the file compiled in",
            kernel.file()
        );
        for precision in [Precision::F32, Precision::F64] {
            validated(kernel.file(), kernel.source(), precision);
        }
    }
}

#[test]
fn f64_needs_the_float64_capability() {
    // The precision really is substituted: without FLOAT64 the f64 variant must be rejected.
    let text = shader_source(Kernel::Linear.source(), Precision::F64);
    let module = naga::front::wgsl::parse_str(&text).expect("parses");
    assert!(
        Validator::new(ValidationFlags::all(), Capabilities::default())
            .validate(&module)
            .is_err()
    );
}

/// The leaves of struct `name` (nested structs flattened, arrays kept whole) as (member name,
/// offset in bytes, array length or 1), every leaf checked to be `real`.
fn leaves(module: &naga::Module, name: &str, real: naga::Scalar) -> Vec<(String, u32, u32)> {
    let (handle, _) = module
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("no struct {name} in the shader"));
    let mut out = Vec::new();
    flatten(module, handle, 0, real, &mut out);
    out
}

fn flatten(
    module: &naga::Module,
    ty: naga::Handle<naga::Type>,
    base: u32,
    real: naga::Scalar,
    out: &mut Vec<(String, u32, u32)>,
) {
    let naga::TypeInner::Struct { members, .. } = &module.types[ty].inner else {
        panic!("{:?} is not a struct", module.types[ty].name);
    };
    for m in members {
        let name = m.name.clone().unwrap_or_default();
        match &module.types[m.ty].inner {
            naga::TypeInner::Scalar(s) => {
                assert_eq!(*s, real, "{name} is `real`");
                out.push((name, base + m.offset, 1));
            }
            naga::TypeInner::Array {
                base: elem, size, ..
            } => {
                assert_eq!(module.types[*elem].inner, naga::TypeInner::Scalar(real));
                let naga::ArraySize::Constant(n) = size else {
                    panic!("{name}: a fixed-size array")
                };
                out.push((name, base + m.offset, n.get()));
            }
            naga::TypeInner::Struct { .. } => flatten(module, m.ty, base + m.offset, real, out),
            other => panic!("{name}: unexpected member type {other:?}"),
        }
    }
}

/// The host struct's leaves, read off its `Debug` text with every real slot set to its own
/// index: (field name, byte offset, array length or 1). No field list is written anywhere: the
/// names come from the struct itself.
fn host_leaves<S: bytemuck::Pod + std::fmt::Debug, T: bytemuck::Pod + From<u16>>(
) -> Vec<(String, u32, u32)> {
    let n = std::mem::size_of::<S>() / std::mem::size_of::<T>();
    let reals: Vec<T> = (0..n).map(|i| T::from(i as u16)).collect();
    let value: S = bytemuck::pod_read_unaligned(bytemuck::cast_slice(&reals));
    let text = format!("{value:?}");
    let mut out = Vec::new();
    let mut rest = text.as_str();
    while let Some(colon) = rest.find(": ") {
        let name: String = rest[..colon]
            .chars()
            .rev()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect::<Vec<_>>()
            .into_iter()
            .rev()
            .collect();
        rest = &rest[colon + 2..];
        let array = rest.starts_with('[');
        let body = rest.trim_start_matches('[');
        let number: String = body
            .chars()
            .take_while(|c| c.is_ascii_digit() || *c == '.')
            .collect();
        if number.is_empty() {
            continue; // a nested struct: its fields follow
        }
        let slot: f64 = number.parse().expect("a slot index");
        let len = if array {
            body[..body.find(']').expect("array end")]
                .split(',')
                .count() as u32
        } else {
            1
        };
        out.push((name, slot as u32 * std::mem::size_of::<T>() as u32, len));
    }
    assert_eq!(
        out.iter().map(|l| l.2 as usize).sum::<usize>(),
        n,
        "every real of {} is a leaf",
        std::any::type_name::<S>()
    );
    out
}

/// Host struct `S` (at f32 and f64) against shader struct `name` of `kernel`'s module.
fn check_struct<S32, S64>(kernel: Kernel, name: &str)
where
    S32: bytemuck::Pod + std::fmt::Debug,
    S64: bytemuck::Pod + std::fmt::Debug,
{
    for precision in [Precision::F32, Precision::F64] {
        let module = validated(kernel.file(), kernel.source(), precision);
        let (real, host) = match precision {
            Precision::F32 => (naga::Scalar::F32, host_leaves::<S32, f32>()),
            Precision::F64 => (naga::Scalar::F64, host_leaves::<S64, f64>()),
        };
        assert_eq!(
            leaves(&module, name, real),
            host,
            "{name} of {} ({}): the shader's members (name, offset, length) differ from the host's",
            kernel.file(),
            precision.name()
        );
    }
}

#[test]
fn host_layouts_match_the_shader_structs() {
    use pantosweep::engine::gpu::layout::{Carry, Clock};
    use pantosweep::integrate::chain::{ChainConstants, ChainState};
    use pantosweep::integrate::coupled::CoupledConstants;
    use pantosweep::integrate::explicit::{LinearCoefficients, LinearState};
    use pantosweep::stats::Block;
    // What every kernel shares (shaders/common.wgsl), checked in each module.
    for kernel in Kernel::ALL {
        check_struct::<Clock<f32>, Clock<f64>>(kernel, "Clock");
        check_struct::<Carry<f32>, Carry<f64>>(kernel, "Carry");
        check_struct::<Block<f32>, Block<f64>>(kernel, "Block");
    }
    check_struct::<LinearCoefficients<f32>, LinearCoefficients<f64>>(
        Kernel::Linear,
        "LinearCoefficients",
    );
    check_struct::<LinearState<f32>, LinearState<f64>>(Kernel::Linear, "LinearState");
    check_struct::<ChainConstants<f32>, ChainConstants<f64>>(Kernel::Chain, "ChainConstants");
    check_struct::<ChainState<f32>, ChainState<f64>>(Kernel::Chain, "ChainState");
    check_struct::<CoupledConstants<f32>, CoupledConstants<f64>>(
        Kernel::Coupled,
        "CoupledConstants",
    );
    for precision in [Precision::F32, Precision::F64] {
        let module = validated("linear", Kernel::Linear.source(), precision);
        let real = match precision {
            Precision::F32 => naga::Scalar::F32,
            Precision::F64 => naga::Scalar::F64,
        };
        assert_eq!(leaves(&module, "TrackPhase", real).len(), 3);
        assert_eq!(
            leaves(&module, "Anchor", real).len(),
            3,
            "span, beam and wear cycles"
        );
        let chunk = module
            .types
            .iter()
            .find(|(_, t)| t.name.as_deref() == Some("Chunk"))
            .expect("struct Chunk");
        let naga::TypeInner::Struct { members, span } = &chunk.1.inner else {
            panic!("Chunk is a struct")
        };
        assert_eq!(
            members.len(),
            12,
            "Chunk is twelve u32 (gpu/layout.rs ChunkUniform)"
        );
        assert_eq!(
            *span as usize,
            std::mem::size_of::<pantosweep::engine::gpu::layout::ChunkUniform>()
        );
    }
}
