//! Mount geometry of the beam: the paper's eq. (5) and its special case eq. (6).

use crate::beam_support::*;
use nalgebra::UnitQuaternion;
use skybench::beam::{beam_ray, range_to_world_point};
use skybench::frames::body_to_world;
use skybench::scene::Vec3;

#[test]
fn eq5_with_mount_angles_and_lever_arm() {
    let mut s = rs400();
    s.mount_alpha_rad = 10f64.to_radians();
    s.mount_beta_rad = 20f64.to_radians();
    s.lever_arm_m = Vec3::new(1.0, 0.0, 0.2);
    // Level, heading east (χ = 90°): body x → north-east-down (0, 1, 0), body y → (−1, 0, 0).
    let q = body_to_world(90f64.to_radians(), 0.0, 0.0);
    let pos = Vec3::new(10.0, 20.0, -30.0);
    let (o, d) = beam_ray(&pos, &q, &s);
    // Hand-computed: body dir (cos10 cos20, cos10 sin20, −sin10) = (0.925417, 0.336824, −0.173648).
    let expect_dir = Vec3::new(-0.336824, 0.925417, -0.173648);
    assert!((d - expect_dir).norm() < 1e-6, "{d}");
    assert!((o - Vec3::new(10.0, 21.0, -29.8)).norm() < 1e-12, "{o}");
    let p = range_to_world_point(&pos, &q, &s, 100.0);
    assert!(
        (p - (Vec3::new(10.0, 21.0, -29.8) + expect_dir * 100.0)).norm() < 1e-4,
        "{p}"
    );
    // Identity attitude: eq. (5) bracket itself.
    let (_, d0) = beam_ray(&Vec3::zeros(), &UnitQuaternion::identity(), &s);
    assert!((d0 - Vec3::new(0.925417, 0.336824, -0.173648)).norm() < 1e-6);
}

#[test]
fn eq6_when_mounted_along_the_axis() {
    let s = rs400();
    for (chi, gamma) in [(0.0f64, 0.0f64), (35.0, 5.0), (200.0, -8.0), (310.0, 12.0)] {
        let (chi, gamma) = (chi.to_radians(), gamma.to_radians());
        let q = body_to_world(chi, gamma, 0.0);
        let d = 123.4;
        let p = range_to_world_point(&Vec3::zeros(), &q, &s, d);
        let eq6 = Vec3::new(
            d * gamma.cos() * chi.cos(),
            d * gamma.cos() * chi.sin(),
            -d * gamma.sin(),
        );
        assert!((p - eq6).norm() < 1e-9, "χ {chi}, γ {gamma}: {p} vs {eq6}");
    }
}
