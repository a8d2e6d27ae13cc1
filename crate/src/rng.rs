//! rng (being written).
