//! Integration tests of the vision pipeline on rendered frames: the pipeline end to
//! end, and the stereo matcher against ground truth.

mod pipeline;
mod stereo;
