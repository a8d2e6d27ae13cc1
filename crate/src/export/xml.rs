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

use quick_xml::events::{BytesDecl, BytesText, Event};
use quick_xml::Writer;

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

/// The XML document for an outcome.
pub fn write(outcome: &Outcome, sources: &Sources) -> String {
    let mut w = Writer::new_with_indent(Vec::new(), b' ', 2);
    // Writing into a Vec cannot fail; the results are ignored on purpose.
    let _ = w.write_event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)));
    let _ = w
        .create_element("weldpath")
        .with_attributes([("version", "1"), ("units", "mm")])
        .write_inner_content(|w| {
            let mut source: Vec<(&str, String)> = Vec::new();
            if let Some((name, sha)) = &sources.cad {
                source.push(("cad", xml_text(name)));
                source.push(("cadSha256", xml_text(sha)));
            }
            source.push(("scan", xml_text(&sources.scan.0)));
            source.push(("scanSha256", xml_text(&sources.scan.1)));
            w.create_element("source")
                .with_attributes(source.iter().map(|(k, v)| (*k, v.as_str())))
                .write_empty()?;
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
            let count = outcome.points.len().to_string();
            w.create_element("path")
                .with_attributes([("name", "path-1"), ("count", count.as_str())])
                .write_inner_content(|w| {
                    for (i, p) in outcome.points.iter().enumerate() {
                        let index = i.to_string();
                        w.create_element("point")
                            .with_attribute(("index", index.as_str()))
                            .write_inner_content(|w| {
                                let a = target_attributes(&p.approach);
                                w.create_element("approach")
                                    .with_attributes(a.iter().map(|(k, v)| (*k, v.as_str())))
                                    .write_empty()?;
                                let mut weld = target_attributes(&p.weld);
                                if let Some(d) = p.deviation_mm {
                                    weld.push(("deviation", mm(d)));
                                }
                                w.create_element("weld")
                                    .with_attributes(weld.iter().map(|(k, v)| (*k, v.as_str())))
                                    .write_empty()?;
                                let r = target_attributes(&p.retreat);
                                w.create_element("retreat")
                                    .with_attributes(r.iter().map(|(k, v)| (*k, v.as_str())))
                                    .write_empty()?;
                                if let Some(c) = p.cad {
                                    let c = [("x", mm(c.x)), ("y", mm(c.y)), ("z", mm(c.z))];
                                    w.create_element("cad")
                                        .with_attributes(c.iter().map(|(k, v)| (*k, v.as_str())))
                                        .write_empty()?;
                                }
                                Ok(())
                            })?;
                    }
                    Ok(())
                })?;
            Ok(())
        });
    let mut text = String::from_utf8(w.into_inner()).unwrap_or_default();
    text.push('\n');
    text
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
