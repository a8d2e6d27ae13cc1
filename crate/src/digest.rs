//! File digests: the SHA-256 recorded in the XML for the CAD and the scan.
//!
//! Entry points: [`sha256_hex`] (a file's digest), [`combined_sha256`] (a scan of several
//! files), [`file_sha256`] and [`given_sha256`] (a digest the caller computed, e.g. the
//! browser's Web Crypto, checked). One rule everywhere: the CLI, the browser and the tests.

use sha2::{Digest, Sha256};

use crate::error::{Error, Result};

/// Hex SHA-256 of bytes.
pub fn sha256_hex(bytes: &[u8]) -> String {
    let digest = Sha256::digest(bytes);
    digest.iter().map(|b| format!("{b:02x}")).collect()
}

/// The digest recorded for a scan made of several files: one file's own SHA-256; for several,
/// the SHA-256 of their hex digests, one per line in load order (what `sha256sum a.ply b.ply |
/// cut -d' ' -f1 | sha256sum` prints).
pub fn combined_sha256(digests: &[String]) -> String {
    match digests {
        [one] => one.clone(),
        _ => {
            let lines: String = digests.iter().map(|d| format!("{d}\n")).collect();
            sha256_hex(lines.as_bytes())
        }
    }
}

/// A file's SHA-256: `given` when the caller has it (checked by [`given_sha256`]), else computed.
pub fn file_sha256(bytes: &[u8], file: &str, given: Option<&str>) -> Result<String> {
    match given {
        Some(hex) => given_sha256(hex, file),
        None => Ok(sha256_hex(bytes)),
    }
}

/// A file's SHA-256 that the caller computed (the browser's Web Crypto, beside the parse),
/// checked to be 64 hex digits; lower case.
pub fn given_sha256(hex: &str, file: &str) -> Result<String> {
    if hex.len() == 64 && hex.bytes().all(|b| b.is_ascii_hexdigit()) {
        Ok(hex.to_ascii_lowercase())
    } else {
        Err(Error::Digest {
            file: file.into(),
            given: hex.chars().take(80).collect(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn several_files_record_the_sha256_of_their_digests() {
        let (a, b) = (sha256_hex(b"a"), sha256_hex(b"b"));
        assert_eq!(
            a,
            "ca978112ca1bbdcafac231b39a23dc4da786eff8147c4e72b9807785afee48bb"
        );
        assert_eq!(combined_sha256(std::slice::from_ref(&a)), a);
        // printf 'a' > a; printf 'b' > b; sha256sum a b | cut -d' ' -f1 | sha256sum
        assert_eq!(
            combined_sha256(&[a, b]),
            "bf75fafab8e46555836b92f1b04106b795a9ed36bd39b351f103b28819895f33"
        );
        let upper = "CA978112CA1BBDCAFAC231B39A23DC4DA786EFF8147C4E72B9807785AFEE48BB";
        assert_eq!(given_sha256(upper, "a").unwrap(), sha256_hex(b"a"));
        for bad in ["", "ca97", &format!("{upper}0"), &upper.replace('C', "g")] {
            let e = given_sha256(bad, "part.stl").unwrap_err().to_string();
            assert!(e.contains("part.stl") && e.contains("SHA-256"), "{e}");
        }
    }
}
