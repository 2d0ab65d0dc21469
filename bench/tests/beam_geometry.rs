//! Mount geometry of the beam: the paper's eq. (5) and its special case eq. (6).

use crate::beam_support::*;
use nalgebra::UnitQuaternion;
use skybench::beam::{
    RS400_APERTURE_M, RS400_DIVERGENCE_MRAD, RS400_FOOTPRINT_M, RS400_FOOTPRINT_RANGE_M, beam_ray,
    divergence_for_footprint, footprint_diameter_m, range_to_world_point, sub_ray_layout,
};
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

#[test]
fn default_footprint_is_tab1_5_cm_at_100_m() {
    // The scene default sensor (what every scene without a [sensor] table gets).
    let s = rs400();
    assert_eq!(s.aperture_m, RS400_APERTURE_M);
    assert!((s.divergence_rad - RS400_DIVERGENCE_MRAD * 1e-3).abs() < 1e-15);
    let d100 = footprint_diameter_m(&s, RS400_FOOTPRINT_RANGE_M);
    assert!((d100 - RS400_FOOTPRINT_M).abs() < 1e-9, "d(100 m) = {d100}");
    // The literal is the inverse formula's value.
    let theta =
        divergence_for_footprint(RS400_FOOTPRINT_M, RS400_FOOTPRINT_RANGE_M, RS400_APERTURE_M);
    assert!(
        (theta - RS400_DIVERGENCE_MRAD * 1e-3).abs() < 1e-15,
        "{theta}"
    );
    // Far field: 18.0 cm at 360 m; near field: the aperture.
    let d360 = footprint_diameter_m(&s, 360.0);
    assert!((d360 - 0.17917).abs() < 1e-4, "d(360 m) = {d360}");
    assert_eq!(footprint_diameter_m(&s, 0.0), RS400_APERTURE_M);
    // Bad inputs give NaN, not a panic.
    assert!(divergence_for_footprint(0.001, 100.0, 0.005).is_nan());
    assert!(divergence_for_footprint(0.05, 0.0, 0.005).is_nan());
    assert!(divergence_for_footprint(f64::NAN, 100.0, 0.005).is_nan());
}

#[test]
fn layout_cells_tile_the_disc_and_refine_exactly() {
    for n in [1, 7, 19, 37, 50, 61, 4096] {
        let layout = sub_ray_layout(n);
        assert_eq!(layout.len(), n);
        let sum: f64 = layout.iter().map(|s| s.weight).sum();
        assert!((sum - 1.0).abs() < 1e-12, "n {n}: {sum}");
        // Cells tile the unit disc: their areas sum to π.
        let area: f64 = layout
            .iter()
            .map(|s| 0.5 * (s.rho_out.powi(2) - s.rho_in.powi(2)) * (s.phi_to - s.phi_from))
            .sum();
        assert!(
            (area - std::f64::consts::PI).abs() < 1e-9,
            "n {n}: area {area}"
        );
        for s in &layout {
            // Each sample lies in its own cell.
            assert!(
                s.rho >= s.rho_in - 1e-12 && s.rho <= s.rho_out + 1e-12,
                "{s:?}"
            );
            let fine = s.refine(8);
            let w: f64 = fine.iter().map(|f| f.weight).sum();
            assert!(
                (w - s.weight).abs() < 1e-12 * s.weight,
                "{s:?}: refined weight {w}"
            );
            assert!(fine.len() >= 8, "{} sub-samples", fine.len());
            for f in &fine {
                assert!(f.rho_in >= s.rho_in - 1e-12 && f.rho_out <= s.rho_out + 1e-12);
                assert!(f.phi_from >= s.phi_from - 1e-12 && f.phi_to <= s.phi_to + 1e-12);
            }
        }
    }
    // The Gaussian weights are exact cell masses: the centre cell of 37 holds
    // (1 − e^(−2·(1/7)²)) / (1 − e^(−2)) of the beam.
    let centre = sub_ray_layout(37)[0].weight;
    let expect = (1.0 - (-2.0f64 / 49.0).exp()) / (1.0 - (-2.0f64).exp());
    assert!((centre - expect).abs() < 1e-12, "{centre} vs {expect}");
}
