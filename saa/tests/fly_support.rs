//! Fixtures the `saa fly` tests share: a 1 km northbound leg at 50 m and a
//! map around it.

use skybench_saa::bezier::Vec2;
use skybench_saa::fly::avoid::Leg;
use skybench_saa::fly::mapper::{Mapper, Mount};

/// From the origin 1 km north, at NED z = −50 m.
pub fn leg() -> Leg {
    Leg {
        from: Vec2::new(0.0, 0.0),
        to: Vec2::new(1000.0, 0.0),
        z: -50.0,
    }
}

/// A 2 m grid round [`leg`] (padded 400 m), default mount, ±25 m band.
pub fn mapper() -> Mapper {
    Mapper::new(
        &[[0.0, 0.0, -50.0], [1000.0, 0.0, -50.0]],
        400.0,
        2.0,
        Mount::default(),
        25.0,
    )
    .expect("map")
}
