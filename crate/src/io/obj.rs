//! obj reader (stub: being written).

use crate::error::{Error, Result};
use crate::mesh::Mesh;

/// Reads a obj file.
pub fn read(_bytes: &[u8], file: &str) -> Result<Mesh> {
    Err(Error::parse("obj file", file, None, "not implemented yet"))
}
