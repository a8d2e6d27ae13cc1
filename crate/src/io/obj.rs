//! Wavefront OBJ: `v` and `f` lines.
//!
//! `v x y z [w]` (extra values such as a `w` or vertex colours are ignored), `f` with `v`, `v/vt`,
//! `v//vn` or `v/vt/vn` corners, 1-based or negative (relative) indices, polygons
//! fan-triangulated. Everything else (`vn`, `vt`, `o`, `g`, `s`, `usemtl`, `mtllib`, `l`, `#`
//! comments, unknown keywords) is ignored; vertex normals are not read.

use glam::Vec3;

use crate::error::Result;
use crate::mesh::Mesh;

const WHAT: &str = "OBJ file";

/// Reads an OBJ file.
pub fn read(bytes: &[u8], file: &str) -> Result<Mesh> {
    let err = super::line_error(WHAT, file);
    let mut positions: Vec<Vec3> = Vec::new();
    let mut triangles: Vec<[u32; 3]> = Vec::new();
    let mut polygon: Vec<u32> = Vec::new();
    // Faces that refer to vertices not defined yet (allowed by most readers): checked at the end.
    let mut forward: Vec<(usize, u64)> = Vec::new();

    for (line, raw) in super::numbered_lines(bytes) {
        let mut words = raw
            .split(|b| b.is_ascii_whitespace())
            .filter(|w| !w.is_empty());
        let Some(keyword) = words.next() else {
            continue;
        };
        match keyword {
            b"v" => {
                let mut xyz = [0.0f32; 3];
                for (axis, value) in xyz.iter_mut().enumerate() {
                    let word = words.next().ok_or_else(|| {
                        err(
                            line,
                            format!("the vertex has {axis} coordinates, 3 are needed"),
                        )
                    })?;
                    *value = parse::<f32>(word).ok_or_else(|| {
                        err(
                            line,
                            format!(
                                "'{}' is not a number (vertex coordinate {})",
                                show(word),
                                axis + 1
                            ),
                        )
                    })?;
                }
                positions.push(Vec3::from_array(xyz));
            }
            b"f" | b"fo" => {
                polygon.clear();
                let defined = positions.len() as u64;
                for word in words {
                    let first = word.split(|&b| b == b'/').next().unwrap_or(word);
                    let n = parse::<i64>(first).ok_or_else(|| {
                        err(
                            line,
                            format!("'{}' is not a vertex index (face corner)", show(word)),
                        )
                    })?;
                    let absolute: i64 = match n {
                        0 => {
                            return Err(err(
                                line,
                                "vertex index 0 in a face: OBJ indices start at 1".into(),
                            ))
                        }
                        n if n > 0 => n - 1,
                        n => {
                            let a = defined as i64 + n;
                            if a < 0 {
                                return Err(err(
                                    line,
                                    format!(
                                        "relative vertex index {n} points before the first vertex (only {defined} are defined)"
                                    ),
                                ));
                            }
                            a
                        }
                    };
                    let Ok(v) = u32::try_from(absolute) else {
                        return Err(err(line, format!("vertex index {n} is out of range")));
                    };
                    if v as u64 >= defined {
                        forward.push((line, v as u64));
                    }
                    polygon.push(v);
                }
                if polygon.len() < 3 {
                    return Err(err(
                        line,
                        format!(
                            "the face has {} corners, at least 3 are needed",
                            polygon.len()
                        ),
                    ));
                }
                if let Some((&first, rest)) = polygon.split_first() {
                    for pair in rest.windows(2) {
                        triangles.push([first, pair[0], pair[1]]);
                    }
                }
            }
            _ => {}
        }
    }
    let count = positions.len() as u64;
    if let Some(&(line, v)) = forward.iter().find(|&&(_, v)| v >= count) {
        return Err(err(
            line,
            format!(
                "the face refers to vertex {} but the file has {count} vertices",
                v + 1
            ),
        ));
    }
    Ok(Mesh {
        positions,
        triangles,
        normals: None,
    })
}

fn parse<T: std::str::FromStr>(word: &[u8]) -> Option<T> {
    std::str::from_utf8(word).ok()?.parse().ok()
}

fn show(word: &[u8]) -> String {
    String::from_utf8_lossy(word).chars().take(40).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn negative_indices_and_quads() {
        let text =
            b"# c\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0 1.0\nvn 0 0 1\nf -4//1 -3//1 -2//1 -1//1\n";
        let m = read(text, "q.obj").expect("read");
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
    }

    #[test]
    fn errors_name_the_line() {
        let e = read(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", "e.obj")
            .expect_err("out of range")
            .to_string();
        assert!(e.contains("line 4") && e.contains("vertex 4"), "{e}");
        let e = read(b"v 0 0\n", "e.obj").expect_err("short").to_string();
        assert!(e.contains("line 1"), "{e}");
        assert!(read(b"f 0 1 2\n", "e.obj").is_err());
        assert!(read(b"f -9223372036854775808 1 2\n", "e.obj").is_err());
    }
}
