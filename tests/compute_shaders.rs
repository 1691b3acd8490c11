//! Every WGSL file parses and validates with naga (no GPU needed), is registered in
//! `compute::shaders::SHADERS` with the entry points it really has, and declares the
//! `struct Op` exactly as large as the Rust `OpParams`.

#![allow(clippy::unwrap_used)]

use risc::compute::shaders::{self, Kernel, OpParams, SHADERS};
use std::collections::BTreeSet;

fn module(file: &shaders::ShaderFile) -> naga::Module {
    let src = shaders::full_source(file);
    naga::front::wgsl::parse_str(&src)
        .unwrap_or_else(|e| panic!("{}: {}", file.file, e.emit_to_string(&src)))
}

#[test]
fn every_shader_parses_and_validates() {
    for file in SHADERS {
        let m = module(file);
        let mut v = naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::default(),
        );
        if let Err(e) = v.validate(&m) {
            panic!(
                "{}: {}",
                file.file,
                e.emit_to_string(&shaders::full_source(file))
            );
        }
        let entries: BTreeSet<&str> = m.entry_points.iter().map(|e| e.name.as_str()).collect();
        let listed: BTreeSet<&str> = file.entry_points.iter().copied().collect();
        assert_eq!(entries, listed, "{}: entry points", file.file);
    }
}

#[test]
fn every_wgsl_file_is_registered() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/shaders");
    let on_disk: BTreeSet<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".wgsl"))
        .collect();
    let registered: BTreeSet<String> = SHADERS.iter().map(|f| f.file.to_string()).collect();
    assert_eq!(
        on_disk, registered,
        "shaders/ and compute::shaders::SHADERS differ"
    );
    for file in SHADERS {
        let text = std::fs::read_to_string(format!("{dir}/{}", file.file)).unwrap();
        assert_eq!(text, file.source, "{} is stale in the binary", file.file);
    }
}

#[test]
fn every_kernel_names_a_real_entry_point() {
    for k in Kernel::ALL {
        let (file, entry) = k.source();
        assert!(file.entry_points.contains(&entry), "{k:?}");
    }
}

#[test]
fn op_struct_matches_the_rust_layout() {
    let m = module(&SHADERS[0]);
    let (_, ty) = m
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some("Op"))
        .expect("struct Op in the prelude");
    let naga::TypeInner::Struct { span, ref members } = ty.inner else {
        panic!("Op is not a struct")
    };
    assert_eq!(span as usize, std::mem::size_of::<OpParams>());
    assert_eq!(members.len(), std::mem::size_of::<OpParams>() / 4);
}

#[test]
fn tape_params_struct_matches_the_rust_layout() {
    let m = module(&SHADERS[shaders::TRAIN_SHADER]);
    let (_, ty) = m
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some("TapeParams"))
        .expect("struct TapeParams in the training prelude");
    let naga::TypeInner::Struct { span, ref members } = ty.inner else {
        panic!("TapeParams is not a struct")
    };
    let size = std::mem::size_of::<shaders::TapeParams>();
    assert_eq!(span as usize, size);
    assert_eq!(members.len(), size / 4);
}
