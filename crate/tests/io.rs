//! File parsers: STL, PLY, OBJ, glTF, XYZ — hand-written files in every encoding, round trips,
//! the real files under `../shared/data` (`common::shared_data_file`), and malformed input that must give errors, never panics.

#![allow(clippy::unwrap_used)]

use glam::{DVec3, Vec3};
use weldpath::error::{Error, Location};
use weldpath::io::{self, gltf, obj, ply, stl, xyz, Units};
use weldpath::Mesh;

mod common;

// ---------------------------------------------------------------------------------------------
// helpers

fn close(a: Vec3, b: Vec3, tol: f32) -> bool {
    (a - b).abs().max_element() <= tol
}

fn extent(m: &Mesh) -> DVec3 {
    let b = m.aabb().unwrap();
    b.max - b.min
}

fn location(e: &Error) -> Option<Location> {
    match e {
        Error::Parse { location, .. } => location.clone(),
        _ => None,
    }
}

/// Every triangle as a sorted triple of its corner coordinates (independent of vertex order).
fn triangle_set(m: &Mesh) -> Vec<[[i64; 3]; 3]> {
    let key = |p: Vec3| [p.x, p.y, p.z].map(|c| (c as f64 * 1e4).round() as i64);
    let mut out: Vec<[[i64; 3]; 3]> = (0..m.triangles.len())
        .map(|i| {
            let mut t = m.triangle(i).map(key);
            // rotate so the smallest corner is first, keeping the winding
            let k = (0..3).min_by_key(|&k| t[k]).unwrap();
            t.rotate_left(k);
            t
        })
        .collect();
    out.sort();
    out
}

/// Tiny deterministic generator for the robustness tests.
struct XorShift(u64);
impl XorShift {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
}

/// Truncations and random byte changes of `bytes` must never panic.
fn never_panics(bytes: &[u8], reader: fn(&[u8], &str) -> weldpath::Result<Mesh>) {
    let step = (bytes.len() / 300).max(1);
    for n in (0..bytes.len()).step_by(step) {
        let _ = reader(&bytes[..n], "cut");
    }
    let mut rng = XorShift(0x9E37_79B9_7F4A_7C15);
    // WELDPATH_FUZZ_ROUNDS=100000 for a longer run.
    let rounds = std::env::var("WELDPATH_FUZZ_ROUNDS")
        .ok()
        .and_then(|r| r.parse().ok())
        .unwrap_or(300);
    for _ in 0..rounds {
        let mut b = bytes.to_vec();
        for _ in 0..1 + rng.next() % 4 {
            let i = (rng.next() as usize) % b.len().max(1);
            if let Some(x) = b.get_mut(i) {
                *x = match rng.next() % 4 {
                    0 => 0xFF,
                    1 => 0,
                    2 => b"0123456789 -.\n"[(rng.next() % 14) as usize],
                    _ => rng.next() as u8,
                };
            }
        }
        let _ = reader(&b, "mutated");
    }
}

// ---------------------------------------------------------------------------------------------
// STL

const ASCII_STL: &str = "solid tetra
  facet normal 0 0 -1
    outer loop
      vertex 0 0 0
      vertex 0 10 0
      vertex 10 0 0
    endloop
  endfacet
  facet normal 0 -1 0
    outer loop
      vertex 0 0 0
      vertex 10 0 0
      vertex 0 0 10
    endloop
  endfacet
  facet normal -1 0 0
    outer loop
      vertex 0 0 0
      vertex 0 0 10
      vertex 0 10 0
    endloop
  endfacet
  facet normal 0.577 0.577 0.577
    outer loop
      vertex 10 0 0
      vertex 0 10 0
      vertex 0 0 10.5e0
    endloop
  endfacet
endsolid tetra
";

#[test]
fn stl_ascii_is_read_and_welded() {
    let m = stl::read(ASCII_STL.as_bytes(), "tetra.stl").unwrap();
    assert_eq!(m.triangles.len(), 4);
    // the last facet's apex is 10.5, not 10: 5 distinct corners
    assert_eq!(m.positions.len(), 5);
    assert!(m.positions.contains(&Vec3::new(0.0, 0.0, 10.5)));
    assert!(m.positions.contains(&Vec3::new(10.0, 0.0, 0.0)));
    assert_eq!(
        m.triangle(0),
        [
            Vec3::ZERO,
            Vec3::new(0.0, 10.0, 0.0),
            Vec3::new(10.0, 0.0, 0.0)
        ]
    );
    // CRLF line ends and upper-case keywords
    let crlf = ASCII_STL.replace('\n', "\r\n").replace("vertex", "VERTEX");
    assert_eq!(stl::read(crlf.as_bytes(), "crlf.stl").unwrap(), m);
}

#[test]
fn stl_ascii_errors_give_the_line() {
    let bad = ASCII_STL.replace(
        "vertex 10 0 0\n    endloop",
        "vertex 10 zero 0\n    endloop",
    );
    let e = stl::read(bad.as_bytes(), "bad.stl").unwrap_err();
    assert_eq!(location(&e), Some(Location::Line(6)), "{e}");
    let text = e.to_string();
    assert!(
        text.contains("bad.stl") && text.contains("'zero'"),
        "{text}"
    );

    let cut = &ASCII_STL[..ASCII_STL.find("endloop").unwrap()];
    let e = stl::read(cut.as_bytes(), "cut.stl")
        .unwrap_err()
        .to_string();
    assert!(e.contains("truncated") && e.contains("line 2"), "{e}");
}

#[test]
fn stl_binary_round_trip_with_solid_header() {
    let cube = common::cube_mm(1.0);
    let bytes = stl::write_binary(&cube, "solid cube, but binary: facet vertex endsolid");
    assert_eq!(bytes.len(), 84 + 50 * 12);
    assert!(bytes.starts_with(b"solid cube"));
    // facet normal of the first triangle (z = 0 face, seen from below)
    let n: Vec<f32> = (0..3)
        .map(|k| f32::from_le_bytes(bytes[84 + 4 * k..88 + 4 * k].try_into().unwrap()))
        .collect();
    assert_eq!(n, vec![0.0, 0.0, -1.0]);
    let back = stl::read(&bytes, "cube.stl").unwrap();
    assert_eq!(back.positions.len(), 8, "welded");
    assert_eq!(back.triangles.len(), 12);
    assert_eq!(triangle_set(&back), triangle_set(&cube));
}

#[test]
fn stl_truncated_binary_is_an_error() {
    let bytes = stl::write_binary(&common::cube_mm(1.0), "solid cube");
    let cut = &bytes[..bytes.len() - 30];
    let e = stl::read(cut, "part.stl").unwrap_err();
    assert_eq!(location(&e), Some(Location::Byte(cut.len())));
    let text = e.to_string();
    assert!(
        text.contains("part.stl")
            && text.contains("truncated")
            && text.contains("12 triangles")
            && text.contains("684 bytes")
            && text.contains(&format!("{} bytes", cut.len())),
        "{text}"
    );
    // a claimed count of 4 billion triangles in a 100-byte file: error, no allocation
    let mut huge = vec![b' '; 100];
    huge[80..84].copy_from_slice(&u32::MAX.to_le_bytes());
    let text = stl::read(&huge, "huge.stl").unwrap_err().to_string();
    assert!(
        text.contains("truncated") && text.contains("4294967295 triangles"),
        "{text}"
    );
    assert!(stl::read(b"", "empty.stl").is_err());
    assert!(stl::read(&[0u8; 83], "short.stl").is_err());
}

/// Issue 13: a text file renamed .stl is "not an STL file", not a truncated binary STL whose
/// header claims billions of triangles; the CLI and the page get the same message.
#[test]
fn issue_13_a_text_file_named_stl_is_not_an_stl_file() {
    let notes = "Weld notes for the bracket: check the fillet on the +y side before welding.\nSecond line of the notes, long enough to pass the 84-byte header.\n";
    for (bytes, name) in [
        (notes.as_bytes(), "notes.stl"),
        ("short note".as_bytes(), "short.stl"),
        ("\u{feff}Schweißnaht prüfen: Kehlnaht an der Rippe, Länge 120 mm, a = 4 mm, zweimal gemessen.\n".as_bytes(), "utf8.stl"),
    ] {
        let e = stl::read(bytes, name).unwrap_err();
        assert!(matches!(e, Error::NotFormat { what: "STL file", .. }), "{name}: {e:?}");
        let text = e.to_string();
        assert!(
            text.starts_with("this is not an STL file: it starts with text that is neither 'solid' nor a binary header")
                && text.ends_with(&format!(" — {name}")),
            "{text}"
        );
        assert!(!text.contains("truncated"), "{text}");
    }
    // Through the extension dispatch too (what the CLI and the page call).
    let e = io::read_cad(notes.as_bytes(), "notes.stl", Units::Mm).unwrap_err();
    assert!(matches!(e, Error::NotFormat { .. }), "{e:?}");
    // Still STL faults, not "not STL": ASCII that starts with 'solid', a binary header padded
    // with NULs, a binary count of 0xFFFFFFFF after a header of spaces.
    let ascii = stl::read(b"solid bracket\nfacet normal 0 0 1\n", "bracket.stl").unwrap_err();
    assert!(matches!(ascii, Error::Parse { .. }), "{ascii:?}");
    let mut cut = stl::write_binary(&common::cube_mm(1.0), "exported by a CAD system");
    cut.truncate(300);
    assert!(stl::read(&cut, "cut.stl")
        .unwrap_err()
        .to_string()
        .contains("truncated"));
    let mut huge = vec![b' '; 100];
    huge[80..84].copy_from_slice(&u32::MAX.to_le_bytes());
    assert!(stl::read(&huge, "huge.stl")
        .unwrap_err()
        .to_string()
        .contains("truncated"));
}

#[test]
fn stl_real_cad_parts() {
    // (file, triangles, welded vertices, extent, header starts with "solid")
    let cases = [
        ("angle_block.STL", 704, 352, [1.339, 1.000, 1.352], true),
        ("featuretype.STL", 3476, 1722, [5.0, 2.5, 1.375], false),
        ("idler_riser.STL", 1572, 782, [2.656, 2.953, 0.625], true),
        ("plate_holes.STL", 1252, 618, [203.2, 304.8, 12.7], true),
    ];
    for (name, triangles, vertices, size, solid) in cases {
        let Some(bytes) = common::shared_data_file(&format!("trimesh-cad-parts/{name}")) else {
            return;
        };
        assert_eq!(bytes.starts_with(b"solid"), solid, "{name}");
        let m = stl::read(&bytes, name).unwrap();
        assert_eq!(m.triangles.len(), triangles, "{name} triangles");
        assert_eq!(m.positions.len(), vertices, "{name} welded vertices");
        let e = extent(&m);
        for k in 0..3 {
            assert!((e[k] - size[k]).abs() < 2e-3, "{name} extent {e:?}");
        }
        m.validate("STL file", name).unwrap();
        // every edge is shared by exactly two triangles: the weld closed the soup
        let mut edges = std::collections::HashMap::new();
        for t in &m.triangles {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                *edges.entry((a.min(b), a.max(b))).or_insert(0) += 1;
            }
        }
        assert!(
            edges.values().all(|&c| c == 2),
            "{name} is not closed after welding"
        );
    }
    // through the dispatcher, inches to mm
    if let Some(bytes) = common::shared_data_file("trimesh-cad-parts/featuretype.STL") {
        let m = io::read_cad(&bytes, "featuretype.STL", Units::In).unwrap();
        assert!((extent(&m).x - 127.0).abs() < 1e-3);
    }
}

#[test]
fn stl_never_panics() {
    never_panics(ASCII_STL.as_bytes(), stl::read);
    never_panics(
        &stl::write_binary(&common::cube_mm(1.0), "solid x"),
        stl::read,
    );
}

// ---------------------------------------------------------------------------------------------
// PLY

fn ply_header(format: &str, body: &str) -> Vec<u8> {
    format!("ply\nformat {format} 1.0\ncomment hand-written\nobj_info some scanner 1\n{body}end_header\n")
        .into_bytes()
}

/// The square [0,2]x[0,3] at z=1 as one quad, plus an ignored list element and extra properties.
const SQUARE: [[f64; 3]; 4] = [
    [0.0, 0.0, 1.0],
    [2.0, 0.0, 1.0],
    [2.0, 3.0, 1.0],
    [0.0, 3.0, 1.0],
];

fn check_square(m: &Mesh) {
    let expect: Vec<Vec3> = SQUARE
        .iter()
        .map(|p| DVec3::from_array(*p).as_vec3())
        .collect();
    assert_eq!(m.positions, expect);
    assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
}

#[test]
fn ply_ascii_with_list_element_first() {
    let mut bytes = ply_header(
        "ascii",
        "element range_grid 3\nproperty list uchar int vertex_indices\n\
         element vertex 4\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\n\
         element face 1\nproperty uchar flags\nproperty list uchar int vertex_indices\n",
    );
    bytes.extend_from_slice(b"1 0\n0\n2 1 2\n0 0 1 255\n2 0 1 0\n2 3 1 7\n0 3 1 9\n5 4 0 1 2 3\n");
    check_square(&ply::read(&bytes, "a.ply").unwrap());
}

#[test]
fn ply_binary_little_endian_doubles_uchar_list() {
    let mut bytes = ply_header(
        "binary_little_endian",
        "element vertex 4\nproperty double x\nproperty double y\nproperty double z\n\
         property float confidence\nelement face 1\nproperty list uchar int vertex_indices\n\
         element material 2\nproperty list int float values\nproperty short id\n",
    );
    for p in SQUARE {
        for c in p {
            bytes.extend_from_slice(&c.to_le_bytes());
        }
        bytes.extend_from_slice(&0.5f32.to_le_bytes());
    }
    bytes.push(4);
    for i in 0..4i32 {
        bytes.extend_from_slice(&i.to_le_bytes());
    }
    // two skipped list elements: 2 floats + short, 0 floats + short
    bytes.extend_from_slice(&2i32.to_le_bytes());
    bytes.extend_from_slice(&1.0f32.to_le_bytes());
    bytes.extend_from_slice(&2.0f32.to_le_bytes());
    bytes.extend_from_slice(&7i16.to_le_bytes());
    bytes.extend_from_slice(&0i32.to_le_bytes());
    bytes.extend_from_slice(&8i16.to_le_bytes());
    check_square(&ply::read(&bytes, "le.ply").unwrap());

    // one byte short: an error at the byte where the data ends
    let e = ply::read(&bytes[..bytes.len() - 1], "le.ply").unwrap_err();
    assert!(matches!(location(&e), Some(Location::Byte(_))), "{e}");
    assert!(e.to_string().contains("truncated"), "{e}");
}

#[test]
fn ply_binary_big_endian_int_counts_normals_faces_first() {
    let mut bytes = ply_header(
        "binary_big_endian",
        "element face 2\nproperty list int uint vertex_index\nproperty uchar red\n\
         element vertex 4\nproperty float32 x\nproperty float32 y\nproperty float32 z\n\
         property float32 nx\nproperty float32 ny\nproperty float32 nz\nproperty uint8 alpha\n",
    );
    for face in [[0u32, 1, 2], [0, 2, 3]] {
        bytes.extend_from_slice(&3i32.to_be_bytes());
        for v in face {
            bytes.extend_from_slice(&v.to_be_bytes());
        }
        bytes.push(200);
    }
    for p in SQUARE {
        for c in p {
            bytes.extend_from_slice(&(c as f32).to_be_bytes());
        }
        for c in [0.0f32, 0.0, 2.0] {
            bytes.extend_from_slice(&c.to_be_bytes());
        }
        bytes.push(1);
    }
    let m = ply::read(&bytes, "be.ply").unwrap();
    check_square(&m);
    assert_eq!(
        m.normals,
        Some(vec![Vec3::Z; 4]),
        "normals are read and normalised"
    );
}

#[test]
fn ply_integer_coordinates_and_type_aliases() {
    let mut bytes = ply_header(
        "binary_little_endian",
        "element vertex 3\nproperty short x\nproperty ushort y\nproperty int8 z\n\
         element face 1\nproperty list uint16 int32 vertex_indices\n",
    );
    for (x, y, z) in [(-5i16, 7u16, -1i8), (300, 0, 0), (0, 65535, 127)] {
        bytes.extend_from_slice(&x.to_le_bytes());
        bytes.extend_from_slice(&y.to_le_bytes());
        bytes.push(z as u8);
    }
    bytes.extend_from_slice(&3u16.to_le_bytes());
    for i in 0..3i32 {
        bytes.extend_from_slice(&i.to_le_bytes());
    }
    let m = ply::read(&bytes, "int.ply").unwrap();
    assert_eq!(
        m.positions,
        vec![
            Vec3::new(-5.0, 7.0, -1.0),
            Vec3::new(300.0, 0.0, 0.0),
            Vec3::new(0.0, 65535.0, 127.0)
        ]
    );
    assert_eq!(m.triangles, vec![[0, 1, 2]]);
}

#[test]
fn ply_huge_counts_are_errors_not_allocations() {
    for format in ["binary_little_endian", "binary_big_endian", "ascii"] {
        let mut bytes = ply_header(
            format,
            "element vertex 1000000000\nproperty float x\nproperty float y\nproperty float z\n",
        );
        bytes.extend_from_slice(&[0x30, 0x20, 0x30, 0x20, 0x30, 0x0A, 0x31, 0x20]);
        let e = ply::read(&bytes, "huge.ply").unwrap_err().to_string();
        assert!(
            e.contains("huge.ply") && e.contains("truncated"),
            "{format}: {e}"
        );
        assert!(e.contains("1000000000"), "{format}: {e}");
    }
    // a list claiming 2 billion indices
    let mut bytes = ply_header(
        "binary_little_endian",
        "element vertex 0\nproperty float x\nproperty float y\nproperty float z\n\
         element face 1\nproperty list int int vertex_indices\n",
    );
    bytes.extend_from_slice(&i32::MAX.to_le_bytes());
    let e = ply::read(&bytes, "list.ply").unwrap_err().to_string();
    assert!(e.contains("truncated"), "{e}");
    // a count beyond u64
    let bytes = ply_header(
        "ascii",
        "element vertex 99999999999999999999999\nproperty float x\n",
    );
    assert!(ply::read(&bytes, "x.ply").is_err());
}

#[test]
fn ply_bad_face_index_names_the_face() {
    let mut bytes = ply_header(
        "binary_little_endian",
        "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n\
         element face 2\nproperty list uchar int vertex_indices\n",
    );
    let header_len = bytes.len();
    bytes.extend_from_slice(&[0u8; 36]);
    for face in [[0i32, 1, 2], [2, 1, 3]] {
        bytes.push(3);
        for v in face {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
    }
    let e = ply::read(&bytes, "idx.ply").unwrap_err();
    assert_eq!(
        location(&e),
        Some(Location::Byte(header_len + 36 + 13)),
        "{e}"
    );
    let text = e.to_string();
    assert!(
        text.contains("face 1") && text.contains("vertex 3") && text.contains("3 vertices"),
        "{text}"
    );

    let mut bytes = ply_header(
        "ascii",
        "element vertex 1\nproperty float x\nproperty float y\nproperty float z\n\
         element face 1\nproperty list uchar int vertex_indices\n",
    );
    bytes.extend_from_slice(b"0 0 0\n3 0 0 -1\n");
    let text = ply::read(&bytes, "neg.ply").unwrap_err().to_string();
    assert!(text.contains("-1") && text.contains("line 13"), "{text}");
}

#[test]
fn ply_header_errors() {
    let e = ply::read(b"plx\nformat ascii 1.0\nend_header\n", "n.ply").unwrap_err();
    assert_eq!(location(&e), Some(Location::Line(1)));
    let e = ply::read(
        b"ply\nformat ascii 1.0\nelement vertex 1\nproperty quad x\nend_header\n",
        "t.ply",
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("line 4") && e.contains("quad"), "{e}");
    let e = ply::read(
        b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n",
        "h.ply",
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("end_header"), "{e}");
    let e = ply::read(b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float y\nproperty float z\nend_header\n1 2\n", "x.ply")
        .unwrap_err()
        .to_string();
    assert!(e.contains("no scalar properties x"), "{e}");
}

#[test]
fn ply_write_round_trip() {
    let mut m = common::cube_mm(1.0);
    m.normals = Some(
        m.positions
            .iter()
            .map(|p| (*p - Vec3::splat(0.5)).normalize())
            .collect(),
    );
    let bytes = ply::write_binary(&m);
    let text = String::from_utf8_lossy(&bytes[..200]);
    assert!(text.contains("format binary_little_endian 1.0") && text.contains("property float nx"));
    let back = ply::read(&bytes, "cube.ply").unwrap();
    assert_eq!(back.positions, m.positions);
    assert_eq!(back.triangles, m.triangles);
    for (a, b) in back
        .normals
        .unwrap()
        .iter()
        .zip(m.normals.as_ref().unwrap())
    {
        assert!(close(*a, *b, 1e-6));
    }
    // a point cloud has no face element
    let cloud = Mesh::from_points(vec![Vec3::new(1.0, 2.0, 3.0)]);
    let bytes = ply::write_binary(&cloud);
    assert!(!String::from_utf8_lossy(&bytes).contains("element face"));
    assert_eq!(ply::read(&bytes, "p.ply").unwrap(), cloud);
}

#[test]
fn ply_real_stanford_bunny() {
    if let Some(bytes) = common::shared_data_file("stanford-bunny/bun000.ply") {
        let m = ply::read(&bytes, "bun000.ply").unwrap();
        assert_eq!(m.positions.len(), 40256);
        assert!(m.triangles.is_empty(), "range_grid is not a face list");
        assert!(close(
            m.positions[0],
            Vec3::new(-0.06325, 0.0359793, 0.0420873),
            1e-8
        ));
        assert!(close(
            m.positions[40255],
            Vec3::new(-0.018, 0.18794, -0.0197253),
            1e-8
        ));
        let b = m.aabb().unwrap();
        assert!((b.min.x - -0.09475).abs() < 1e-6 && (b.max.y - 0.18794).abs() < 1e-6);
    }
    if let Some(bytes) = common::shared_data_file("stanford-bunny/bun_zipper.ply") {
        let m = ply::read(&bytes, "bun_zipper.ply").unwrap();
        assert_eq!(m.positions.len(), 35947);
        assert_eq!(m.triangles.len(), 69451);
        assert!(close(
            m.positions[0],
            Vec3::new(-0.0378297, 0.12794, 0.00447467),
            1e-8
        ));
        assert_eq!(m.triangles[69450], [17277, 17346, 17345]);
        let e = extent(&m);
        assert!(
            (e.x - 0.156).abs() < 1e-3 && (e.y - 0.154).abs() < 1e-3 && (e.z - 0.121).abs() < 1e-3,
            "{e:?}"
        );
        m.validate("PLY file", "bun_zipper.ply").unwrap();
        // the same mesh, written binary and read back
        let back = ply::read(&ply::write_binary(&m), "bun_zipper.ply").unwrap();
        assert_eq!(back, m);
    }
}

#[test]
fn ply_real_stanford_scans_and_decimated_mesh() {
    let cases = [
        ("bun045.ply", 40097, 0),
        ("bun090.ply", 30379, 0),
        ("bun180.ply", 40251, 0),
        ("bun270.ply", 31701, 0),
        ("bun315.ply", 35336, 0),
        ("top2.ply", 38298, 0),
        ("top3.ply", 36023, 0),
        ("chin.ply", 37738, 0),
        ("ear_back.ply", 32193, 0),
        ("bun_zipper_res2.ply", 8171, 16301),
    ];
    for (name, points, triangles) in cases {
        let Some(bytes) = common::shared_data_file(&format!("stanford-bunny/{name}")) else {
            return;
        };
        let m = io::read(&bytes, name, Units::M).unwrap();
        assert_eq!(m.positions.len(), points, "{name}");
        assert_eq!(m.triangles.len(), triangles, "{name}");
        // metres to mm: each scan spans 10 to 20 cm
        let e = extent(&m);
        assert!(
            e.max_element() > 100.0 && e.max_element() < 200.0,
            "{name}: {e:?}"
        );
    }
}

#[test]
fn ply_never_panics() {
    let mut ascii = ply_header(
        "ascii",
        "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n\
         element face 1\nproperty list uchar int vertex_indices\n",
    );
    ascii.extend_from_slice(b"0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
    never_panics(&ascii, ply::read);
    never_panics(&ply::write_binary(&common::cube_mm(1.0)), ply::read);
}

// ---------------------------------------------------------------------------------------------
// OBJ

#[test]
fn obj_faces_in_every_form() {
    let text = "# exported\nmtllib part.mtl\no part\ng side\n\
        v 0 0 0\nv 2 0 0\nv 2 3 0\nv 0 3 0 1.0\nv 1 1 5 0.5 0.5 0.5\n\
        vt 0 0\nvt 1 0\nvn 0 0 1\ns off\nusemtl steel\n\
        f 1/1/1 2/2/1 3/2/1 4/1/1\n\
        f -5//1 -4//1 -1//1\n\
        f 2/1 3/1 5/1\n\
        f 3 4 5\r\n";
    let m = obj::read(text.as_bytes(), "part.obj").unwrap();
    assert_eq!(m.positions.len(), 5);
    assert_eq!(m.positions[4], Vec3::new(1.0, 1.0, 5.0));
    assert_eq!(
        m.triangles,
        vec![[0, 1, 2], [0, 2, 3], [0, 1, 4], [1, 2, 4], [2, 3, 4]]
    );
    assert!(m.normals.is_none());
}

#[test]
fn obj_relative_indices_follow_the_vertices_read_so_far() {
    // two quads, each defined right after its own four vertices with -4..-1
    let text = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf -4 -3 -2 -1\n\
                v 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\nf -4 -3 -2 -1\n";
    let m = obj::read(text.as_bytes(), "q.obj").unwrap();
    assert_eq!(
        m.triangles,
        vec![[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]]
    );
}

#[test]
fn obj_errors_give_the_line() {
    let cases: [(&str, usize, &str); 5] = [
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", 4, "vertex 9"),
        ("v 0 0 0\nv 1 zero 0\n", 2, "'zero'"),
        ("v 0 0 0\nv 1 0 0\nf 1 2\n", 3, "2 corners"),
        ("v 0 0 0\n\nf -1 -2 -3\n", 3, "-2"),
        ("v 0 0 0\nf 0 1 1\n", 2, "start at 1"),
    ];
    for (text, line, word) in cases {
        let e = obj::read(text.as_bytes(), "e.obj").unwrap_err();
        assert_eq!(location(&e), Some(Location::Line(line)), "{e}");
        assert!(e.to_string().contains(word), "{e}");
    }
    // vertices only: a point cloud
    let m = obj::read(b"v 1 2 3\nv 4 5 6\n", "p.obj").unwrap();
    assert_eq!(m.positions.len(), 2);
    assert!(m.triangles.is_empty());
}

#[test]
fn obj_never_panics() {
    never_panics(
        b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 1\nf 1/1/1 2//1 3 4\nf -1 -2 -3\n",
        obj::read,
    );
}

// ---------------------------------------------------------------------------------------------
// glTF

fn b64(bytes: &[u8]) -> String {
    use base64::Engine as _;
    base64::engine::general_purpose::STANDARD.encode(bytes)
}

/// A .gltf with an embedded buffer: one triangle (indexed, u16) under a translated parent node
/// with a scaled child, plus a points primitive that must be skipped.
fn gltf_json(mime: &str) -> String {
    let mut buffer = Vec::new();
    for p in [[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] {
        for c in p {
            buffer.extend_from_slice(&c.to_le_bytes());
        }
    }
    for i in [0u16, 1, 2, 0] {
        buffer.extend_from_slice(&i.to_le_bytes()); // 3 indices + padding
    }
    format!(
        r#"{{
  "asset": {{"version": "2.0"}},
  "scene": 1,
  "scenes": [{{"nodes": []}}, {{"nodes": [0]}}],
  "nodes": [
    {{"translation": [10, 20, 30], "children": [1, 2]}},
    {{"mesh": 0, "scale": [2, 2, 2]}},
    {{"mesh": 0, "matrix": [0,1,0,0, -1,0,0,0, 0,0,1,0, 0,0,5,1]}}
  ],
  "meshes": [{{"primitives": [
    {{"attributes": {{"POSITION": 0, "_BATCHID": 0}}, "indices": 1}},
    {{"attributes": {{"POSITION": 0}}, "mode": 0}}
  ]}}],
  "buffers": [{{"byteLength": {len}, "uri": "data:{mime};base64,{data}"}}],
  "bufferViews": [
    {{"buffer": 0, "byteOffset": 0, "byteLength": 36}},
    {{"buffer": 0, "byteOffset": 36, "byteLength": 6}}
  ],
  "accessors": [
    {{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0,0,0], "max": [1,1,0]}},
    {{"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"}}
  ]
}}"#,
        len = buffer.len(),
        data = b64(&buffer)
    )
}

#[test]
fn gltf_node_transforms_are_applied() {
    for mime in ["application/octet-stream", "application/gltf-buffer"] {
        let m = gltf::read(gltf_json(mime).as_bytes(), "scene.gltf").unwrap();
        // node 1: translate (10,20,30) after scale 2; node 2: translate, then z+5 and 90° about z
        assert_eq!(
            m.positions,
            vec![
                Vec3::new(10.0, 20.0, 30.0),
                Vec3::new(12.0, 20.0, 30.0),
                Vec3::new(10.0, 22.0, 30.0),
                Vec3::new(10.0, 20.0, 35.0),
                Vec3::new(10.0, 21.0, 35.0),
                Vec3::new(9.0, 20.0, 35.0),
            ]
        );
        assert_eq!(
            m.triangles,
            vec![[0, 1, 2], [3, 4, 5]],
            "points primitive skipped"
        );
    }
}

#[test]
fn gltf_without_scenes_reads_root_nodes() {
    let text = gltf_json("application/octet-stream")
        .replace(r#""scene": 1,"#, "")
        .replace(r#""scenes": [{"nodes": []}, {"nodes": [0]}],"#, "");
    let m = gltf::read(text.as_bytes(), "noscene.gltf").unwrap();
    assert_eq!(m.triangles.len(), 2);
    assert_eq!(m.positions[1], Vec3::new(12.0, 20.0, 30.0));
}

#[test]
fn gltf_errors() {
    let json = gltf_json("application/octet-stream");
    let start = json.find("data:").unwrap();
    let end = start + json[start..].find('"').unwrap();
    let external = format!("{}part.bin{}", &json[..start], &json[end..]);
    let e = gltf::read(external.as_bytes(), "ext.gltf")
        .unwrap_err()
        .to_string();
    // Issue 12: a buffer beside the file is read when given (readers_issue12.rs); not given,
    // the message names it and says what to do.
    assert!(
        e.contains("both files together")
            && e.contains(".bin")
            && e.contains("'part.bin'")
            && e.ends_with("— ext.gltf"),
        "{e}"
    );

    let e = gltf::read(
        b"{\n  \"asset\": {\"version\": \"2.0\"},\n  oops\n}",
        "bad.gltf",
    )
    .unwrap_err();
    assert_eq!(location(&e), Some(Location::Line(3)), "{e}");

    let bad_index = json.replace(r#""indices": 1"#, r#""indices": 7"#);
    let e = gltf::read(bad_index.as_bytes(), "i.gltf")
        .unwrap_err()
        .to_string();
    assert!(e.contains("accessor 7"), "{e}");

    let long = json.replace(
        r#""count": 3, "type": "SCALAR""#,
        r#""count": 3000000000, "type": "SCALAR""#,
    );
    let e = gltf::read(long.as_bytes(), "l.gltf")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("accessor 1") && e.contains("buffer view 1"),
        "{e}"
    );

    let out_of_range = json.replace("AAABAAIA", "AAABAAMA"); // indices 0 1 3
    assert_ne!(out_of_range, json);
    let e = gltf::read(out_of_range.as_bytes(), "r.gltf")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("index 3") && e.contains("mesh 0 primitive 0"),
        "{e}"
    );
}

#[test]
fn glb_round_trip() {
    let bytes = gltf::write_glb(&common::cube_mm(1.0));
    assert_eq!(&bytes[..4], b"glTF");
    assert_eq!(bytes.len() % 4, 0);
    assert_eq!(
        u32::from_le_bytes(bytes[8..12].try_into().unwrap()) as usize,
        bytes.len()
    );
    // the gltf crate's validation accepts it
    let doc = ::gltf::Gltf::from_slice(&bytes).unwrap();
    let acc = doc.accessors().next().unwrap();
    assert_eq!(acc.count(), 8);
    assert_eq!(acc.min().unwrap(), serde_json::json!([0.0, 0.0, 0.0]));
    assert_eq!(acc.max().unwrap(), serde_json::json!([1.0, 1.0, 1.0]));
    assert_eq!(
        gltf::read(&bytes, "cube.glb").unwrap(),
        common::cube_mm(1.0)
    );
    // empty and point-cloud meshes are written validly too
    let empty = gltf::write_glb(&Mesh::default());
    ::gltf::Gltf::from_slice(&empty).unwrap();
    assert_eq!(gltf::read(&empty, "e.glb").unwrap(), Mesh::default());
    let cloud = gltf::write_glb(&Mesh::from_points(vec![Vec3::ONE; 3]));
    ::gltf::Gltf::from_slice(&cloud).unwrap();
    // truncated GLB: byte offset reported
    let e = gltf::read(&bytes[..bytes.len() - 8], "cut.glb").unwrap_err();
    assert!(matches!(location(&e), Some(Location::Byte(_))), "{e}");
    assert!(e.to_string().contains("truncated"), "{e}");
}

#[test]
fn gltf_never_panics() {
    never_panics(&gltf::write_glb(&common::cube_mm(1.0)), gltf::read);
    never_panics(gltf_json("application/octet-stream").as_bytes(), gltf::read);
}

// ---------------------------------------------------------------------------------------------
// XYZ

#[test]
fn xyz_separators_headers_comments() {
    let text = "// scanner export\nX;Y;Z;Intensity\n# units mm\n\
                1.5;2;3;100\n\n4,5,6\n7\t8\t9\t0.1\t0.2\t0.3\n  10   11  12  \n13, 14 ,15\r\n-1e1\t;\t2E0,, 3\n";
    let m = xyz::read(text.as_bytes(), "scan.csv").unwrap();
    assert_eq!(
        m.positions,
        vec![
            Vec3::new(1.5, 2.0, 3.0),
            Vec3::new(4.0, 5.0, 6.0),
            Vec3::new(7.0, 8.0, 9.0),
            Vec3::new(10.0, 11.0, 12.0),
            Vec3::new(13.0, 14.0, 15.0),
            Vec3::new(-10.0, 2.0, 3.0),
        ]
    );
    assert!(m.triangles.is_empty() && m.normals.is_none());
}

#[test]
fn xyz_bad_lines_give_the_line() {
    let e = xyz::read(b"x y z\n1 2 3\n4 5 6\n7 8\n", "s.xyz").unwrap_err();
    assert_eq!(location(&e), Some(Location::Line(4)), "{e}");
    assert!(e.to_string().contains("s.xyz"));
    let e = xyz::read(b"1 2 3\nx y z\n", "s.xyz").unwrap_err();
    assert_eq!(location(&e), Some(Location::Line(2)), "{e}");
    let e = xyz::read(b"1 2 3\n4 5 abc 7\n", "s.xyz")
        .unwrap_err()
        .to_string();
    assert!(e.contains("'abc'") && e.contains("line 2"), "{e}");
    let e = xyz::read(b"1,5;2,5;3,5\n", "s.csv")
        .unwrap_err()
        .to_string();
    assert!(e.contains("decimal comma") && e.contains("line 1"), "{e}");
    assert!(xyz::read(b"", "e.xyz").unwrap().positions.is_empty());
    assert!(xyz::read(b"\n# nothing\n", "e.xyz")
        .unwrap()
        .positions
        .is_empty());
    // NaN passes the parser; the dispatcher's validation rejects it
    assert!(xyz::read(b"nan 0 0\n", "n.xyz").is_ok());
    assert!(io::read(b"nan 0 0\n", "n.xyz", Units::Mm).is_err());
}

#[test]
fn xyz_never_panics() {
    never_panics(b"x,y,z\n1,2,3\n4;5;6\n7\t8\t9\n", xyz::read);
}

// ---------------------------------------------------------------------------------------------
// all formats

#[test]
fn every_format_gives_the_same_cube() {
    let cube = common::cube_mm(1.0);
    let obj_text: String = cube
        .positions
        .iter()
        .map(|p| format!("v {} {} {}\n", p.x, p.y, p.z))
        .chain(
            cube.triangles
                .iter()
                .map(|t| format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1)),
        )
        .collect();
    let files: Vec<(&str, Vec<u8>)> = vec![
        ("c.stl", stl::write_binary(&cube, "cube")),
        ("c.ply", ply::write_binary(&cube)),
        ("c.glb", gltf::write_glb(&cube)),
        ("c.obj", obj_text.into_bytes()),
    ];
    for (name, bytes) in files {
        let m = io::read_cad(&bytes, name, Units::M).unwrap();
        assert_eq!(m.triangles.len(), 12, "{name}");
        assert_eq!(m.positions.len(), 8, "{name}");
        let e = extent(&m);
        assert!(
            (e - DVec3::splat(1000.0)).abs().max_element() < 1e-9,
            "{name}: {e:?}"
        );
    }
}

/// A GLB from a JSON text and a binary chunk.
fn glb(json: &str, bin: &[u8]) -> Vec<u8> {
    let mut j = json.as_bytes().to_vec();
    while j.len() % 4 != 0 {
        j.push(b' ');
    }
    let mut b = bin.to_vec();
    while b.len() % 4 != 0 {
        b.push(0);
    }
    let total = 12 + 8 + j.len() + 8 + b.len();
    let mut out = b"glTF".to_vec();
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(j.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&j);
    out.extend_from_slice(&(b.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&b);
    out
}

#[test]
fn glb_interleaved_sparse_strip_u8_indices_and_rotation() {
    // 4 vertices interleaved with 12 junk bytes (stride 24); vertex 3 replaced by a sparse value;
    // u8 strip indices 0 1 2 3; the node rotates 90 degrees about z.
    let mut bin = Vec::new();
    for p in [
        [0.0f32, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [9.0, 9.0, 9.0],
    ] {
        for c in p {
            bin.extend_from_slice(&c.to_le_bytes());
        }
        bin.extend_from_slice(&[0xAB; 12]);
    }
    // offset 96: strip indices (4 bytes); 100: sparse index (u16 3, 2 bytes + pad); 104: value
    bin.extend_from_slice(&[0, 1, 2, 3]);
    bin.extend_from_slice(&3u16.to_le_bytes());
    bin.extend_from_slice(&[0, 0]);
    for c in [1.0f32, 1.0, 0.0] {
        bin.extend_from_slice(&c.to_le_bytes());
    }
    let s = std::f32::consts::FRAC_1_SQRT_2;
    let json = format!(
        r#"{{"asset": {{"version": "2.0"}},
  "scenes": [{{"nodes": [0]}}],
  "nodes": [{{"mesh": 0, "rotation": [0, 0, {s}, {s}]}}],
  "meshes": [{{"primitives": [{{"attributes": {{"POSITION": 0}}, "indices": 1, "mode": 5}},
                              {{"attributes": {{"POSITION": 0}}, "mode": 1}}]}}],
  "buffers": [{{"byteLength": {len}}}],
  "bufferViews": [
    {{"buffer": 0, "byteOffset": 0, "byteLength": 96, "byteStride": 24}},
    {{"buffer": 0, "byteOffset": 96, "byteLength": 4}},
    {{"buffer": 0, "byteOffset": 100, "byteLength": 2}},
    {{"buffer": 0, "byteOffset": 104, "byteLength": 12}}
  ],
  "accessors": [
    {{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
      "sparse": {{"count": 1, "indices": {{"bufferView": 2, "componentType": 5123}},
                  "values": {{"bufferView": 3}}}}}},
    {{"bufferView": 1, "componentType": 5121, "count": 4, "type": "SCALAR"}}
  ]}}"#,
        len = bin.len()
    );
    let m = gltf::read(&glb(&json, &bin), "strip.glb").unwrap();
    let expect = [
        Vec3::ZERO,
        Vec3::new(0.0, 1.0, 0.0),
        Vec3::new(-1.0, 0.0, 0.0),
        Vec3::new(-1.0, 1.0, 0.0),
    ];
    assert_eq!(m.positions.len(), 4, "the lines primitive is skipped");
    for (p, e) in m.positions.iter().zip(expect) {
        assert!(close(*p, e, 1e-6), "{p} vs {e}");
    }
    assert_eq!(m.triangles, vec![[0, 1, 2], [2, 1, 3]]);

    // a stride shorter than the element, and a compressed file: errors
    let short = json.replace(r#""byteStride": 24"#, r#""byteStride": 4"#);
    let e = gltf::read(&glb(&short, &bin), "s.glb")
        .unwrap_err()
        .to_string();
    assert!(e.contains("stride"), "{e}");
    let draco = json.replace(
        r#""asset""#,
        r#""extensionsRequired": ["KHR_draco_mesh_compression"], "asset""#,
    );
    let e = gltf::read(&glb(&draco, &bin), "d.glb")
        .unwrap_err()
        .to_string();
    assert!(e.contains("KHR_draco_mesh_compression"), "{e}");
    let v1 = r#"{"asset": {"version": "1.0"}, "buffers": {"b": {"uri": "x.bin"}}}"#;
    let e = gltf::read(v1.as_bytes(), "old.gltf")
        .unwrap_err()
        .to_string();
    assert!(e.contains("glTF 1.0"), "{e}");
}

#[test]
fn stl_binary_with_trailing_bytes_or_facet_in_header() {
    let mut bytes = stl::write_binary(&common::cube_mm(1.0), "solid facet endsolid");
    bytes.extend_from_slice(b"\n\n");
    let m = stl::read(&bytes, "pad.stl").unwrap();
    assert_eq!((m.positions.len(), m.triangles.len()), (8, 12));
    let cut = &bytes[..300];
    let e = stl::read(cut, "cut.stl").unwrap_err().to_string();
    assert!(e.contains("truncated") && e.contains("12 triangles"), "{e}");
}
