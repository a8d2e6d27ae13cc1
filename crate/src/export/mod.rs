//! Writing the path: the weldpath XML for the robot programming tool and an ABB RAPID module.
//!
//! Both are deterministic: the same inputs give byte-identical files. Coordinates are in the
//! robot frame, in mm with 4 decimals; quaternions and rotation entries have 6.
//!
//! Entry points: [`xml::write`], [`rapid::write`].

pub mod rapid;
pub mod xml;

/// The files a path came from, as written into the XML's `source` element.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Sources {
    /// CAD file name and SHA-256 (absent in online mode).
    pub cad: Option<(String, String)>,
    /// Scan file name and SHA-256.
    pub scan: (String, String),
}

/// `value` with `decimals` decimals, never "-0.000".
pub fn fixed(value: f64, decimals: usize) -> String {
    let s = format!("{value:.decimals$}");
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
        s[1..].to_string()
    } else {
        s
    }
}

/// The file name without directories: what a path's `source` names.
pub fn base_name(path: &str) -> &str {
    path.rsplit(['/', '\\']).next().unwrap_or(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fixed_has_no_negative_zero() {
        assert_eq!(fixed(-0.00001, 4), "0.0000");
        assert_eq!(fixed(-1.23456, 4), "-1.2346");
        assert_eq!(fixed(2.0, 4), "2.0000");
        assert_eq!(base_name("a/b\\c.stl"), "c.stl");
    }
}
