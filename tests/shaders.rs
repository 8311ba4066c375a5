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

fn struct_members(module: &naga::Module, name: &str) -> Vec<(String, naga::Scalar)> {
    let (_, ty) = module
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("no struct {name} in shaders/linear.wgsl"));
    let naga::TypeInner::Struct { members, .. } = &ty.inner else {
        panic!("{name} is not a struct");
    };
    members
        .iter()
        .map(|m| {
            let scalar = match module.types[m.ty].inner {
                naga::TypeInner::Scalar(s) => s,
                ref other => panic!("{name}.{:?} is not a scalar: {other:?}", m.name),
            };
            (m.name.clone().unwrap_or_default(), scalar)
        })
        .collect()
}

#[test]
fn host_layouts_match_the_shader_structs() {
    for precision in [Precision::F32, Precision::F64] {
        let module = validated("shaders/linear.wgsl", gpu::LINEAR_WGSL, precision);
        let real = match precision {
            Precision::F32 => naga::Scalar::F32,
            Precision::F64 => naga::Scalar::F64,
        };
        for (name, fields) in [
            ("Coefficients", &gpu::COEFFICIENT_FIELDS[..]),
            ("State", &gpu::STATE_FIELDS[..]),
            ("Block", &gpu::BLOCK_FIELDS[..]),
        ] {
            let members = struct_members(&module, name);
            let names: Vec<&str> = members.iter().map(|(n, _)| n.as_str()).collect();
            assert_eq!(
                names, fields,
                "{name}: the host's field order differs from the shader's"
            );
            assert!(
                members.iter().all(|(_, s)| *s == real),
                "{name}: every field is `real` ({})",
                precision.name()
            );
        }
        let phase = struct_members(&module, "TrackPhase");
        assert_eq!(phase.len(), 2);
        let chunk = struct_members(&module, "Chunk");
        assert_eq!(chunk.len(), 8, "Chunk is eight u32 (gpu.rs ChunkUniform)");
        assert!(chunk.iter().all(|(_, s)| *s == naga::Scalar::U32));
    }
}
