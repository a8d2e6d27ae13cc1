//! visibility (being written).
