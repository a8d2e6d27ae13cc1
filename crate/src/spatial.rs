//! spatial (being written).
