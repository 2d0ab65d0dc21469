//! When a footprint cell is refined: the neighbours, spreads, sub-samples and
//! rim probes of a layout (built once per beam), and the per-shot tests that
//! flag the cells straddling a silhouette, a wire or a mast (see the parent
//! module and `docs/beam-model.md`, "Thin wires").

use glam::Vec3A;

use super::{SampleQuads, Scratch};
use crate::beam::geometry::BeamFrame;
use crate::beam::{Beam, SubRay};
use crate::world::World;
use crate::world::query::{
    Bundle, HitSpan, NearShape, SubHits, cast_bundle, primitives_near, segment_distance,
};

/// Default refinement of a cell a wire or mast may cross: ≈ 6 × 6 sub-samples of
/// the 37-sample layout (ASSUMPTION, set by the convergence measured in
/// `tests/beam_convergence.rs`: 4 still passes it, 3 does not; layouts with more
/// samples split less, as s·√(37/n) rounded up).
pub const REFINE_SPLIT: usize = 6;
/// Refinement of a cell on an edge or a depth step: ≈ 3 × 3 sub-samples
/// (ASSUMPTION, measured the same way: edges pass with 3 — worst |ΔP| 0.005 and
/// weight within 2·10⁻⁴ of the reference, against the test's 0.01 — and fail
/// with 2; a straight edge averages its sampling error along its length, a wire
/// does not). 4 × 4 cost 45 % more per refined shot for no measurable gain.
/// Capped by `refine_split`.
pub const REFINE_EDGE_SPLIT: usize = 3;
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
    /// Neighbouring cells, each pair once (lower index first).
    pairs: Vec<(u32, u32)>,
    /// Largest distance from a cell's sample to any point of the cell, unit disc.
    reach: Vec<f32>,
    /// Each cell's sub-samples at each level (weights sum to the cell's) and their
    /// direction scales.
    fine: [Vec<SampleQuads>; 2],
    /// Weightless samples on the footprint's rim, and the outer cells each borders.
    probes: SampleQuads,
    probe_cells: Vec<(u32, u32)>,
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
        let pairs = layout
            .iter()
            .enumerate()
            .flat_map(|(i, a)| {
                layout
                    .iter()
                    .enumerate()
                    .skip(i + 1)
                    .filter(move |(_, b)| (a.u - b.u).hypot(a.v - b.v) < 1.6 * spacing)
                    .map(move |(j, _)| (i as u32, j as u32))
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
        let fine = split.map(|s| {
            layout
                .iter()
                .map(|c| SampleQuads::unsealed(&c.refine(s), half_tan))
                .collect::<Vec<_>>()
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
        Refinement {
            split,
            pairs,
            reach,
            fine,
            probes: SampleQuads::new(&probes, half_tan),
            probe_cells,
        }
    }

    /// The sub-samples of cell `k` at `level` (0 edge, 1 wire), unsealed.
    pub(super) fn cell(&self, level: usize, k: usize) -> Option<&SampleQuads> {
        self.fine.get(level)?.get(k)
    }

    /// Whether any cell can be refined.
    pub(super) fn enabled(&self) -> bool {
        self.split[1] > 1
    }
}

/// Whether two samples' hits (obstacle lanes and times, as in [`SubHits`])
/// straddle a silhouette or a depth step: hit against miss, another obstacle, or
/// ranges more than [`DEPTH_STEP_M`] apart.
#[inline]
fn differ(obstacle_a: u32, toi_a: f32, obstacle_b: u32, toi_b: f32) -> bool {
    if obstacle_a != obstacle_b {
        return true;
    }
    obstacle_a != SubHits::MISS && (toi_a - toi_b).abs() > DEPTH_STEP_M
}

/// Whether every sample hit one obstacle within one depth step, or every sample
/// missed (or there is none): such a footprint needs no neighbour comparison (most
/// lie on one surface).
fn uniform(span: &HitSpan) -> bool {
    span.one_obstacle && (span.first == SubHits::MISS || span.far - span.near <= DEPTH_STEP_M)
}

impl Beam {
    /// Marks in `sc.flags` the cells of the coarse cast `sc.hits` to refine;
    /// false when no test could flag one (one surface, nothing else near).
    pub(super) fn flag_cells(
        &self,
        world: &World,
        frame: &BeamFrame,
        bundle: &Bundle,
        span: &HitSpan,
        sc: &mut Scratch,
    ) -> bool {
        let refine = &self.refinement;
        let max_toi = self.sensor.max_range_m as f32;
        // Most footprints lie on one surface: every sample on one obstacle within
        // one depth step needs no neighbour comparison.
        let uniform = uniform(span);
        if !uniform {
            let (tois, obstacles) = (sc.hits.tois(), sc.hits.obstacles());
            for &(i, j) in &refine.pairs {
                let (i, j) = (i as usize, j as usize);
                if let (Some(&oi), Some(&oj), Some(&ti), Some(&tj)) =
                    (obstacles.get(i), obstacles.get(j), tois.get(i), tois.get(j))
                    && differ(oi, ti, oj, tj)
                {
                    for c in [i, j] {
                        if let Some(f) = sc.flags.get_mut(c) {
                            *f = (*f).max(1);
                        }
                    }
                }
            }
        }
        primitives_near(world, bundle, max_toi, &mut sc.near);
        let half_a = 0.5 * self.sensor.aperture_m as f32;
        let half_tan = self.half_tan as f32;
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
            for ((ray, &cell_reach), flag) in
                bundle.rays().zip(&refine.reach).zip(sc.flags.iter_mut())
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
        if solid && refine.probes.len() > 0 {
            let probes = self.bundle_of(&refine.probes, frame, std::mem::take(&mut sc.probe_quads));
            cast_bundle(
                world,
                &probes,
                max_toi,
                self.params.method,
                &mut sc.probe_hits,
            );
            let (tois, obstacles) = (sc.hits.tois(), sc.hits.obstacles());
            let probe_lanes = sc.probe_hits.obstacles().iter().zip(sc.probe_hits.tois());
            for ((&op, &tp), &(c1, c2)) in probe_lanes.zip(&refine.probe_cells) {
                for c in [c1, c2] {
                    let c = c as usize;
                    if let (Some(&oc), Some(&tc)) = (obstacles.get(c), tois.get(c))
                        && differ(op, tp, oc, tc)
                        && let Some(f) = sc.flags.get_mut(c)
                    {
                        *f = (*f).max(1);
                    }
                }
            }
            sc.probe_quads = probes.into_quads();
        }
        !uniform || !sc.near.is_empty()
    }
}
