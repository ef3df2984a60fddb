//! Integration tests of the spatiogram core: golden values, property tests of the
//! SPEC §5 invariants, the paper's qualitative claims, top-k exactness.

mod claims;
mod golden;
mod props;
mod screened;
mod search;
