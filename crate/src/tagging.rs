//! tagging (being written).
