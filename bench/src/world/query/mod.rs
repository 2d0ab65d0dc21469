//! Geometric queries against the [`World`](super::World), one module per verb
//! as `parry3d::query` groups its own: where a ray lands (`ray`), what a beam
//! bundle's sub-rays meet (`beam`), whether the hull touches anything
//! (`contact`), how far the hull is from each obstacle (`clearance`), whether
//! a point is below the ground (`ground`), and the hull shape (`hull`).
//!
//! Every query guards parry's inputs first: a coordinate beyond
//! [`super::MAX_COORD_M`] or not finite is refused (an error naming the
//! obstacle) or skipped, never handed to parry, whose GJK asserts on it.

mod beam;
mod clearance;
mod contact;
mod ground;
mod hull;
mod ray;

pub use beam::{
    Bundle, CastMethod, HitSpan, LANES, NearPrimitive, NearShape, PlaneHit, RayQuad, SubHit,
    SubHits, WideBvh, cast_bundle, cast_bundle_or_plane, cast_sub_rays, primitives_near,
    segment_distance,
};
pub use clearance::{HullClearance, ObstaclePaths, QueryError, Separation, Unsupported};
pub use contact::ContactTest;
pub use ground::{Below, GROUND_NAME, Ground};
pub use hull::{hull_shape, rotation_radius};
pub use ray::RayHit;
