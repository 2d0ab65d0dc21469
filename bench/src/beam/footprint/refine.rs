//! When a footprint cell is refined: the neighbours, spreads, sub-samples and
//! rim probes of a layout (built once per beam), and the per-shot tests that
//! flag the cells straddling a silhouette, a wire or a mast (see the parent
//! module and `docs/beam-model.md`, "Thin wires").

use glam::Vec3A;

use super::Scratch;
use crate::beam::{Beam, SubRay};
use crate::scene::Vec3;
use crate::world::World;
use crate::world::query::{
    Bundle, NearShape, SubHit, cast_sub_rays, primitives_near, segment_distance,
};

/// Default refinement of a cell a wire or mast may cross: ≈ 6 × 6 sub-samples of
/// the 37-sample layout (ASSUMPTION, set by the convergence measured in
/// `tests/beam_convergence.rs`: 4 still passes it, 3 does not; layouts with more
/// samples split less, as s·√(37/n) rounded up).
pub const REFINE_SPLIT: usize = 6;
/// Refinement of a cell on an edge or a depth step: ≈ 4 × 4 sub-samples
/// (ASSUMPTION, measured the same way: edges pass with 3, fail with 2; a straight
/// edge averages its sampling error along its length, a wire does not). Capped
/// by `refine_split`.
pub const REFINE_EDGE_SPLIT: usize = 4;
/// Largest `refine_split` accepted (memory: the sub-samples are laid out once per beam).
pub const MAX_REFINE_SPLIT: usize = 32;
/// Neighbouring samples on the same obstacle whose ranges differ by more than this
/// straddle a depth step, metres (ASSUMPTION: the 1.5 m range gate, c·τ/2 of a
/// ~10 ns pulse: surfaces closer than that return one echo, whose power and
/// range the coarse samples already weigh to first order; well above the
/// ≈ 0.1–0.3 m a smooth surface spreads between neighbours at 80–85° incidence).
pub const DEPTH_STEP_M: f32 = 1.5;

/// The refinement of a layout: neighbours, cell sizes, sub-samples and rim probes.
#[derive(Debug, Clone, Default)]
pub(in crate::beam) struct Refinement {
    /// Sub-samples per side at each level (edge, wire); 0 when refinement is off
    /// (or the layout is already fine).
    split: [usize; 2],
    /// Indices of each cell's neighbouring cells.
    neighbours: Vec<Vec<u32>>,
    /// Largest distance from a cell's sample to any point of the cell, unit disc.
    reach: Vec<f32>,
    /// Each cell's sub-samples at each level (weights sum to the cell's) and their
    /// direction scales.
    fine: [Vec<Vec<SubRay>>; 2],
    fine_scale: [Vec<Vec<f32>>; 2],
    /// Weightless samples on the footprint's rim, and the outer cells each borders.
    probes: Vec<SubRay>,
    probe_scale: Vec<f32>,
    probe_cells: Vec<(u32, u32)>,
}

/// 1/|dir + tangential·tan(θ/2)| of a sample at radius ρ (the tangential offset is ⟂ dir).
fn dir_scale(rho: f64, half_tan: f64) -> f32 {
    (1.0 / (1.0 + (rho * half_tan).powi(2)).sqrt()) as f32
}

impl Refinement {
    /// The refinement of `layout` for a beam of half-angle tangent `half_tan`.
    pub(in crate::beam) fn new(layout: &[SubRay], half_tan: f64, split: usize) -> Refinement {
        let n = layout.len().max(1);
        let scaled =
            |s: usize| (s.min(MAX_REFINE_SPLIT) as f64 * (37.0 / n as f64).sqrt()).ceil() as usize;
        let split = [scaled(split.min(REFINE_EDGE_SPLIT)), scaled(split)];
        if split[1] <= 1 {
            return Refinement::default();
        }
        // Sample spacing on the unit disc: the centre cell's diameter, 1/(K + ½).
        let spacing = layout.first().map_or(1.0, |c| 2.0 * c.rho_out);
        let neighbours = layout
            .iter()
            .enumerate()
            .map(|(i, a)| {
                layout
                    .iter()
                    .enumerate()
                    .filter(|&(j, b)| j != i && (a.u - b.u).hypot(a.v - b.v) < 1.6 * spacing)
                    .map(|(j, _)| j as u32)
                    .collect()
            })
            .collect();
        let reach = layout
            .iter()
            .map(|c| {
                let corners = [
                    (c.rho_in, c.phi_from),
                    (c.rho_in, c.phi_to),
                    (c.rho_out, c.phi_from),
                    (c.rho_out, c.phi_to),
                    (c.rho_out, 0.5 * (c.phi_from + c.phi_to)),
                ];
                let far = corners
                    .iter()
                    .map(|&(r, p)| (r * p.cos() - c.u).hypot(r * p.sin() - c.v))
                    .fold(0.0, f64::max);
                // The centre cell is a disc round its sample.
                let far = if c.rho_in == 0.0 { c.rho_out } else { far };
                (far * 1.05) as f32
            })
            .collect();
        let fine = split.map(|s| layout.iter().map(|c| c.refine(s)).collect::<Vec<_>>());
        let fine_scale = fine.each_ref().map(|level| {
            level
                .iter()
                .map(|f| f.iter().map(|s| dir_scale(s.rho, half_tan)).collect())
                .collect()
        });
        // Rim probes: the middle and the first corner of every outer cell.
        let outer: Vec<usize> = (0..layout.len())
            .filter(|&i| layout[i].rho_out > 0.999 && layout[i].rho_in > 0.0)
            .collect();
        let mut probes = Vec::new();
        let mut probe_cells = Vec::new();
        for (k, &i) in outer.iter().enumerate() {
            let c = &layout[i];
            let prev = outer[(k + outer.len() - 1) % outer.len()];
            for (phi, cells) in [
                (0.5 * (c.phi_from + c.phi_to), (i, i)),
                (c.phi_from, (i, prev)),
            ] {
                let rho = 0.995;
                probes.push(SubRay {
                    rho,
                    phi,
                    weight: 0.0,
                    u: rho * phi.cos(),
                    v: rho * phi.sin(),
                    rho_in: rho,
                    rho_out: rho,
                    phi_from: phi,
                    phi_to: phi,
                });
                probe_cells.push((cells.0 as u32, cells.1 as u32));
            }
        }
        let probe_scale = probes.iter().map(|s| dir_scale(s.rho, half_tan)).collect();
        Refinement {
            split,
            neighbours,
            reach,
            fine,
            fine_scale,
            probes,
            probe_scale,
            probe_cells,
        }
    }

    /// The sub-samples of cell `k` at `level` (0 edge, 1 wire) and their direction scales.
    pub(super) fn cell(&self, level: usize, k: usize) -> Option<(&[SubRay], &[f32])> {
        Some((
            self.fine.get(level)?.get(k)?,
            self.fine_scale.get(level)?.get(k)?,
        ))
    }

    /// Whether any cell can be refined.
    pub(super) fn enabled(&self) -> bool {
        self.split[1] > 1
    }
}

/// Whether two samples' hits straddle a silhouette or a depth step.
fn differ(a: &Option<SubHit>, b: &Option<SubHit>) -> bool {
    match (a, b) {
        (None, None) => false,
        (Some(a), Some(b)) => a.obstacle != b.obstacle || (a.toi - b.toi).abs() > DEPTH_STEP_M,
        _ => true,
    }
}

impl Beam {
    /// Marks in `sc.flags` the cells of the coarse cast `sc.hits` to refine.
    pub(super) fn flag_cells(
        &self,
        world: &World,
        origin: &Vec3,
        dir: &Vec3,
        bundle: &Bundle,
        sc: &mut Scratch,
    ) {
        let refine = &self.refinement;
        let max_toi = self.sensor.max_range_m as f32;
        // Most footprints lie on one surface: every sample on one obstacle within
        // one depth step needs no neighbour comparison.
        let uniform = match sc.hits.first() {
            Some(Some(first)) => {
                let (mut lo, mut hi) = (first.toi, first.toi);
                sc.hits.iter().all(|h| {
                    h.is_some_and(|h| {
                        (lo, hi) = (lo.min(h.toi), hi.max(h.toi));
                        h.obstacle == first.obstacle
                    })
                }) && hi - lo <= DEPTH_STEP_M
            }
            Some(None) => sc.hits.iter().all(Option::is_none),
            None => true,
        };
        for (k, nbs) in refine.neighbours.iter().enumerate().filter(|_| !uniform) {
            let Some(h) = sc.hits.get(k) else { continue };
            if nbs
                .iter()
                .any(|&j| sc.hits.get(j as usize).is_some_and(|g| differ(h, g)))
                && let Some(f) = sc.flags.get_mut(k)
            {
                *f = (*f).max(1);
            }
        }
        primitives_near(world, bundle, max_toi, &mut sc.near);
        let half_a = 0.5 * self.sensor.aperture_m as f32;
        let half_tan = (0.5 * self.sensor.divergence_rad).tan() as f32;
        let mut solid = false;
        for p in &sc.near {
            let NearShape::Segment {
                a,
                b,
                radius,
                flat_ends,
            } = p.shape
            else {
                solid = true;
                continue;
            };
            let (a, b) = (Vec3A::from(a), Vec3A::from(b));
            let length = (b - a).length();
            for ((ray, &cell_reach), flag) in bundle
                .rays
                .iter()
                .zip(&refine.reach)
                .zip(sc.flags.iter_mut())
            {
                let (o, d) = (Vec3A::from(ray.origin), Vec3A::from(ray.dir));
                let (dist, s, t) = segment_distance(o, o + d * max_toi, a, b);
                if dist.is_nan() {
                    continue;
                }
                // The cell's rays lie within cell_reach·(footprint radius) of its
                // sample's ray near the closest approach (with a margin beyond it).
                let range = (s * max_toi * 1.1 + 1.0).min(max_toi);
                let spread = cell_reach * (half_a * half_a + (range * half_tan).powi(2)).sqrt();
                let spread = spread * 1.05 + 1e-4;
                let touches = dist <= radius + spread;
                let end_gap = t.min(1.0 - t) * length;
                let inside = dist + spread <= radius && (!flat_ends || end_gap > spread);
                if touches && !inside {
                    *flag = 2;
                }
            }
        }
        if solid && !refine.probes.is_empty() {
            let probes = self.bundle_of(
                &refine.probes,
                &refine.probe_scale,
                origin,
                dir,
                std::mem::take(&mut sc.probe_rays),
            );
            cast_sub_rays(
                world,
                &probes,
                max_toi,
                self.params.method,
                &mut sc.probe_hits,
            );
            for (h, &(c1, c2)) in sc.probe_hits.iter().zip(&refine.probe_cells) {
                for c in [c1, c2] {
                    let c = c as usize;
                    if sc.hits.get(c).is_some_and(|g| differ(h, g))
                        && let Some(f) = sc.flags.get_mut(c)
                    {
                        *f = (*f).max(1);
                    }
                }
            }
            sc.probe_rays = probes.rays;
        }
    }
}
