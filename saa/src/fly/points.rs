//! A set of horizontal points with a bucket index, for "how near does this
//! path come to any of them" against thousands of points (the unseen
//! continuations and bridges of `mapper.rs`) without the all-pairs walk.

use std::collections::{HashMap, HashSet};
use std::hash::{BuildHasherDefault, Hasher};

use crate::bezier::Vec2;

/// Side of a bucket, m: about the distances the checks care about (the 2 s
/// zone is 30.6 m), so a query looks at a few buckets.
const BUCKET_M: f64 = 16.0;

/// A multiplicative hash for the integer bucket keys: the std SipHash was
/// a fifth of a plan's time, and these keys come from our own map, not from
/// an attacker.
#[derive(Default, Clone, Copy)]
struct KeyHasher(u64);

impl Hasher for KeyHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 = (self.0.rotate_left(8) ^ u64::from(*b)).wrapping_mul(0x9E37_79B9_7F4A_7C15);
        }
    }
    fn write_i64(&mut self, v: i64) {
        self.0 = (self.0.rotate_left(29) ^ v as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    }
}

type Keyed<V> = HashMap<(i64, i64), V, BuildHasherDefault<KeyHasher>>;

/// Points in square buckets of [`BUCKET_M`], each point kept once per 1 m
/// cell (nearer duplicates add nothing to a distance query).
#[derive(Default, Clone)]
pub struct PointSet {
    buckets: Keyed<Vec<[f64; 2]>>,
    cells: HashSet<(i64, i64), BuildHasherDefault<KeyHasher>>,
    len: usize,
}

fn bucket_of(x: f64, y: f64) -> (i64, i64) {
    ((x / BUCKET_M).floor() as i64, (y / BUCKET_M).floor() as i64)
}

impl PointSet {
    /// An empty set.
    pub fn new() -> Self {
        Self::default()
    }

    /// A set of `points`.
    pub fn from_points(points: impl IntoIterator<Item = [f64; 2]>) -> Self {
        let mut s = Self::new();
        s.extend(points);
        s
    }

    /// Adds `points` (non-finite ones are ignored).
    pub fn extend(&mut self, points: impl IntoIterator<Item = [f64; 2]>) {
        for p in points {
            if !(p[0].is_finite() && p[1].is_finite()) {
                continue;
            }
            if self
                .cells
                .insert((p[0].floor() as i64, p[1].floor() as i64))
            {
                self.buckets
                    .entry(bucket_of(p[0], p[1]))
                    .or_default()
                    .push(p);
                self.len += 1;
            }
        }
    }

    /// The points kept (bucket by bucket).
    pub fn points(&self) -> impl Iterator<Item = [f64; 2]> + '_ {
        self.buckets.values().flatten().copied()
    }

    /// How many points are kept.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the set is empty.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Distance from `q` to the nearest point, if one lies within `cap` m;
    /// infinite otherwise.
    pub fn nearest_within(&self, q: Vec2, cap: f64) -> f64 {
        if self.len == 0 || !q.is_finite() {
            return f64::INFINITY;
        }
        let (bx, by) = bucket_of(q.x, q.y);
        let reach = (cap / BUCKET_M).ceil() as i64;
        let mut best = f64::INFINITY;
        // Rings of buckets outward; after ring k every point not yet looked at
        // is at least k bucket sides away, so a nearer find ends the search.
        for k in 0..=reach {
            for i in -k..=k {
                for j in -k..=k {
                    if i.abs() != k && j.abs() != k {
                        continue;
                    }
                    if let Some(pts) = self.buckets.get(&(bx + i, by + j)) {
                        for p in pts {
                            let (dx, dy) = (p[0] - q.x, p[1] - q.y);
                            best = best.min(dx * dx + dy * dy);
                        }
                    }
                }
            }
            if best <= (k as f64 * BUCKET_M).powi(2) {
                break;
            }
        }
        let best = best.sqrt();
        if best <= cap { best } else { f64::INFINITY }
    }

    /// Minimum over `samples` of [`PointSet::nearest_within`].
    pub fn min_distance(&self, samples: &[Vec2], cap: f64) -> f64 {
        samples
            .iter()
            .map(|q| self.nearest_within(*q, cap))
            .fold(f64::INFINITY, f64::min)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_matches_brute_force_within_the_cap() {
        let pts: Vec<[f64; 2]> = (0..400)
            .map(|i| {
                let a = i as f64 * 0.37;
                [a.cos() * (i as f64), a.sin() * (i as f64) * 0.5]
            })
            .collect();
        let set = PointSet::from_points(pts.iter().copied());
        for k in 0..50 {
            let q = Vec2::new(k as f64 * 7.3 - 150.0, (k as f64 * 1.7).sin() * 90.0);
            let brute = pts
                .iter()
                .map(|p| (p[0] - q.x).hypot(p[1] - q.y))
                .fold(f64::INFINITY, f64::min);
            let got = set.nearest_within(q, 60.0);
            if brute <= 60.0 {
                // Points merged within one 1 m cell may move the answer by ≤ √2 m.
                assert!((got - brute).abs() <= 1.5, "{q:?}: {got} vs {brute}");
            } else {
                assert!(got.is_infinite() || got >= brute - 1.5, "{q:?}: {got}");
            }
        }
        assert!(
            PointSet::new()
                .nearest_within(Vec2::new(0.0, 0.0), 100.0)
                .is_infinite()
        );
    }
}
