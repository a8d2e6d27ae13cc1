//! PCD (the Point Cloud Library's point cloud file), versions 0.5 to 0.7, `DATA ascii`,
//! `binary` and `binary_compressed`.
//!
//! Read: the fields `x y z` and, when all three are there, `normal_x normal_y normal_z`, in any
//! order among any other fields; every other field (`rgb`, `curvature`, `intensity`, PCL's `_`
//! padding, fields with a COUNT above 1) is skipped by its SIZE and COUNT. Coordinates and normals
//! must be floats (`TYPE F`, `SIZE 4` or `8`): integer coordinates have no scale in PCD and are
//! refused, naming the field. Binary data is little-endian (what PCL writes on every platform it
//! runs on). `binary_compressed` data is LZF-compressed and stored field by field (all the `x`,
//! then all the `y`, ...), decompressed by the small decoder here.
//!
//! Points with a NaN coordinate are PCL's marker of "no measurement" (an organized cloud keeps
//! its grid that way): they are skipped, with a [`Warning`] giving how many. A file whose points
//! are all NaN is refused. An infinite coordinate is an error.
//!
//! Units: PCD has none; the caller's scan unit applies (PCL data is usually metres).
//!
//! Written by hand rather than with a PCD crate: the readers found either allocate from the
//! header's counts (the compressed size, the point count) before checking them against the
//! file, or build one record of boxed values per point; here counts are checked against the
//! bytes there are before anything is allocated from them, so memory stays bounded by the file's
//! size (at most 88 times it for `binary_compressed`, LZF's largest expansion).

use glam::Vec3;

use crate::error::{Error, Location, Result, Warning};
use crate::mesh::Mesh;

const WHAT: &str = "PCD file";

/// LZF's largest expansion: a 3-byte back reference copies at most 264 bytes.
const LZF_MAX_RATIO: u64 = 88;

/// Reads a PCD file in its own units; the warnings of a lenient reading are dropped (see
/// [`read_with`]).
pub fn read(bytes: &[u8], file: &str) -> Result<Mesh> {
    read_with(bytes, file, &mut Vec::new())
}

/// Reads a PCD file in its own units; what was skipped (NaN points, unknown header lines, a
/// point count that disagrees with WIDTH × HEIGHT) is appended to `warnings`.
pub fn read_with(bytes: &[u8], file: &str, warnings: &mut Vec<Warning>) -> Result<Mesh> {
    let header = parse_header(bytes, file, warnings)?;
    let data = bytes.get(header.data_start..).unwrap_or(&[]);
    let mut points = Points::new(&header, data.len());
    match header.encoding {
        Encoding::Ascii => read_ascii(&header, data, file, &mut points)?,
        Encoding::Binary => {
            let size = header.point_bytes();
            let need = header.points.saturating_mul(size as u64);
            if (data.len() as u64) < need {
                return Err(Error::parse(
                    WHAT,
                    file,
                    Some(Location::Byte(header.data_start)),
                    format!(
                        "the header declares {} points of {size} bytes ({need} bytes) but the file has {} bytes of data: it is truncated, or POINTS is wrong",
                        header.points,
                        data.len()
                    ),
                ));
            }
            let column = |f: usize| Column {
                base: header.fields[f].offset,
                stride: size,
                wide: header.fields[f].size == 8,
            };
            read_columns(data, &header, column, &mut points);
        }
        Encoding::BinaryCompressed => {
            let columns = decompress(&header, data, file)?;
            let n = header.points as usize;
            // Field f's values start at n × (the bytes of the fields before it); the fields read
            // have a COUNT of 1.
            let column = |f: usize| Column {
                base: header.fields[f].offset * n,
                stride: header.fields[f].size,
                wide: header.fields[f].size == 8,
            };
            read_columns(&columns, &header, column, &mut points);
        }
    }
    points.finish(file, warnings)
}

// ---------------------------------------------------------------------------------------------
// Header

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Encoding {
    Ascii,
    Binary,
    BinaryCompressed,
}

#[derive(Debug, Clone)]
struct Field {
    name: String,
    /// Bytes of one value.
    size: usize,
    /// `I`, `U` or `F`.
    kind: u8,
    /// Values per point.
    count: usize,
    /// Bytes before this field in a binary record.
    offset: usize,
    /// Values before this field on an ASCII line.
    column: usize,
}

#[derive(Debug)]
struct Header {
    fields: Vec<Field>,
    encoding: Encoding,
    points: u64,
    /// Byte offset of the first data byte.
    data_start: usize,
    /// 1-based line of the first data line.
    data_line: usize,
    /// Indices into `fields` of x, y, z.
    xyz: [usize; 3],
    /// Indices into `fields` of normal_x, normal_y, normal_z, when all three are floats.
    normals: Option<[usize; 3]>,
}

impl Header {
    fn point_bytes(&self) -> usize {
        self.fields.iter().map(|f| f.size * f.count).sum()
    }

    fn values_per_line(&self) -> usize {
        self.fields.iter().map(|f| f.count).sum()
    }
}

fn parse_header(bytes: &[u8], file: &str, warnings: &mut Vec<Warning>) -> Result<Header> {
    let err =
        |line: usize, fault: String| Error::parse(WHAT, file, Some(Location::Line(line)), fault);
    let mut names: Option<(usize, Vec<String>)> = None;
    let mut sizes: Option<(usize, Vec<String>)> = None;
    let mut types: Option<(usize, Vec<String>)> = None;
    let mut counts: Option<(usize, Vec<String>)> = None;
    let (mut width, mut height, mut points): (Option<u64>, Option<u64>, Option<(usize, u64)>) =
        (None, None, None);
    let mut pos = 0usize;
    let mut line = 0usize;
    let mut seen_key = false;
    let encoding = loop {
        if pos >= bytes.len() {
            if !seen_key {
                return Err(not_pcd(file, "it is empty or has only comments"));
            }
            return Err(err(
                line,
                "the header ends without a DATA line (ascii, binary or binary_compressed): the file is truncated".into(),
            ));
        }
        line += 1;
        let end = bytes[pos..]
            .iter()
            .position(|&b| b == b'\n')
            .map_or(bytes.len(), |e| pos + e);
        let raw = &bytes[pos..end];
        pos = (end + 1).min(bytes.len());
        let text = String::from_utf8_lossy(raw);
        let text = text.trim_start_matches('\u{feff}').trim();
        if text.is_empty() || text.starts_with('#') {
            continue;
        }
        let mut words = text.split_whitespace();
        let key = words.next().unwrap_or("").to_ascii_uppercase();
        let rest: Vec<String> = words.map(str::to_string).collect();
        let number = |what: &str| -> Result<u64> {
            match rest.as_slice() {
                [v] => v
                    .parse::<u64>()
                    .map_err(|_| err(line, format!("{what} '{}' is not a whole number", clip(v)))),
                _ => Err(err(
                    line,
                    format!("{what} needs one whole number: '{}'", clip(text)),
                )),
            }
        };
        match key.as_str() {
            "VERSION" | "VIEWPOINT" => {}
            "FIELDS" | "COLUMNS" => names = Some((line, rest)),
            "SIZE" => sizes = Some((line, rest)),
            "TYPE" => types = Some((line, rest)),
            "COUNT" => counts = Some((line, rest)),
            "WIDTH" => width = Some(number("WIDTH")?),
            "HEIGHT" => height = Some(number("HEIGHT")?),
            "POINTS" => points = Some((line, number("POINTS")?)),
            "DATA" => {
                break match rest.first().map(|s| s.to_ascii_lowercase()).as_deref() {
                    Some("ascii") => Encoding::Ascii,
                    Some("binary") => Encoding::Binary,
                    Some("binary_compressed") => Encoding::BinaryCompressed,
                    _ => {
                        return Err(err(
                            line,
                            format!(
                                "DATA '{}' is not ascii, binary or binary_compressed",
                                clip(&rest.join(" "))
                            ),
                        ))
                    }
                };
            }
            _ if !seen_key => {
                return Err(not_pcd(
                    file,
                    &format!(
                        "its first line '{}' is no PCD header line (VERSION, FIELDS, ...)",
                        clip(text)
                    ),
                ))
            }
            _ => warnings.push(Warning::new(
                WHAT,
                file,
                Some(Location::Line(line)),
                format!(
                    "the header line '{}' is not a PCD header statement: it was skipped",
                    clip(text)
                ),
            )),
        }
        seen_key = true;
    };
    let data_line = line + 1;
    let Some((fields_line, names)) = names else {
        return Err(err(line, "the header has no FIELDS line".into()));
    };
    let list = |what: &str, list: Option<(usize, Vec<String>)>| -> Result<(usize, Vec<String>)> {
        let (at, values) = match list {
            Some(l) => l,
            None if what == "COUNT" => (fields_line, vec!["1".to_string(); names.len()]),
            None => return Err(err(line, format!("the header has no {what} line"))),
        };
        if values.len() != names.len() {
            return Err(err(
                at,
                format!(
                    "{what} has {} values but FIELDS names {} fields",
                    values.len(),
                    names.len()
                ),
            ));
        }
        Ok((at, values))
    };
    let (sizes_line, sizes) = list("SIZE", sizes)?;
    let (types_line, types) = list("TYPE", types)?;
    let (counts_line, counts) = list("COUNT", counts)?;
    let mut fields = Vec::with_capacity(names.len());
    let (mut offset, mut column) = (0usize, 0usize);
    for (i, name) in names.iter().enumerate() {
        let size = match sizes[i].as_str() {
            "1" => 1,
            "2" => 2,
            "4" => 4,
            "8" => 8,
            s => {
                return Err(err(
                    sizes_line,
                    format!(
                        "SIZE '{}' of field '{}' is not 1, 2, 4 or 8",
                        clip(s),
                        clip(name)
                    ),
                ))
            }
        };
        let kind = match types[i].as_str() {
            "I" | "i" => b'I',
            "U" | "u" => b'U',
            "F" | "f" => b'F',
            t => {
                return Err(err(
                    types_line,
                    format!(
                        "TYPE '{}' of field '{}' is not I, U or F",
                        clip(t),
                        clip(name)
                    ),
                ))
            }
        };
        let count = match counts[i].parse::<usize>() {
            Ok(c) if (1..=1 << 20).contains(&c) => c,
            _ => {
                return Err(err(
                    counts_line,
                    format!(
                        "COUNT '{}' of field '{}' is not a whole number from 1 to 1048576",
                        clip(&counts[i]),
                        clip(name)
                    ),
                ))
            }
        };
        fields.push(Field {
            name: name.clone(),
            size,
            kind,
            count,
            offset,
            column,
        });
        offset = offset.saturating_add(size * count);
        column = column.saturating_add(count);
    }
    let find = |name: &str| fields.iter().position(|f| f.name == name);
    let float = |i: usize, at: usize| -> Result<()> {
        let f = &fields[i];
        if f.kind != b'F' || !(f.size == 4 || f.size == 8) || f.count != 1 {
            return Err(err(
                at,
                format!(
                    "field '{}' is TYPE {} SIZE {} COUNT {}: coordinates must be floats (TYPE F, SIZE 4 or 8, COUNT 1); export the cloud with float x y z",
                    f.name, f.kind as char, f.size, f.count
                ),
            ));
        }
        Ok(())
    };
    let mut xyz = [0usize; 3];
    for (k, axis) in ["x", "y", "z"].iter().enumerate() {
        let Some(i) = find(axis) else {
            return Err(err(
                fields_line,
                format!(
                    "FIELDS has no '{axis}' ({}): weldpath needs x y z",
                    clip(&names.join(" "))
                ),
            ));
        };
        float(i, types_line)?;
        xyz[k] = i;
    }
    let normals = match (find("normal_x"), find("normal_y"), find("normal_z")) {
        (Some(a), Some(b), Some(c)) if [a, b, c].iter().all(|&i| float(i, types_line).is_ok()) => {
            Some([a, b, c])
        }
        _ => None,
    };
    let grid = width.map(|w| w.saturating_mul(height.unwrap_or(1)));
    let points = match (points, grid) {
        (Some((at, p)), Some(g)) if p != g => {
            warnings.push(Warning::new(
                WHAT,
                file,
                Some(Location::Line(at)),
                format!(
                    "POINTS is {p} but WIDTH × HEIGHT is {g}: the {p} points of POINTS were read"
                ),
            ));
            p
        }
        (Some((_, p)), _) => p,
        (None, Some(g)) => g,
        (None, None) => return Err(err(line, "the header has neither POINTS nor WIDTH".into())),
    };
    Ok(Header {
        fields,
        encoding,
        points,
        data_start: pos,
        data_line,
        xyz,
        normals,
    })
}

fn not_pcd(file: &str, fault: &str) -> Error {
    Error::NotFormat {
        what: WHAT,
        file: file.to_string(),
        fault: fault.to_string(),
    }
}

// ---------------------------------------------------------------------------------------------
// Data

/// The points read so far.
struct Points {
    /// Every point read, NaN ones included (removed by [`Points::finish`]).
    positions: Vec<Vec3>,
    normals: Option<Vec<Vec3>>,
}

impl Points {
    /// Room for the header's points, but no more than `data_bytes` can hold (6 bytes is the
    /// shortest ASCII point, "0 0 0\n").
    fn new(header: &Header, data_bytes: usize) -> Points {
        let room = header.points.min(data_bytes as u64 / 6) as usize;
        Points {
            positions: Vec::with_capacity(room),
            normals: header.normals.map(|_| Vec::with_capacity(room)),
        }
    }

    fn push(&mut self, p: [f64; 3], n: Option<[f64; 3]>) {
        self.positions
            .push(Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32));
        if let (Some(normals), Some(n)) = (&mut self.normals, n) {
            normals.push(Vec3::new(n[0] as f32, n[1] as f32, n[2] as f32));
        }
    }

    fn finish(mut self, file: &str, warnings: &mut Vec<Warning>) -> Result<Mesh> {
        let seen = self.positions.len();
        // NaN is PCL's mark of no measurement; an infinite coordinate is damage.
        if let Some(bad) = self
            .positions
            .iter()
            .position(|p| !p.is_nan() && !p.is_finite())
        {
            return Err(Error::parse(
                WHAT,
                file,
                None,
                format!(
                    "point {} has an infinite coordinate ({:?}): the file is damaged",
                    bad + 1,
                    self.positions[bad].to_array()
                ),
            ));
        }
        let nan = self.positions.iter().filter(|p| p.is_nan()).count();
        if nan > 0 {
            if let Some(normals) = &mut self.normals {
                let mut keep = self.positions.iter().map(|p| !p.is_nan());
                normals.retain(|_| keep.next().unwrap_or(false));
            }
            self.positions.retain(|p| !p.is_nan());
        }
        if seen > 0 && self.positions.is_empty() {
            return Err(Error::Empty {
                file: file.to_string(),
                fault: format!(
                    "all {seen} points of the PCD file have NaN coordinates (PCL's mark of no measurement): there is no point to use"
                ),
            });
        }
        if nan > 0 {
            warnings.push(Warning::new(
                WHAT,
                file,
                None,
                format!(
                    "{nan} of {seen} points have NaN coordinates (PCL's mark of no measurement): they were skipped"
                ),
            ));
        }
        // Normals only when every one is a usable direction (PCL writes NaN where it could not
        // estimate one); otherwise they are recomputed downstream, as for a file without them.
        // Normalised in f64: in f32 the squared length of a tiny (or huge) but valid vector
        // underflows (or overflows) and the "unit" vector comes out far from unit length.
        let normals = self.normals.and_then(|normals| {
            normals
                .iter()
                .map(|n| n.as_dvec3().try_normalize().map(|u| u.as_vec3()))
                .collect::<Option<Vec<Vec3>>>()
        });
        Ok(Mesh {
            positions: self.positions,
            triangles: Vec::new(),
            normals,
            faces: None,
        })
    }
}

/// Where a float field's values are in binary data: point i's at `base + i * stride`, 8 bytes
/// when `wide`, else 4.
#[derive(Debug, Clone, Copy)]
struct Column {
    base: usize,
    stride: usize,
    wide: bool,
}

impl Column {
    /// Point `i`'s value; the caller has checked that the data holds every point.
    #[inline]
    fn get(self, data: &[u8], i: usize) -> f64 {
        let at = self.base + i * self.stride;
        if self.wide {
            f64::from_le_bytes(<[u8; 8]>::try_from(&data[at..at + 8]).unwrap_or([0; 8]))
        } else {
            f32::from_le_bytes(<[u8; 4]>::try_from(&data[at..at + 4]).unwrap_or([0; 4])) as f64
        }
    }
}

/// Reads the header's points from binary `data` (records or field-by-field columns, as
/// `column` says), already checked to hold them all.
fn read_columns(
    data: &[u8],
    header: &Header,
    column: impl Fn(usize) -> Column,
    points: &mut Points,
) {
    let n = header.points as usize;
    let [x, y, z] = header.xyz.map(&column);
    let at = |i: usize| {
        Vec3::new(
            x.get(data, i) as f32,
            y.get(data, i) as f32,
            z.get(data, i) as f32,
        )
    };
    points.positions.extend((0..n).map(at));
    if let (Some(normals), Some(columns)) = (&mut points.normals, header.normals) {
        let [a, b, c] = columns.map(&column);
        normals.extend((0..n).map(|i| {
            Vec3::new(
                a.get(data, i) as f32,
                b.get(data, i) as f32,
                c.get(data, i) as f32,
            )
        }));
    }
}

fn read_ascii(header: &Header, data: &[u8], file: &str, points: &mut Points) -> Result<()> {
    let per_line = header.values_per_line();
    let mut line = header.data_line - 1;
    let mut read = 0u64;
    let mut values: Vec<&str> = Vec::with_capacity(per_line.min(4096));
    for raw in data.split(|&b| b == b'\n') {
        line += 1;
        if read == header.points {
            break;
        }
        let Ok(text) = std::str::from_utf8(raw) else {
            return Err(Error::parse(
                WHAT,
                file,
                Some(Location::Line(line)),
                "the line is not text: is the file binary with a DATA ascii header?",
            ));
        };
        let text = text.trim();
        if text.is_empty() {
            continue;
        }
        values.clear();
        values.extend(text.split_ascii_whitespace().take(per_line + 1));
        if values.len() < per_line {
            // The file's last bytes, with no line end after them: cut off mid-point.
            let end = raw.as_ptr() as usize - data.as_ptr() as usize + raw.len();
            let cut = if end == data.len() {
                "the file is truncated: "
            } else {
                ""
            };
            return Err(Error::parse(
                WHAT,
                file,
                Some(Location::Line(line)),
                format!(
                    "{cut}the line has {} values but the header's fields need {per_line}: '{}'",
                    values.len(),
                    clip(text)
                ),
            ));
        }
        let value = |field: usize| -> Result<f64> {
            let word = values[header.fields[field].column];
            word.parse::<f64>().map_err(|_| {
                Error::parse(
                    WHAT,
                    file,
                    Some(Location::Line(line)),
                    format!(
                        "'{}' (field '{}') is not a number",
                        clip(word),
                        header.fields[field].name
                    ),
                )
            })
        };
        let p = [
            value(header.xyz[0])?,
            value(header.xyz[1])?,
            value(header.xyz[2])?,
        ];
        let n = match header.normals {
            Some([a, b, c]) => Some([value(a)?, value(b)?, value(c)?]),
            None => None,
        };
        points.push(p, n);
        read += 1;
    }
    if read < header.points {
        return Err(Error::parse(
            WHAT,
            file,
            Some(Location::Line(line)),
            format!(
                "the header declares {} points but the data has {read} lines of points: the file is truncated, or POINTS is wrong",
                header.points
            ),
        ));
    }
    Ok(())
}

/// The field-by-field bytes of a `binary_compressed` body: a little-endian u32 compressed size,
/// a u32 uncompressed size, then that many LZF-compressed bytes.
fn decompress(header: &Header, data: &[u8], file: &str) -> Result<Vec<u8>> {
    let at = |offset: usize| Some(Location::Byte(header.data_start + offset));
    let err = |offset: usize, fault: String| Error::parse(WHAT, file, at(offset), fault);
    let word = |i: usize| {
        data.get(i..i + 4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as u64)
    };
    let (Some(packed), Some(unpacked)) = (word(0), word(4)) else {
        return Err(err(
            0,
            "the compressed data is truncated: its two 4-byte sizes are missing".into(),
        ));
    };
    let need = header.points.saturating_mul(header.point_bytes() as u64);
    if unpacked != need {
        return Err(err(
            4,
            format!(
                "the compressed data unpacks to {unpacked} bytes, but {} points of {} bytes need {need}: POINTS or the data is wrong",
                header.points,
                header.point_bytes()
            ),
        ));
    }
    let body = &data[8..];
    if packed > body.len() as u64 {
        return Err(err(
            0,
            format!(
                "the compressed data is {packed} bytes but the file has {} after the sizes: it is truncated",
                body.len()
            ),
        ));
    }
    if unpacked > packed.saturating_mul(LZF_MAX_RATIO) {
        return Err(err(
            4,
            format!(
                "{packed} compressed bytes cannot unpack to {unpacked} (LZF expands at most {LZF_MAX_RATIO} times): the sizes are wrong"
            ),
        ));
    }
    let Ok(unpacked) = usize::try_from(unpacked) else {
        return Err(err(
            4,
            format!("{unpacked} bytes do not fit in memory here"),
        ));
    };
    lzf_decompress(&body[..packed as usize], unpacked).map_err(|(offset, fault)| {
        err(
            8 + offset,
            format!("the compressed data is damaged: {fault}"),
        )
    })
}

/// Decompresses LZF (liblzf's format, as PCL writes it) into exactly `size` bytes; on error, the
/// offset in `input` and what is wrong.
pub(crate) fn lzf_decompress(input: &[u8], size: usize) -> Result<Vec<u8>, (usize, String)> {
    let mut out: Vec<u8> = Vec::with_capacity(size);
    let mut i = 0usize;
    while i < input.len() {
        let start = i;
        let ctrl = input[i] as usize;
        i += 1;
        if ctrl < 32 {
            let len = ctrl + 1;
            let Some(literal) = input.get(i..i + len) else {
                return Err((
                    start,
                    format!("a run of {len} literal bytes passes the end"),
                ));
            };
            if out.len() + len > size {
                return Err((
                    start,
                    format!("it unpacks to more than the {size} bytes declared"),
                ));
            }
            out.extend_from_slice(literal);
            i += len;
        } else {
            let mut len = ctrl >> 5;
            if len == 7 {
                let Some(&more) = input.get(i) else {
                    return Err((start, "a back reference is cut off".into()));
                };
                len += more as usize;
                i += 1;
            }
            len += 2;
            let Some(&low) = input.get(i) else {
                return Err((start, "a back reference is cut off".into()));
            };
            i += 1;
            let distance = ((ctrl & 0x1f) << 8) + low as usize + 1;
            if distance > out.len() {
                return Err((
                    start,
                    format!(
                        "a back reference reaches {distance} bytes back, before the start of the data"
                    ),
                ));
            }
            if out.len() + len > size {
                return Err((
                    start,
                    format!("it unpacks to more than the {size} bytes declared"),
                ));
            }
            let from = out.len() - distance;
            if distance >= len {
                out.extend_from_within(from..from + len);
            } else {
                for k in 0..len {
                    let b = out[from + k];
                    out.push(b);
                }
            }
        }
    }
    if out.len() != size {
        return Err((
            input.len(),
            format!("it unpacks to {} bytes, not the {size} declared", out.len()),
        ));
    }
    Ok(out)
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
    fn lzf_literals_and_overlapping_references() {
        // "abc" literal, then a reference of length 6 at distance 3: "abcabcabc".
        let input = [2u8, b'a', b'b', b'c', (4 << 5) as u8, 2];
        assert_eq!(lzf_decompress(&input, 9).expect("lzf"), b"abcabcabc");
        assert!(lzf_decompress(&input, 8).is_err());
        assert!(lzf_decompress(&[(1 << 5) as u8, 0], 3).is_err());
        assert!(lzf_decompress(&[5, b'a'], 6).is_err());
    }

    #[test]
    fn any_field_order_and_skipped_fields() {
        let text = b"VERSION 0.7\nFIELDS rgb z _ x y\nSIZE 4 8 1 4 4\nTYPE U F U F F\nCOUNT 1 1 3 1 1\nWIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA ascii\n7 3 0 0 0 1 2\n7 6 0 0 0 4 5\n";
        let m = read(text, "p.pcd").expect("read");
        assert_eq!(
            m.positions,
            vec![Vec3::new(1.0, 2.0, 3.0), Vec3::new(4.0, 5.0, 6.0)]
        );
        let e = read(&text[..text.len() - 8], "p.pcd")
            .expect_err("short")
            .to_string();
        assert!(e.contains("values") && e.contains("p.pcd"), "{e}");
    }

    /// Issue 16 (found by `make fuzz-smoke`): a normal of tiny components is still a direction,
    /// and comes out of unit length (in f32 its squared length underflowed); a zero normal
    /// drops the file's normals (recomputed downstream).
    #[test]
    fn tiny_normals_come_out_unit_length() {
        let text = b"FIELDS x y z normal_x normal_y normal_z\nSIZE 4 4 4 4 4 4\nTYPE F F F F F F\nWIDTH 2\nPOINTS 2\nDATA ascii\n0 0 0 1e-22 2e-22 -2e-22\n1 0 0 3e30 0 4e30\n";
        let m = read(text, "n.pcd").expect("read");
        let normals = m.normals.expect("normals kept");
        for n in &normals {
            assert!((n.length() - 1.0).abs() < 1e-6, "{n:?}");
        }
        assert!((normals[0] - Vec3::new(1.0, 2.0, -2.0) / 3.0).length() < 1e-6);
        assert!((normals[1] - Vec3::new(0.6, 0.0, 0.8)).length() < 1e-6);
        let zero = b"FIELDS x y z normal_x normal_y normal_z\nSIZE 4 4 4 4 4 4\nTYPE F F F F F F\nWIDTH 1\nPOINTS 1\nDATA ascii\n0 0 0 0 0 0\n";
        assert!(read(zero, "z.pcd").expect("read").normals.is_none());
    }

    #[test]
    fn integer_coordinates_are_refused() {
        let text = b"FIELDS x y z\nSIZE 2 2 2\nTYPE I I I\nWIDTH 1\nPOINTS 1\nDATA ascii\n1 2 3\n";
        let e = read(text, "i.pcd").expect_err("int").to_string();
        assert!(e.contains("field 'x'") && e.contains("floats"), "{e}");
    }
}
