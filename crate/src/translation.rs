//! translation (being written).
