//! Animation maths for the Lianpu player, with no GPU, window or sound: the
//! QSplat traversal on the CPU that is the test oracle and baseline of the
//! GPU cut, level-of-detail control and frame figures, the clip clock that
//! follows the sound card, split faces. The face
//! model itself (frames, poses, clips) lives in `lianpu-model` under
//! `content/`, shared with the compiler; it is re-exported here.

pub use lianpu_model::{blend, clip, frame, pose};

pub mod cut;
pub mod lod;
pub mod media_clock;
pub mod split;
