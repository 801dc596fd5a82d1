//! Animation maths for the Lianpu player, with no GPU, window or sound:
//! sampling a clip at a time, blending key poses into feature-point
//! positions, the affine map of every feature region, and the QSplat
//! traversal on the CPU that is the test oracle and baseline of the GPU cut.
//! The content compiler measures deformation error with the same maths.

pub mod blend;
pub mod clip;
pub mod cut;
pub mod frame;
pub mod lod;
pub mod pose;
pub mod split;
