//! Hostile files (issue 6): truncated files, counts that lie, NaN and infinite coordinates,
//! empty meshes, degenerate triangles, huge coordinates, wrong encodings, external glTF URIs.
//! Each must give a typed error whose message names the file, never a panic, and the memory
//! allocated while reading must stay bounded by the file's size, never by a count it claims.
#![allow(clippy::unwrap_used, clippy::expect_used)]
// The counting allocator below is the only unsafe code in the project: test-only.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use weldpath::io::{self, Units};
use weldpath::plan::{Cad, Scan};

mod common;

/// Counts live and peak heap bytes so the tests can bound what a parser allocates.
struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            let live = LIVE.fetch_add(layout.size(), Ordering::Relaxed) + layout.size();
            PEAK.fetch_max(live, Ordering::Relaxed);
        }
        p
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) };
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// The tests share one allocator counter: run them one at a time.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Reads `bytes` as `name` (CAD and scan), returns the error messages (None where it read) and
/// the peak extra heap used.
fn read_both(bytes: &[u8], name: &str) -> (Option<String>, Option<String>, usize) {
    let before = LIVE.load(Ordering::Relaxed);
    PEAK.store(before, Ordering::Relaxed);
    let cad = std::panic::catch_unwind(|| {
        Cad::from_bytes(bytes, name, Units::Mm)
            .err()
            .map(|e| e.to_string())
    })
    .unwrap_or_else(|_| panic!("{name}: reading as CAD panicked"));
    let scan = std::panic::catch_unwind(|| {
        Scan::from_bytes(bytes, name, Units::Mm)
            .err()
            .map(|e| e.to_string())
    })
    .unwrap_or_else(|_| panic!("{name}: reading as scan panicked"));
    let peak = PEAK.load(Ordering::Relaxed).saturating_sub(before);
    (cad, scan, peak)
}

/// Bound on what reading a file may allocate: a generous multiple of its size plus slack for
/// indices over what it really holds.
fn bound(len: usize) -> usize {
    64 * len + (4 << 20)
}

struct Tally {
    tried: usize,
    refused: usize,
}

impl Tally {
    fn check(&mut self, bytes: &[u8], name: &str, must_fail: bool) {
        let (cad, scan, peak) = read_both(bytes, name);
        self.tried += 1;
        assert!(
            peak <= bound(bytes.len()),
            "{name}: {} bytes allocated for a {} byte file",
            peak,
            bytes.len()
        );
        for e in [&cad, &scan].into_iter().flatten() {
            assert!(e.contains(name), "{name}: message must name the file: {e}");
        }
        if must_fail {
            assert!(
                cad.is_some() && scan.is_some(),
                "{name} must be refused: cad {cad:?} scan {scan:?}"
            );
        }
        if cad.is_some() || scan.is_some() {
            self.refused += 1;
        }
    }
}

fn valid_files() -> Vec<(&'static str, Vec<u8>)> {
    let mesh = common::cube_mm(10.0);
    let mut obj = String::new();
    for p in &mesh.positions {
        obj.push_str(&format!("v {} {} {}\n", p.x, p.y, p.z));
    }
    for t in &mesh.triangles {
        obj.push_str(&format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1));
    }
    let xyz: String = (0..200)
        .map(|i| format!("{} {} {}\n", i % 20, i / 20, (i % 7) as f32 * 0.1))
        .collect();
    vec![
        ("cube.stl", io::stl::write_binary(&mesh, "cube")),
        ("cube.ply", io::ply::write_binary(&mesh)),
        ("cube.glb", io::gltf::write_glb(&mesh)),
        ("cube.obj", obj.into_bytes()),
        ("points.xyz", xyz.into_bytes()),
    ]
}

#[test]
fn truncated_files_are_refused_or_read_consistently() {
    let _guard = SERIAL.lock();
    let mut tally = Tally {
        tried: 0,
        refused: 0,
    };
    for (name, bytes) in valid_files() {
        // Every cut of a small file, each to a typed error or a valid (shorter) read.
        let step = (bytes.len() / 97).max(1);
        for cut in (0..bytes.len()).step_by(step) {
            let cut_name = format!("cut{cut}-{name}");
            tally.check(&bytes[..cut], &cut_name, false);
        }
    }
    eprintln!(
        "truncations: {} tried, {} refused",
        tally.tried, tally.refused
    );
    assert!(
        tally.refused * 10 >= tally.tried * 8,
        "most truncations must be refused"
    );
}

#[test]
fn lying_counts_and_bad_values_are_refused() {
    let _guard = SERIAL.lock();
    let mut tally = Tally {
        tried: 0,
        refused: 0,
    };
    let header = |fmt: &str, n: &str| {
        format!("ply\nformat {fmt} 1.0\nelement vertex {n}\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n")
    };
    for fmt in ["ascii", "binary_little_endian", "binary_big_endian"] {
        for n in [
            "1000000000",
            "4294967295",
            "18446744073709551615",
            "-5",
            "1e9",
        ] {
            let mut b = header(fmt, n).into_bytes();
            b.extend_from_slice(&[0u8; 1000]);
            tally.check(&b, &format!("lies-{fmt}-{n}.ply"), true);
        }
    }
    // Binary STL whose count claims a billion triangles.
    let mut stl = vec![0u8; 80];
    stl.extend_from_slice(&1_000_000_000u32.to_le_bytes());
    stl.extend_from_slice(&[0u8; 500]);
    tally.check(&stl, "lies.stl", true);
    // NaN, infinity and 1e30 coordinates, in every text format.
    for bad in ["nan", "inf", "-inf", "1e30", "1e39"] {
        let obj = format!("v 0 0 0\nv {bad} 0 0\nv 0 1 0\nf 1 2 3\n");
        tally.check(obj.as_bytes(), &format!("bad-{bad}.obj"), true);
        let xyz = format!("0 0 0\n{bad} 1 2\n");
        tally.check(xyz.repeat(20).as_bytes(), &format!("bad-{bad}.xyz"), true);
        let ply = format!("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n{bad} 0 0\n0 1 0\n");
        tally.check(ply.as_bytes(), &format!("bad-{bad}.ply"), true);
        let stl = format!("solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex {bad} 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid s\n");
        tally.check(stl.as_bytes(), &format!("bad-{bad}.stl"), true);
    }
    // Empty and degenerate meshes: nothing usable for a CAD model.
    for (name, text) in [
        ("empty.obj", ""),
        ("empty.stl", "solid x\nendsolid x\n"),
        ("empty.xyz", "# nothing\n"),
        ("flat.obj", "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n"),
        ("dupes.obj", "v 0 0 0\nv 0 0 0\nv 0 0 0\nf 1 2 3\nf 1 1 1\n"),
    ] {
        tally.check(text.as_bytes(), name, true);
    }
    // Wrong encodings: UTF-16 text, random bytes, an image, a zip.
    let utf16: Vec<u8> = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"
        .encode_utf16()
        .flat_map(|c| c.to_le_bytes())
        .collect();
    tally.check(&utf16, "utf16.obj", true);
    let mut rng = weldpath::rng::Rng::new(6);
    let noise: Vec<u8> = (0..5000).map(|_| rng.below(256) as u8).collect();
    for ext in ["stl", "ply", "obj", "glb", "gltf", "xyz"] {
        tally.check(&noise, &format!("noise.{ext}"), true);
    }
    tally.check(b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR", "image.ply", true);
    tally.check(b"PK\x03\x04\x14\0\0\0", "archive.obj", true);
    // glTF pointing outside the file.
    for uri in [
        "part.bin",
        "http://example.invalid/part.bin",
        "../../etc/passwd",
        "file:///etc/passwd",
    ] {
        let gltf = format!(
            r#"{{"asset":{{"version":"2.0"}},"buffers":[{{"uri":"{uri}","byteLength":36}}],"bufferViews":[{{"buffer":0,"byteLength":36}}],"accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}}],"meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}}}}]}}],"nodes":[{{"mesh":0}}],"scenes":[{{"nodes":[0]}}],"scene":0}}"#
        );
        let name = format!("external-{}.gltf", uri.len());
        let (cad, _, _) = read_both(gltf.as_bytes(), &name);
        let e = cad.expect("external URI refused");
        assert!(e.contains("external") || e.contains("embedded"), "{e}");
        tally.tried += 1;
        tally.refused += 1;
    }
    eprintln!(
        "hostile inputs: {} tried, {} refused",
        tally.tried, tally.refused
    );
}
