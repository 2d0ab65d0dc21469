//! Geometric queries against the [`World`](super::World), one module per verb
//! as `parry3d::query` groups its own: where a ray lands (`ray`), what a beam
//! bundle's sub-rays meet (`beam`), whether the hull touches anything
//! (`contact`), how far the hull is from each obstacle (`clearance`), and the
//! hull shape those last two share (`hull`).

mod beam;
mod clearance;
mod contact;
mod hull;
mod ray;

pub use beam::{Bundle, CastMethod, SubHit, cast_sub_rays};
pub use clearance::{HullClearance, ObstaclePaths, Separation, Unsupported};
pub use contact::ContactTest;
pub use hull::{hull_shape, rotation_radius};
pub use ray::RayHit;
