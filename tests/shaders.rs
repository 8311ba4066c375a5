//! Every `shaders/*.wgsl` parses and validates with naga in both precisions (f32, and f64 with the
//! FLOAT64 capability), on any machine, without a device; and the host's buffer layouts in
//! `src/engine/gpu.rs` name the shader's struct fields in the shader's order.

use pantosweep::engine::gpu::{self, shader_source};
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
fn every_shader_parses_and_validates_in_both_precisions() {
    let files = shader_files();
    assert!(!files.is_empty(), "no shaders/*.wgsl");
    for path in files {
        let source = std::fs::read_to_string(&path).expect("readable shader");
        for precision in [Precision::F32, Precision::F64] {
            validated(&path.display().to_string(), &source, precision);
        }
    }
}

#[test]
fn f64_needs_the_float64_capability() {
    // The precision really is substituted: without FLOAT64 the f64 variant must be rejected.
    let text = shader_source(gpu::LINEAR_WGSL, Precision::F64);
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

#[test]
fn host_layouts_match_the_shader_structs() {
    use pantosweep::engine::gpu::layout::{LinearCarry, LinearInstance};
    use pantosweep::stats::Block;
    for precision in [Precision::F32, Precision::F64] {
        let module = validated("shaders/linear.wgsl", gpu::LINEAR_WGSL, precision);
        let (real, host): (naga::Scalar, [Vec<(String, u32, u32)>; 3]) = match precision {
            Precision::F32 => (
                naga::Scalar::F32,
                [
                    host_leaves::<LinearInstance<f32>, f32>(),
                    host_leaves::<LinearCarry<f32>, f32>(),
                    host_leaves::<Block<f32>, f32>(),
                ],
            ),
            Precision::F64 => (
                naga::Scalar::F64,
                [
                    host_leaves::<LinearInstance<f64>, f64>(),
                    host_leaves::<LinearCarry<f64>, f64>(),
                    host_leaves::<Block<f64>, f64>(),
                ],
            ),
        };
        for (name, host) in ["Instance", "State", "Block"].into_iter().zip(host) {
            let shader = leaves(&module, name, real);
            assert_eq!(
                shader,
                host,
                "{name} ({}): the shader's members (name, offset, length) differ from the host's",
                precision.name()
            );
        }
        let phase = leaves(&module, "TrackPhase", real);
        assert_eq!(phase.len(), 2);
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
            8,
            "Chunk is eight u32 (gpu/layout.rs ChunkUniform)"
        );
        assert_eq!(*span as usize, 32);
    }
}
