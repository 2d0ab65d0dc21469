//! The contact query: is the vehicle's hull (from the scene) touching any
//! obstacle of the world at one state, or is the vehicle below the ground
//! ([`super::Ground`]). The closed loop asks it once per tick; how far the hull
//! is from everything is [`super::clearance`]'s question.

use parry3d::bounding_volume::BoundingVolume;
use parry3d::query::intersection_test;
use parry3d::shape::SharedShape;

use super::hull::hull_shape;
use crate::airframe::AirframeState;
use crate::frames::pose_to_glam;
use crate::scene::Hull;
use crate::world::{World, within_bounds};

/// Tests a hull against a world.
#[derive(Clone)]
pub struct ContactTest {
    hull: SharedShape,
}

impl std::fmt::Debug for ContactTest {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ContactTest").finish_non_exhaustive()
    }
}

impl ContactTest {
    /// A test for this hull.
    pub fn new(hull: &Hull) -> Self {
        Self {
            hull: hull_shape(hull),
        }
    }

    /// The name of an obstacle the hull intersects at `state`, if any (the
    /// first in scene order), else the terrain's name or `"ground"` when the
    /// vehicle's reference point is below the ground. Pairs parry cannot test
    /// count as no contact; so does a state parry cannot take (a coordinate
    /// beyond [`MAX_COORD_M`](crate::world::MAX_COORD_M): it would become an `f32` infinity, on which
    /// parry's GJK asserts), which is still tested against the ground.
    pub fn first_contact(&self, world: &World, state: &AirframeState) -> Option<String> {
        self.obstacle_contact(world, state).or_else(|| {
            world
                .ground()
                .below(&state.position)
                .map(|b| b.name.to_string())
        })
    }

    fn obstacle_contact(&self, world: &World, state: &AirframeState) -> Option<String> {
        if !within_bounds(&state.position) {
            return None;
        }
        let pose = pose_to_glam(&state.position, &state.attitude());
        if !pose.rotation.is_finite() {
            return None;
        }
        let hull_aabb = self.hull.compute_aabb(&pose);
        world.obstacles().find_map(|ob| {
            // Cheap box test first: most obstacles are far away most of the time.
            if !hull_aabb.intersects(&ob.shape.compute_aabb(&ob.pose)) {
                return None;
            }
            match intersection_test(&pose, self.hull.as_ref(), &ob.pose, ob.shape) {
                Ok(hit) if hit.intersecting => Some(ob.name.to_string()),
                _ => None,
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::load_str;

    fn scene(x: f64) -> crate::scene::Scene {
        let text = format!(
            r#"
name = "c"
duration_s = 10
[vehicle]
position_m = [{x}, 0, -50]
[[obstacles]]
name = "tower"
cylinder = {{ radius_m = 5, height_m = 80 }}
position_m = [100, 0, -40]
[[mission.waypoints]]
position_m = [500, 0, -50]
"#
        );
        load_str(&text, "test", std::path::Path::new(".")).expect("scene")
    }

    fn at(x: f64) -> Option<String> {
        let s = scene(x);
        let sim = crate::sim::Simulation::new(&s, &Default::default()).expect("sim");
        ContactTest::new(&s.vehicle.hull).first_contact(sim.world(), sim.state())
    }

    #[test]
    fn hull_touching_the_tower_is_a_contact() {
        // Tower surface at x = 95; the default hull is a 1 m ball.
        assert_eq!(at(94.5).as_deref(), Some("tower"));
        assert_eq!(at(100.0).as_deref(), Some("tower"));
        assert_eq!(at(93.5), None);
        assert_eq!(at(0.0), None);
    }

    #[test]
    fn below_the_ground_plane_is_a_contact_and_huge_states_do_not_panic() {
        let s = scene(0.0);
        let sim = crate::sim::Simulation::new(&s, &Default::default()).expect("sim");
        let test = ContactTest::new(&s.vehicle.hull);
        let mut st = *sim.state();
        st.position.z = 108.0;
        assert_eq!(
            test.first_contact(sim.world(), &st).as_deref(),
            Some("ground")
        );
        st.position = crate::scene::Vec3::new(1e300, 0.0, -50.0);
        assert_eq!(test.first_contact(sim.world(), &st), None);
    }
}
