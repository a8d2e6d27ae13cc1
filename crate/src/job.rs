//! job (being written).
