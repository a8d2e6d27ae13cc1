//! Point lists: XYZ, CSV, TXT, PTS, ASC.
//!
//! One point per line, `x y z` first, extra columns (normals, colour, intensity) ignored. Fields are
//! separated by any mix of spaces, tabs, commas and semicolons. Skipped: blank lines, comment lines
//! (`#`, `//`, `;`), header lines before the data (first field not a number) and a lone point count
//! before the data (the PTS convention). After the data has started, a line with fewer than three
//! numbers is an error naming its line. Decimal commas (`1,5;2,5;3,5`) are not supported and are
//! reported as such.

use glam::Vec3;

use crate::error::Result;
use crate::mesh::Mesh;

const WHAT: &str = "point list";

/// Reads a point list. An empty file gives an empty mesh.
pub fn read(bytes: &[u8], file: &str) -> Result<Mesh> {
    let err = super::line_error(WHAT, file);
    let mut positions: Vec<Vec3> = Vec::new();
    let mut started = false;

    for (line, raw) in super::numbered_lines(bytes) {
        let text = String::from_utf8_lossy(raw);
        let text = text.trim();
        if text.is_empty()
            || text.starts_with('#')
            || text.starts_with("//")
            || text.starts_with(';')
        {
            continue;
        }
        if decimal_comma(text) {
            return Err(err(
                line,
                format!(
                    "'{}' looks like numbers with decimal commas, which are not supported: export with a decimal point (1.5) and comma, space or tab separators",
                    clip(text)
                ),
            ));
        }
        let mut fields = text
            .split(|c: char| c == ',' || c == ';' || c.is_whitespace())
            .filter(|f| !f.is_empty());
        let mut xyz = [0.0f32; 3];
        let mut numbers = 0;
        let mut bad: Option<&str> = None;
        for value in xyz.iter_mut() {
            match fields.next() {
                Some(f) => match f.parse::<f32>() {
                    Ok(v) => {
                        *value = v;
                        numbers += 1;
                    }
                    Err(_) => {
                        bad = Some(f);
                        break;
                    }
                },
                None => break,
            }
        }
        if numbers == 3 {
            started = true;
            positions.push(Vec3::from_array(xyz));
            continue;
        }
        if !started {
            // A header (first field not a number) or a PTS point count.
            let lone_count = numbers == 1 && bad.is_none() && text.parse::<u64>().is_ok();
            if numbers == 0 || lone_count {
                continue;
            }
        }
        return Err(err(
            line,
            match bad {
                Some(word) => format!(
                    "'{}' is not a number (coordinate {} of the point '{}'): each line needs x y z",
                    clip(word),
                    numbers + 1,
                    clip(text)
                ),
                None => format!(
                    "the line has {numbers} number{} but a point needs x y z: '{}'",
                    if numbers == 1 { "" } else { "s" },
                    clip(text)
                ),
            },
        ));
    }
    Ok(Mesh::from_points(positions))
}

/// Whether the fields, split on blanks and semicolons only, have a comma between digits in each of
/// the first three (`1,5;2,5;3,5` or `1,5 2,5 3,5`).
fn decimal_comma(text: &str) -> bool {
    if !text.contains(',') {
        return false;
    }
    let fields: Vec<&str> = text
        .split(|c: char| c == ';' || c.is_whitespace())
        .filter(|f| !f.is_empty())
        .take(3)
        .collect();
    fields.len() == 3
        && fields.iter().all(|f| {
            let mut parts = f.split(',');
            let (Some(a), Some(b), None) = (parts.next(), parts.next(), parts.next()) else {
                return false;
            };
            let digits = |s: &str| {
                !s.is_empty()
                    && s.trim_start_matches(['-', '+'])
                        .chars()
                        .all(|c| c.is_ascii_digit())
            };
            digits(a)
                && !b.is_empty()
                && b.chars().all(|c| c.is_ascii_digit() || "eE+-".contains(c))
        })
}

fn clip(text: &str) -> String {
    let mut s: String = text.chars().take(60).collect();
    if text.chars().count() > 60 {
        s.push('…');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn separators_headers_and_comments() {
        let text = b"x,y,z,nx,ny,nz\n# c\n1,2,3,0,0,1\n4;5;6\n7\t8 \t 9 255 0 0\n\n// end\n";
        let m = read(text, "p.csv").expect("read");
        assert_eq!(
            m.positions,
            vec![
                Vec3::new(1.0, 2.0, 3.0),
                Vec3::new(4.0, 5.0, 6.0),
                Vec3::new(7.0, 8.0, 9.0)
            ]
        );
    }

    #[test]
    fn bad_lines_are_reported() {
        let e = read(b"1 2 3\n4 5\n", "p.xyz")
            .expect_err("short")
            .to_string();
        assert!(e.contains("line 2") && e.contains("2 numbers"), "{e}");
        let e = read(b"1 2 3\n4 y 6\n", "p.xyz")
            .expect_err("word")
            .to_string();
        assert!(e.contains("line 2") && e.contains("'y'"), "{e}");
        let e = read(b"1,5;2,5;3,5\n", "p.csv")
            .expect_err("comma")
            .to_string();
        assert!(e.contains("decimal comma"), "{e}");
        assert!(read(b"1, 2, 3\n", "p.csv").is_ok());
        assert!(read(b"", "e.xyz").expect("empty").positions.is_empty());
        assert_eq!(
            read(b"2\n1 2 3\n4 5 6\n", "p.pts")
                .expect("pts")
                .positions
                .len(),
            2
        );
    }
}
