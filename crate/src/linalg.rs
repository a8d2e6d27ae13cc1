//! linalg (being written).
