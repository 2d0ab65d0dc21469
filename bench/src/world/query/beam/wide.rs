//! A four-wide BVH over one triangle mesh, for the beam's candidate cast: four
//! child boxes a node, tested against the fat beam axis in one SSE pass, and the
//! leaves' triangles stored in traversal order beside their mesh indices.
//!
//! Parry's mesh BVH has two children a node, kept private, and its `find_best`
//! tests them in two callbacks; a grazing beam over a large terrain passes ≈ 80
//! such nodes a shot (see `docs/beam-model.md`, Throughput). This tree halves the
//! levels and tests a node's four boxes at once. It only orders and prunes
//! candidates: every triangle a sub-ray can hit before the bound is still handed
//! to the exact lane tests, so the hits are the same as through parry's BVH.
//!
//! The build splits at the object median of the longest centroid axis, twice a
//! node: balanced whatever the mesh (a hostile mesh cannot make it deep), with
//! the same tree for the same triangles.

use glam::Vec4;
use parry3d::math::Vector;
use parry3d::shape::TriMesh;

/// Triangles a leaf holds at most.
const LEAF_MAX: usize = 1;
/// A child reference with this bit set is a leaf: (count − 1) in the next three
/// bits, its first triangle in the low 28.
const LEAF_BIT: u32 = 1 << 31;
const START_BITS: u32 = 28;
const START_MASK: u32 = (1 << START_BITS) - 1;

/// One node: its children's boxes in structure of arrays (lane k = child k).
///
/// A missing child's box is [+∞, +∞] on every axis, which no ray enters: on an
/// axis the ray runs up, both slab times are +∞ (so is the entry); on one it runs
/// down, both are −∞ (so is the exit). The inverse direction is never zero (see
/// `inv_dir`), so no NaN arises, and the node test needs no mask of children.
#[derive(Debug, Clone, Copy)]
struct Node {
    /// Box mins, x, y and z lanes.
    lo: [Vec4; 3],
    /// Box maxs, x, y and z lanes.
    hi: [Vec4; 3],
    /// Child k: an inner node's index, or a leaf (`LEAF_BIT`).
    child: [u32; 4],
}

impl Node {
    const EMPTY: Node = Node {
        lo: [Vec4::INFINITY; 3],
        hi: [Vec4::INFINITY; 3],
        child: [0; 4],
    };
}

/// The four-wide tree of one mesh, in the mesh's local frame.
#[derive(Clone, Default)]
pub struct WideBvh {
    nodes: Vec<Node>,
    /// The triangles' vertices in leaf order.
    triangles: Vec<[Vector; 3]>,
    /// The mesh's index of each triangle in `triangles`.
    ids: Vec<u32>,
}

impl std::fmt::Debug for WideBvh {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WideBvh")
            .field("nodes", &self.nodes.len())
            .field("triangles", &self.triangles.len())
            .finish()
    }
}

/// The beam axis prepared for the four-lane slab test against boxes grown by the
/// beam's reach: per axis, origin + reach (taken from the mins), origin − reach
/// (from the maxs) and the inverse direction, splatted.
#[derive(Debug, Clone, Copy)]
pub(super) struct FatLanes {
    lo: [Vec4; 3],
    hi: [Vec4; 3],
    inv: [Vec4; 3],
}

impl FatLanes {
    /// From the origin ± reach and the inverse direction (the scalar `FatRay`'s).
    pub(super) fn new(lo: glam::Vec3A, hi: glam::Vec3A, inv: glam::Vec3A) -> Self {
        let splat = |v: glam::Vec3A| [Vec4::splat(v.x), Vec4::splat(v.y), Vec4::splat(v.z)];
        FatLanes {
            lo: splat(lo),
            hi: splat(hi),
            inv: splat(inv),
        }
    }

    /// Entry parameters into a node's four grown boxes, and the mask of the boxes
    /// entered before `bound` (per lane the scalar `FatRay::entry`'s operations).
    #[inline(always)]
    fn entries(&self, node: &Node, bound: f32) -> (Vec4, u32) {
        let t1x = (node.lo[0] - self.lo[0]) * self.inv[0];
        let t2x = (node.hi[0] - self.hi[0]) * self.inv[0];
        let t1y = (node.lo[1] - self.lo[1]) * self.inv[1];
        let t2y = (node.hi[1] - self.hi[1]) * self.inv[1];
        let t1z = (node.lo[2] - self.lo[2]) * self.inv[2];
        let t2z = (node.hi[2] - self.hi[2]) * self.inv[2];
        let tmin = t1x.min(t2x).max(t1y.min(t2y)).max(t1z.min(t2z));
        let tmax = t1x.max(t2x).min(t1y.max(t2y)).min(t1z.max(t2z));
        let hit = tmax.cmpge(tmin) & tmax.cmpge(Vec4::ZERO) & tmin.cmplt(Vec4::splat(bound));
        (tmin, hit.bitmask())
    }
}

impl WideBvh {
    /// Triangles a mesh may have for the tree to index them (28-bit leaf starts).
    pub const MAX_TRIANGLES: usize = START_MASK as usize;

    /// The tree of a mesh's triangles; `None` past [`Self::MAX_TRIANGLES`].
    pub fn of_trimesh(mesh: &TriMesh) -> Option<WideBvh> {
        Self::of_triangles(mesh.triangles().map(|t| [t.a, t.b, t.c]).collect())
    }

    /// The tree of these triangles (index k = the mesh's triangle k).
    pub fn of_triangles(triangles: Vec<[Vector; 3]>) -> Option<WideBvh> {
        if triangles.len() > Self::MAX_TRIANGLES {
            return None;
        }
        let mut builder = Builder {
            boxes: triangles
                .iter()
                .map(|[a, b, c]| (a.min(*b).min(*c), a.max(*b).max(*c)))
                .collect(),
            source: &triangles,
            tree: WideBvh {
                nodes: Vec::with_capacity(triangles.len() / 2 + 1),
                triangles: Vec::with_capacity(triangles.len()),
                ids: Vec::with_capacity(triangles.len()),
            },
        };
        let mut prims: Vec<Prim> = builder
            .boxes
            .iter()
            .zip(0..)
            .map(|((lo, hi), id)| Prim {
                centroid: (*lo + *hi) * 0.5,
                id,
            })
            .collect();
        builder.node(&mut prims);
        Some(builder.tree)
    }

    /// Triangles indexed.
    pub fn len(&self) -> usize {
        self.triangles.len()
    }

    /// Whether the tree indexes no triangle.
    pub fn is_empty(&self) -> bool {
        self.triangles.is_empty()
    }

    /// Walks the tree nearest box first, handing `leaf` (with the mesh's index)
    /// every triangle whose grown box the fat axis enters before the bound;
    /// `leaf` returns the new, lower bound when a triangle improved some sub-ray.
    #[inline]
    pub(super) fn traverse(
        &self,
        fat: &FatLanes,
        mut bound: f32,
        mut leaf: impl FnMut(&[Vector; 3], u32) -> Option<f32>,
    ) {
        if self.nodes.is_empty() {
            return;
        }
        // A node pushes at most four children and pops itself, and the build keeps
        // every leaf within `MAX_DEPTH` nodes of the root: the stack never holds
        // more than 3 · MAX_DEPTH + 1 entries.
        let mut stack = [(0u32, 0f32); STACK];
        // The root is entered whatever its box: its children's boxes decide.
        stack[0] = (0, f32::NEG_INFINITY);
        let mut len = 1;
        while len > 0 {
            len -= 1;
            let (child, entry) = stack[len];
            if entry >= bound {
                continue;
            }
            if child & LEAF_BIT != 0 {
                let start = (child & START_MASK) as usize;
                let count = ((child >> START_BITS) & 7) as usize + 1;
                for k in start..start + count {
                    if let (Some(tri), Some(&id)) = (self.triangles.get(k), self.ids.get(k))
                        && let Some(lower) = leaf(tri, id)
                    {
                        bound = bound.min(lower);
                    }
                }
                continue;
            }
            let Some(node) = self.nodes.get(child as usize) else {
                continue;
            };
            let (tmin, mut hits) = fat.entries(node, bound);
            let t = tmin.to_array();
            if hits.count_ones() == 1 {
                let lane = hits.trailing_zeros() as usize;
                stack[len] = (node.child[lane], t[lane]);
                len += 1;
                continue;
            }
            // Push the entered children farthest first, so the nearest pops next:
            // each is inserted below those already pushed that it is nearer than.
            let base = len;
            while hits != 0 {
                let lane = hits.trailing_zeros() as usize;
                hits &= hits - 1;
                let item = (node.child[lane], t[lane]);
                let mut at = len;
                while at > base && stack[at - 1].1 < item.1 {
                    stack[at] = stack[at - 1];
                    at -= 1;
                }
                stack[at] = item;
                len += 1;
            }
        }
    }
}

/// Levels of inner nodes a leaf lies under at most: the build halves twice a
/// level, so n triangles need ⌈log₂ n⌉ / 2 + 1 ≤ 15 for n < 2²⁸.
const MAX_DEPTH: usize = 15;
/// The traversal stack's size (see `WideBvh::traverse`).
const STACK: usize = 3 * MAX_DEPTH + 4;

/// A triangle during the build: its box's centre inline, so that the median
/// selection moves its keys with it.
#[derive(Clone, Copy)]
struct Prim {
    centroid: Vector,
    id: u32,
}

/// The build's state: the triangles' boxes and the tree so far.
struct Builder<'a> {
    boxes: Vec<(Vector, Vector)>,
    source: &'a [[Vector; 3]],
    tree: WideBvh,
}

impl Builder<'_> {
    /// Builds the node over `prims` (more than `LEAF_MAX` of them, or the root) and
    /// returns its index.
    fn node(&mut self, prims: &mut [Prim]) -> u32 {
        let index = self.tree.nodes.len() as u32;
        self.tree.nodes.push(Node::EMPTY);
        // Up to four groups: halve, then halve each half that is not a leaf.
        // (On the stack: a node's groups are at most four.)
        let mut groups: [&mut [Prim]; 4] = Default::default();
        let mut count = 0;
        if prims.len() <= LEAF_MAX {
            groups[0] = prims;
            count = 1;
        } else {
            let (a, b) = self.halve(prims);
            for half in [a, b] {
                if half.len() <= LEAF_MAX {
                    groups[count] = half;
                    count += 1;
                } else {
                    let (c, d) = self.halve(half);
                    groups[count] = c;
                    groups[count + 1] = d;
                    count += 2;
                }
            }
        }
        let mut node = Node::EMPTY;
        let (mut lo, mut hi) = ([[f32::INFINITY; 4]; 3], [[f32::INFINITY; 4]; 3]);
        for (k, group) in groups.into_iter().take(count).enumerate() {
            let (mins, maxs) = self.bounds(group);
            for axis in 0..3 {
                lo[axis][k] = mins[axis];
                hi[axis][k] = maxs[axis];
            }
            node.child[k] = if group.len() <= LEAF_MAX {
                self.leaf(group)
            } else {
                self.node(group)
            };
        }
        node.lo = lo.map(Vec4::from_array);
        node.hi = hi.map(Vec4::from_array);
        if let Some(slot) = self.tree.nodes.get_mut(index as usize) {
            *slot = node;
        }
        index
    }

    /// Appends a leaf's triangles and returns its reference.
    fn leaf(&mut self, prims: &[Prim]) -> u32 {
        let start = self.tree.triangles.len() as u32;
        for p in prims {
            if let Some(tri) = self.source.get(p.id as usize) {
                self.tree.triangles.push(*tri);
                self.tree.ids.push(p.id);
            }
        }
        LEAF_BIT | ((prims.len() as u32 - 1) << START_BITS) | start
    }

    /// The box around the triangles of `prims`.
    fn bounds(&self, prims: &[Prim]) -> (Vector, Vector) {
        prims
            .iter()
            .filter_map(|p| self.boxes.get(p.id as usize))
            .fold(
                (
                    Vector::splat(f32::INFINITY),
                    Vector::splat(f32::NEG_INFINITY),
                ),
                |(lo, hi), (a, b)| (lo.min(*a), hi.max(*b)),
            )
    }

    /// Splits `prims` in two at the median centroid along the centroids' longest extent.
    fn halve<'p>(&self, prims: &'p mut [Prim]) -> (&'p mut [Prim], &'p mut [Prim]) {
        let (lo, hi) = prims.iter().fold(
            (
                Vector::splat(f32::INFINITY),
                Vector::splat(f32::NEG_INFINITY),
            ),
            |(lo, hi), p| (lo.min(p.centroid), hi.max(p.centroid)),
        );
        let extent = hi - lo;
        let axis = if extent.x >= extent.y && extent.x >= extent.z {
            0
        } else if extent.y >= extent.z {
            1
        } else {
            2
        };
        let mid = prims.len() / 2;
        prims.select_nth_unstable_by(mid, |a, b| {
            a.centroid[axis]
                .total_cmp(&b.centroid[axis])
                .then(a.id.cmp(&b.id))
        });
        prims.split_at_mut(mid)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// Every triangle a ray's fat box test lets through is reached, in any mesh:
    /// traversing with an infinite bound and a zero reach from above a random
    /// soup hands over exactly the triangles whose boxes the ray enters.
    #[test]
    fn traversal_reaches_every_box_the_axis_enters() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut handed = 0;
        for n in [1usize, 2, 3, 5, 17, 64, 1000] {
            let tris: Vec<[Vector; 3]> = (0..n)
                .map(|_| {
                    let c = Vector::new(
                        rng.random_range(-50.0..50.0),
                        rng.random_range(-50.0..50.0),
                        rng.random_range(-5.0..5.0),
                    );
                    let mut v = || {
                        c + Vector::new(
                            rng.random_range(-3.0..3.0),
                            rng.random_range(-3.0..3.0),
                            rng.random_range(-3.0..3.0),
                        )
                    };
                    [v(), v(), v()]
                })
                .collect();
            let tree = WideBvh::of_triangles(tris.clone()).expect("tree");
            assert_eq!(tree.len(), n);
            let mut ids = tree.ids.clone();
            ids.sort_unstable();
            assert_eq!(ids, (0..n as u32).collect::<Vec<_>>(), "each triangle once");
            for _ in 0..200 {
                let o = Vector::new(
                    rng.random_range(-60.0..60.0),
                    rng.random_range(-60.0..60.0),
                    -9.0,
                );
                // Up and down, some exactly along an axis plane (a zero component:
                // the clamped inverse, and the missing children's boxes, at work).
                let mut c = || match rng.random_range(0..4) {
                    0 => 0.0,
                    _ => rng.random_range(-1.0..1.0),
                };
                let (x, y) = (c(), c());
                // Grazing, as the beam over terrain: through many boxes.
                let z = if rng.random_bool(0.8) { 0.25 } else { -0.1 };
                let d = Vector::new(x, y, z).normalize();
                let reach = rng.random_range(0.0..2.0);
                let inv = glam::Vec3A::from(super::super::inv_dir(d));
                let (o3, r) = (glam::Vec3A::from(o), glam::Vec3A::splat(reach));
                let fat = FatLanes::new(o3 + r, o3 - r, inv);
                let mut seen = Vec::new();
                tree.traverse(&fat, f32::MAX, |_, id| {
                    seen.push(id);
                    None
                });
                seen.sort_unstable();
                let expected: Vec<u32> = tris
                    .iter()
                    .enumerate()
                    .filter(|(_, [a, b, c])| {
                        let (lo, hi) = (a.min(*b).min(*c), a.max(*b).max(*c));
                        let t1 = (glam::Vec3A::from(lo) - (o3 + r)) * inv;
                        let t2 = (glam::Vec3A::from(hi) - (o3 - r)) * inv;
                        let tmax = t1.max(t2).min_element();
                        tmax >= t1.min(t2).max_element() && tmax >= 0.0
                    })
                    .map(|(k, _)| k as u32)
                    .collect();
                // The tree's inner boxes only contain its leaves' boxes, so it may
                // never drop one; the leaf boxes are the triangles' own.
                assert_eq!(seen, expected, "{n} triangles");
                handed += seen.len();
            }
        }
        // 983 with this seed: the comparison is not an empty one.
        assert!(handed > 500, "only {handed} triangles handed over in all");
    }

    /// A stack of the same triangle many times over (a degenerate, hostile mesh)
    /// still builds a shallow tree.
    #[test]
    fn degenerate_meshes_build_balanced_trees() {
        let tri = [Vector::ZERO, Vector::X, Vector::Y];
        let tree = WideBvh::of_triangles(vec![tri; 100_000]).expect("tree");
        assert_eq!(tree.len(), 100_000);
        // Depth: every leaf within ⌈log₂ n⌉ / 2 + 1 levels (see MAX_DEPTH).
        let mut deepest = 0;
        let mut stack = vec![(0u32, 0usize)];
        while let Some((node, depth)) = stack.pop() {
            deepest = deepest.max(depth);
            let node = tree.nodes[node as usize];
            for k in 0..4 {
                if node.lo[0].to_array()[k] < f32::INFINITY && node.child[k] & LEAF_BIT == 0 {
                    stack.push((node.child[k], depth + 1));
                }
            }
        }
        assert!(deepest <= 10, "depth {deepest}");
    }
}
