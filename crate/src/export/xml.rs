//! The weldpath XML (version 1): registration, verdict and the path in the robot frame.
//!
//! ```text
//! <weldpath version="1" units="mm">
//!   <source cad=".." cadSha256=".." scan=".." scanSha256=".."/>
//!   <registration method=".." iterations=".." converged=".." overlap=".." globalRmse=".."
//!       localRmse=".." globalThreshold=".." localThreshold=".." verdict="go|no-go">
//!     <transform>r00 r01 r02 tx r10 r11 r12 ty r20 r21 r22 tz 0 0 0 1</transform>
//!   </registration>
//!   <path name="path-1" count="N">
//!     <point index="0">
//!       <approach x y z q1 q2 q3 q4/> <weld x y z q1 q2 q3 q4 deviation/>
//!       <retreat x y z q1 q2 q3 q4/> <cad x y z/>
//!     </point>
//!   </path>
//! </weldpath>
//! ```
//! In online mode `registration`, `cad` and `deviation` are left out.
//!
//! Version 2, for a job of seams ([`write_with`]): the same `source` and `registration`, then
//! the seams in welding order, each with its settings and its points. A job of clicks still
//! writes version 1 (a reader of version 1 reads it unchanged).
//!
//! ```text
//!   <seams mode="verify|adapt" count="K">
//!     <seam index="0" name=".." kind="followed|tapped" count="N"
//!         workAngle="45.0000|bisector" travelAngle=".." roll="..">
//!       <point index="0" path="i">          (index 0-based in the seam, path 0-based overall)
//!         <approach x y z q1 q2 q3 q4/>     (torch frame: z the torch axis, x along travel)
//!         <weld x y z q1 q2 q3 q4 deviation/>
//!         <retreat x y z q1 q2 q3 q4/>
//!         <cad x y z/>
//!         <correction x y z length/>        (followed seams: the move onto the real seam)
//!         <face index="0|1" nx ny nz support residual/>
//!       </point>
//!     </seam>
//!   </seams>
//! ```

use quick_xml::events::{BytesDecl, BytesText, Event};
use quick_xml::Writer;

use super::SeamLabels;
use super::{fixed, Sources};
use crate::job::row_major;
use crate::plan::{Outcome, Target};

/// Text safe in an XML 1.0 attribute: characters XML cannot carry even escaped (C0 controls but
/// tab, newline and return; U+FFFE, U+FFFF) and bidirectional overrides (which make a file name
/// display as another) become `_`. The writer escapes the rest.
pub fn xml_text(text: &str) -> String {
    text.chars()
        .map(|c| match c {
            '\t' | '\n' | '\r' => c,
            '\u{0}'..='\u{1f}' | '\u{fffe}' | '\u{ffff}' => '_',
            '\u{202a}'..='\u{202e}' | '\u{2066}'..='\u{2069}' => '_',
            _ => c,
        })
        .collect()
}

fn mm(v: f64) -> String {
    fixed(v, 4)
}

fn unit(v: f64) -> String {
    fixed(v, 6)
}

fn target_attributes(t: &Target) -> Vec<(&'static str, String)> {
    let [q1, q2, q3, q4] = t.quaternion;
    vec![
        ("x", mm(t.position.x)),
        ("y", mm(t.position.y)),
        ("z", mm(t.position.z)),
        ("q1", unit(q1)),
        ("q2", unit(q2)),
        ("q3", unit(q3)),
        ("q4", unit(q4)),
    ]
}

type XmlWriter = Writer<Vec<u8>>;
type XmlResult = std::io::Result<()>;

fn empty(w: &mut XmlWriter, name: &str, attrs: &[(&str, String)]) -> XmlResult {
    w.create_element(name)
        .with_attributes(attrs.iter().map(|(k, v)| (*k, v.as_str())))
        .write_empty()?;
    Ok(())
}

/// The `source` and `registration` elements (both versions).
fn header(w: &mut XmlWriter, outcome: &Outcome, sources: &Sources) -> XmlResult {
    let mut source: Vec<(&str, String)> = Vec::new();
    if let Some((name, sha)) = &sources.cad {
        source.push(("cad", xml_text(name)));
        source.push(("cadSha256", xml_text(sha)));
    }
    source.push(("scan", xml_text(&sources.scan.0)));
    source.push(("scanSha256", xml_text(&sources.scan.1)));
    empty(w, "source", &source)?;
    if let (Some(reg), Some(global)) = (&outcome.registration, &outcome.global) {
        let m = row_major(&glam::DMat4::from(reg.robot_from_cad));
        // Rotation entries with 6 decimals, translations in mm with 4, and the last
        // row exactly "0 0 0 1" as in the schema.
        let transform: Vec<String> = m
            .iter()
            .enumerate()
            .map(|(i, v)| match i {
                12..=14 => "0".to_string(),
                15 => "1".to_string(),
                _ if i % 4 == 3 => mm(*v),
                _ => unit(*v),
            })
            .collect();
        let attrs: Vec<(&str, String)> = vec![
            ("method", reg.method.name().to_string()),
            ("iterations", reg.iterations.to_string()),
            ("converged", reg.converged.to_string()),
            ("overlap", fixed(global.overlap, 4)),
            ("globalRmse", mm(global.rmse_mm)),
            ("localRmse", mm(outcome.local_rmse_mm.unwrap_or(f64::NAN))),
            ("globalThreshold", mm(outcome.thresholds.global_mm)),
            ("localThreshold", mm(outcome.thresholds.local_mm)),
            (
                "verdict",
                if outcome.go { "go" } else { "no-go" }.to_string(),
            ),
        ];
        w.create_element("registration")
            .with_attributes(attrs.iter().map(|(k, v)| (*k, v.as_str())))
            .write_inner_content(|w| {
                w.create_element("transform")
                    .write_text_content(BytesText::new(&transform.join(" ")))?;
                Ok(())
            })?;
    }
    Ok(())
}

fn document(version: &str, body: impl FnOnce(&mut XmlWriter) -> XmlResult) -> String {
    let mut w = Writer::new_with_indent(Vec::new(), b' ', 2);
    // Writing into a Vec cannot fail; the results are ignored on purpose.
    let _ = w.write_event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)));
    let _ = w
        .create_element("weldpath")
        .with_attributes([("version", version), ("units", "mm")])
        .write_inner_content(body);
    let mut text = String::from_utf8(w.into_inner()).unwrap_or_default();
    text.push('\n');
    text
}

/// The XML document (version 1) for an outcome.
pub fn write(outcome: &Outcome, sources: &Sources) -> String {
    document("1", |w| {
        header(w, outcome, sources)?;
        let count = outcome.points.len().to_string();
        w.create_element("path")
            .with_attributes([("name", "path-1"), ("count", count.as_str())])
            .write_inner_content(|w| {
                for (i, p) in outcome.points.iter().enumerate() {
                    let index = i.to_string();
                    w.create_element("point")
                        .with_attribute(("index", index.as_str()))
                        .write_inner_content(|w| {
                            empty(w, "approach", &target_attributes(&p.approach))?;
                            let mut weld = target_attributes(&p.weld);
                            if let Some(d) = p.deviation_mm {
                                weld.push(("deviation", mm(d)));
                            }
                            empty(w, "weld", &weld)?;
                            empty(w, "retreat", &target_attributes(&p.retreat))?;
                            if let Some(c) = p.cad {
                                empty(w, "cad", &[("x", mm(c.x)), ("y", mm(c.y)), ("z", mm(c.z))])?;
                            }
                            Ok(())
                        })?;
                }
                Ok(())
            })?;
        Ok(())
    })
}

/// The XML document for an outcome: version 2 with the job's seams, version 1 ([`write`])
/// without.
pub fn write_with(outcome: &Outcome, sources: &Sources, seams: Option<&SeamLabels>) -> String {
    let Some(labels) = seams else {
        return write(outcome, sources);
    };
    let count = outcome
        .points
        .iter()
        .map(|p| p.seam + 1)
        .max()
        .unwrap_or(0)
        .max(labels.seams.len());
    document("2", |w| {
        header(w, outcome, sources)?;
        let mode = match labels.mode {
            crate::job::SeamMode::Verify => "verify",
            crate::job::SeamMode::Adapt => "adapt",
        };
        let n = count.to_string();
        w.create_element("seams")
            .with_attributes([("mode", mode), ("count", n.as_str())])
            .write_inner_content(|w| {
                for k in 0..count {
                    let label = labels.get(k);
                    let points: Vec<(usize, &crate::plan::PathPoint)> = outcome
                        .points
                        .iter()
                        .enumerate()
                        .filter(|(_, p)| p.seam == k)
                        .collect();
                    let attrs: Vec<(&str, String)> = vec![
                        ("index", k.to_string()),
                        ("name", xml_text(&label.name)),
                        (
                            "kind",
                            if label.followed { "followed" } else { "tapped" }.into(),
                        ),
                        ("count", points.len().to_string()),
                        (
                            "workAngle",
                            label
                                .torch
                                .work_angle_deg
                                .map_or("bisector".into(), |a| fixed(a, 4)),
                        ),
                        ("travelAngle", fixed(label.torch.travel_angle_deg, 4)),
                        ("roll", fixed(label.torch.roll_deg, 4)),
                    ];
                    w.create_element("seam")
                        .with_attributes(attrs.iter().map(|(k, v)| (*k, v.as_str())))
                        .write_inner_content(|w| {
                            for (j, (i, p)) in points.iter().enumerate() {
                                seam_point(w, j, *i, p)?;
                            }
                            Ok(())
                        })?;
                }
                Ok(())
            })?;
        Ok(())
    })
}

/// One `point` of a version-2 seam: targets in the torch frame.
fn seam_point(w: &mut XmlWriter, j: usize, i: usize, p: &crate::plan::PathPoint) -> XmlResult {
    let (index, path) = (j.to_string(), i.to_string());
    let torch = |t: &Target| {
        target_attributes(&Target {
            position: t.position,
            quaternion: p.torch_quaternion,
        })
    };
    w.create_element("point")
        .with_attributes([("index", index.as_str()), ("path", path.as_str())])
        .write_inner_content(|w| {
            empty(w, "approach", &torch(&p.approach))?;
            let mut weld = torch(&p.weld);
            if let Some(d) = p.deviation_mm {
                weld.push(("deviation", mm(d)));
            }
            empty(w, "weld", &weld)?;
            empty(w, "retreat", &torch(&p.retreat))?;
            if let Some(c) = p.cad {
                empty(w, "cad", &[("x", mm(c.x)), ("y", mm(c.y)), ("z", mm(c.z))])?;
            }
            if let Some(fit) = &p.seam_fit {
                let c = fit.correction;
                empty(
                    w,
                    "correction",
                    &[
                        ("x", mm(c.x)),
                        ("y", mm(c.y)),
                        ("z", mm(c.z)),
                        ("length", mm(c.length())),
                    ],
                )?;
                for (k, f) in fit.faces.iter().enumerate() {
                    empty(
                        w,
                        "face",
                        &[
                            ("index", k.to_string()),
                            ("nx", unit(f.normal.x)),
                            ("ny", unit(f.normal.y)),
                            ("nz", unit(f.normal.z)),
                            ("support", f.support.to_string()),
                            ("residual", mm(f.residual_mm)),
                        ],
                    )?;
                }
            }
            Ok(())
        })?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn control_and_bidi_characters_are_replaced() {
        assert_eq!(xml_text("a\u{7}b\u{202e}c.stl"), "a_b_c.stl");
        assert_eq!(xml_text("tab\tok <&>"), "tab\tok <&>");
    }
}
