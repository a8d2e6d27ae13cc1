//! Issue 12 (part 4): mesh files from the wild that other readers accept — the trimesh quirk
//! files under `../shared/data/trimesh-quirks` (counts from its README), each bug class of the
//! readers' audit, and a `.gltf` with its buffer in a file beside it (core, refusals, CLI).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::HashMap;

use weldpath::error::{Error, Warning};
use weldpath::io::{self, gltf, ply, Units};
use weldpath::Mesh;

mod common;

/// Reads `relative` under `shared/data` with [`io::read_with`]: the mesh and the warnings.
fn read_shared(relative: &str) -> Option<(Mesh, Vec<Warning>)> {
    let bytes = common::shared_data_file(relative)?;
    let name = relative.rsplit('/').next().unwrap();
    let mut warnings = Vec::new();
    let mesh = io::read_with(&bytes, name, Units::Mm, None, &mut warnings)
        .unwrap_or_else(|e| panic!("{relative}: {e}"));
    Some((mesh, warnings))
}

fn joined(warnings: &[Warning]) -> String {
    warnings
        .iter()
        .map(|w| w.to_string())
        .collect::<Vec<_>>()
        .join("\n")
}

/// Issue 12: a GLB whose JSON chunk is not padded to 4 bytes was "truncated: a chunk of
/// 1229062144 bytes"; it reads (8 vertices, 12 faces, as trimesh), with a warning.
#[test]
fn issue12_unpadded_glb_json_chunk_cube() {
    let Some((mesh, warnings)) = read_shared("trimesh-quirks/cube.glb") else {
        return;
    };
    assert_eq!(mesh.positions.len(), 8);
    assert_eq!(mesh.triangles.len(), 12);
    let text = joined(&warnings);
    assert_eq!(warnings.len(), 1, "{text}");
    assert!(
        text.contains("962 bytes") && text.contains("not padded") && text.contains("cube.glb"),
        "{text}"
    );
    // A unit cube: the BIN chunk was found where it is, not 2 bytes off.
    let b = mesh.aabb().unwrap();
    let size = b.max - b.min;
    assert!(
        (size - glam::DVec3::splat(size.x)).abs().max_element() < 1e-6,
        "{size}"
    );
}

/// Issue 12: the second unpadded GLB (1,698 vertices, 3,408 faces, as trimesh).
#[test]
fn issue12_unpadded_glb_json_chunk_pins() {
    let Some((mesh, warnings)) = read_shared("trimesh-quirks/pins.glb") else {
        return;
    };
    assert_eq!(mesh.positions.len(), 1698);
    assert_eq!(mesh.triangles.len(), 3408);
    assert_eq!(warnings.len(), 1, "{}", joined(&warnings));
}

/// Issue 12: MeshLab's ASCII PLY with a second face list (`texcoord`) and more face values than
/// its header declares ("'0.629012' is not a whole number"): 1,000 faces, each the first three
/// indices of its line, 502 vertices as the header says. (trimesh's 664 vertices are these 502
/// split where the texture coordinates differ: 664 distinct vertex/texcoord pairs.)
#[test]
fn issue12_meshlab_ascii_ply_second_list_and_extra_values() {
    let Some(bytes) = common::shared_data_file("trimesh-quirks/fuze_ascii.ply") else {
        return;
    };
    let mut warnings = Vec::new();
    let mesh = ply::read_with(&bytes, "fuze_ascii.ply", &mut warnings).unwrap();
    assert_eq!(mesh.positions.len(), 502);
    assert_eq!(mesh.triangles.len(), 1000);
    // The faces, read independently: the three indices after the count on each face line.
    let text = String::from_utf8(bytes).unwrap();
    let body: Vec<&str> = text.split("end_header\n").nth(1).unwrap().lines().collect();
    let want: Vec<[u32; 3]> = body[502..1502]
        .iter()
        .map(|l| {
            let w: Vec<u32> = l
                .split_whitespace()
                .skip(1)
                .take(3)
                .map(|x| x.parse().unwrap())
                .collect();
            [w[0], w[1], w[2]]
        })
        .collect();
    assert_eq!(mesh.triangles, want);
    let first: Vec<f32> = body[0]
        .split_whitespace()
        .take(3)
        .map(|x| x.parse().unwrap())
        .collect();
    assert_eq!(mesh.positions[0].to_array().to_vec(), first);
    // The texture coordinates were skipped in place: 664 distinct (vertex, u, v) corners.
    let mut corners = std::collections::HashSet::new();
    for l in &body[502..1502] {
        let w: Vec<&str> = l.split_whitespace().collect();
        for k in 0..3 {
            corners.insert((w[1 + k], w[5 + 2 * k], w[6 + 2 * k]));
        }
    }
    assert_eq!(corners.len(), 664);
    let shown = joined(&warnings);
    assert_eq!(warnings.len(), 1, "{shown}");
    assert!(
        shown.contains("1000 line(s) of element 'face'")
            && shown.contains("6 more value(s)")
            && shown.contains("line 523"),
        "{shown}"
    );
}

/// Issue 12: OBJ faces continued on the next line with a trailing backslash: 92 vertices, 66
/// triangles (trimesh's faces), with no warning (continuation is part of the format).
#[test]
fn issue12_obj_backslash_continuation() {
    let Some((mesh, warnings)) = read_shared("trimesh-quirks/wallhole.obj") else {
        return;
    };
    assert_eq!(mesh.positions.len(), 92);
    assert_eq!(mesh.triangles.len(), 66);
    assert!(warnings.is_empty(), "{}", joined(&warnings));
}

/// A `.gltf` and its buffer from a GLB: the JSON chunk with `buffers[0].uri` set to `uri`, and
/// the BIN chunk's bytes (what an exporter writing "glTF separate" writes).
fn split_glb(glb: &[u8], uri: &str) -> (String, Vec<u8>) {
    let u32_at = |at: usize| u32::from_le_bytes(glb[at..at + 4].try_into().unwrap()) as usize;
    let json_len = u32_at(12);
    let json = &glb[20..20 + json_len];
    let bin_at = 20 + json_len;
    assert_eq!(&glb[bin_at + 4..bin_at + 8], b"BIN\0");
    let bin = glb[bin_at + 8..bin_at + 8 + u32_at(bin_at)].to_vec();
    let mut doc: serde_json::Value = serde_json::from_slice(json).unwrap();
    doc["buffers"][0]["uri"] = serde_json::json!(uri);
    // A texture beside it that is never read (its file is not given).
    doc["images"] = serde_json::json!([{ "uri": "textures/steel.png" }]);
    (doc.to_string(), bin)
}

/// Issue 12: a `.gltf` with its `.bin` beside it reads through the resolver exactly as the GLB
/// it came from; without the `.bin` the typed error names the file and says what to do.
#[test]
fn issue12_gltf_with_external_buffer_reads_through_the_resolver() {
    let part = common::cube_mm(25.0);
    let glb = gltf::write_glb(&part);
    let (json, bin) = split_glb(&glb, "part%20data.bin");
    let files: HashMap<String, Vec<u8>> = HashMap::from([("part data.bin".to_string(), bin)]);
    let resolve = |path: &str| files.get(path).cloned();
    let mut warnings = Vec::new();
    let mesh = gltf::read_with(json.as_bytes(), "part.gltf", Some(&resolve), &mut warnings)
        .expect("gltf + bin");
    assert_eq!(mesh, gltf::read(&glb, "part.glb").unwrap());
    assert_eq!(mesh.triangles.len(), part.triangles.len());
    assert!(warnings.is_empty(), "{}", joined(&warnings));
    // Through io::read_with and the CAD loader, in metres.
    let cad = weldpath::plan::Cad::from_owned_bytes_with(
        json.clone().into_bytes(),
        "part.gltf",
        Units::M,
        None,
        Some(&resolve),
    )
    .expect("CAD");
    let size = cad.aabb.max - cad.aabb.min;
    assert!((size.x - 25_000.0).abs() < 1e-6, "{size}");
    // Its digest covers the buffer file.
    let want = weldpath::plan::combined_sha256(&[
        weldpath::plan::sha256_hex(json.as_bytes()),
        weldpath::plan::sha256_hex(&files["part data.bin"]),
    ]);
    assert_eq!(cad.sha256, want);

    // No resolver, or a resolver without the file: the file is named, the fix said.
    for e in [
        gltf::read(json.as_bytes(), "part.gltf").unwrap_err(),
        gltf::read_with(
            json.as_bytes(),
            "part.gltf",
            Some(&|_| None),
            &mut Vec::new(),
        )
        .unwrap_err(),
    ] {
        assert!(
            matches!(&e, Error::MissingBuffer { index: 0, uri, file } if uri == "part data.bin" && file == "part.gltf"),
            "{e:?}"
        );
        let text = e.to_string();
        assert!(
            text.contains("'part data.bin'") && text.contains("both files together"),
            "{text}"
        );
    }
}

/// Issue 12: a buffer URI that is a web address, an absolute path or leaves the folder is
/// refused with a typed error before the resolver is asked; a data URI still reads.
#[test]
fn issue12_gltf_external_buffer_refusals() {
    let glb = gltf::write_glb(&common::cube_mm(10.0));
    let asked = std::cell::Cell::new(0);
    let resolve = |_: &str| {
        asked.set(asked.get() + 1);
        Some(vec![0u8; 1 << 12])
    };
    for (uri, why) in [
        ("../x.bin", "'..'"),
        ("/abs.bin", "an absolute path"),
        ("http://example.com/x.bin", "a web address"),
    ] {
        let (json, _) = split_glb(&glb, uri);
        let e = gltf::read_with(
            json.as_bytes(),
            "part.gltf",
            Some(&resolve),
            &mut Vec::new(),
        )
        .unwrap_err();
        assert!(
            matches!(&e, Error::ForbiddenBuffer { index: 0, uri: u, .. } if u == uri),
            "{e:?}"
        );
        let text = e.to_string();
        assert!(
            text.contains(why) && text.ends_with("— part.gltf"),
            "{text}"
        );
    }
    assert_eq!(asked.get(), 0, "the resolver was asked for a refused path");
    // Embedded as a data URI: read without any resolver.
    use base64::Engine as _;
    let (json, bin) = split_glb(&glb, "");
    let data = format!(
        "data:application/octet-stream;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(&bin)
    );
    let json = json.replace("\"uri\":\"\"", &format!("\"uri\":\"{data}\""));
    assert_eq!(
        gltf::read(json.as_bytes(), "d.gltf").unwrap(),
        gltf::read(&glb, "d.glb").unwrap()
    );
}

/// Issue 12: the CLI reads a `.gltf` CAD's buffer from the `.gltf`'s own folder (the sample
/// job planned from `model/tjoint.gltf` + `model/tjoint.bin` gives the GLB's weld path), and
/// refuses a buffer outside it (`../`) even when the file is there.
#[test]
fn issue12_cli_reads_the_gltf_buffer_from_its_folder() {
    let sample = common::sample_dir(3);
    let dir = sample.path();
    let glb = std::fs::read(dir.join("tjoint.glb")).unwrap();
    std::fs::create_dir(dir.join("model")).unwrap();
    let (json, bin) = split_glb(&glb, "tjoint.bin");
    std::fs::write(dir.join("model/tjoint.gltf"), &json).unwrap();
    std::fs::write(dir.join("model/tjoint.bin"), &bin).unwrap();
    std::fs::write(dir.join("tjoint.bin"), &bin).unwrap();
    let (outside, _) = split_glb(&glb, "../tjoint.bin");
    std::fs::write(dir.join("model/outside.gltf"), outside).unwrap();

    let plan = |cad: &str, out: &str| {
        common::run_weldpath(
            &[
                "plan", "--cad", cad, "--scan", "scan.ply", "--job", "job.json", "--out", out,
            ],
            dir,
        )
    };
    let (code, _, err) = plan("tjoint.glb", "glb.xml");
    assert_eq!(code, 0, "{err}");
    let (code, _, err) = plan("model/tjoint.gltf", "gltf.xml");
    assert_eq!(code, 0, "{err}");
    let path = |f: &str| {
        let xml = std::fs::read_to_string(dir.join(f)).unwrap();
        xml.split("<path").nth(1).unwrap().to_string()
    };
    assert_eq!(path("gltf.xml"), path("glb.xml"));
    assert!(path("gltf.xml").matches("<point").count() >= 5);
    // The recorded digest covers the .bin: sha256sum tjoint.gltf tjoint.bin | cut | sha256sum.
    let xml = std::fs::read_to_string(dir.join("gltf.xml")).unwrap();
    let recorded = xml
        .split("cadSha256=\"")
        .nth(1)
        .unwrap()
        .split('"')
        .next()
        .unwrap();
    let want = weldpath::plan::combined_sha256(&[
        weldpath::plan::sha256_hex(json.as_bytes()),
        weldpath::plan::sha256_hex(&bin),
    ]);
    assert_eq!(recorded, want);
    assert_ne!(recorded, weldpath::plan::sha256_hex(json.as_bytes()));
    // A lenient reading is told on standard error, and the plan goes on: an unpadded GLB.
    let json_len = u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
    let mut text = String::from_utf8(glb[20..20 + json_len].to_vec()).unwrap();
    text.truncate(text.trim_end().len());
    if text.len() % 4 == 0 {
        text.push(' ');
    }
    let mut unpadded = b"glTF".to_vec();
    unpadded.extend(2u32.to_le_bytes());
    unpadded.extend(((glb.len() - json_len + text.len()) as u32).to_le_bytes());
    unpadded.extend((text.len() as u32).to_le_bytes());
    unpadded.extend(b"JSON");
    unpadded.extend(text.as_bytes());
    unpadded.extend(&glb[20 + json_len..]);
    std::fs::write(dir.join("unpadded.glb"), unpadded).unwrap();
    let (code, _, err) = plan("unpadded.glb", "unpadded.xml");
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("weldpath: warning: glTF file at byte 12")
            && err.contains("not padded")
            && err.contains("— unpadded.glb"),
        "{err}"
    );
    assert_eq!(path("unpadded.xml"), path("glb.xml"));

    let (code, _, err) = plan("model/outside.gltf", "outside.xml");
    assert_ne!(code, 0);
    assert!(
        err.contains("'../tjoint.bin'") && err.contains("outside"),
        "{err}"
    );
    // A symbolic link out of the folder is not followed.
    #[cfg(unix)]
    {
        let (linked, _) = split_glb(&glb, "link.bin");
        std::fs::write(dir.join("model/linked.gltf"), linked).unwrap();
        std::os::unix::fs::symlink(dir.join("tjoint.bin"), dir.join("model/link.bin")).unwrap();
        let (code, _, err) = plan("model/linked.gltf", "linked.xml");
        assert_ne!(code, 0);
        assert!(err.contains("'link.bin'"), "{err}");
    }
    // A missing buffer names the file.
    std::fs::remove_file(dir.join("model/tjoint.bin")).unwrap();
    let (code, _, err) = plan("model/tjoint.gltf", "missing.xml");
    assert_ne!(code, 0);
    assert!(
        err.contains("'tjoint.bin'") && err.contains("both files together"),
        "{err}"
    );
}

/// Issue 12, the measurement: every mesh file under `shared/data` (STL, PLY, OBJ, GLB, glTF)
/// through `io::read_with` (a `.gltf`'s buffers from its own folder), a line per file (read or
/// refused, the reason, the warnings) and the totals. Every file there is valid, so every one
/// must read. Run: `WELDPATH_SHARED_DATA=/work/shared/data cargo test -p weldpath --test
/// readers_issue12 -- --ignored --nocapture survey`.
#[test]
#[ignore = "a survey of the shared data: run it by name"]
fn survey_every_shared_mesh_file() {
    let root = std::path::PathBuf::from(common::shared_data_dir());
    let mut files = Vec::new();
    let mut stack = vec![root.clone()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else if let Some(ext) = path.extension().and_then(|e| e.to_str()) {
                if ["stl", "ply", "obj", "glb", "gltf"].contains(&ext.to_ascii_lowercase().as_str())
                {
                    files.push(path);
                }
            }
        }
    }
    files.sort();
    let (mut read, mut refused, mut warned) = (0, Vec::new(), 0);
    for path in &files {
        let bytes = std::fs::read(path).unwrap();
        let name = path.strip_prefix(&root).unwrap().display().to_string();
        let folder = path.parent().unwrap().to_path_buf();
        let resolve = move |relative: &str| std::fs::read(folder.join(relative)).ok();
        let mut warnings = Vec::new();
        match io::read_with(&bytes, &name, Units::Mm, Some(&resolve), &mut warnings) {
            Ok(m) => {
                read += 1;
                warned += usize::from(!warnings.is_empty());
                println!(
                    "read     {name}: {} vertices, {} triangles, {} warning(s)",
                    m.positions.len(),
                    m.triangles.len(),
                    warnings.len()
                );
                for w in &warnings {
                    println!("           {w}");
                }
            }
            Err(e) => {
                println!("REFUSED  {name}: {e}");
                refused.push(name);
            }
        }
    }
    println!(
        "{} mesh files: {read} read ({warned} with warnings), {} refused",
        files.len(),
        refused.len()
    );
    assert!(!files.is_empty(), "no mesh files under {}", root.display());
    assert!(refused.is_empty(), "refused: {refused:?}");
}
