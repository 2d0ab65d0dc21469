//! The shares checked against each other (one suite run, each share once, all of them)
//! and their results put back in the order of the single-machine run, with the names that
//! run gives their files.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::partial::{Partial, plain_name};
use super::{MergeError, damaged};
use crate::suite::{Partition, SceneResult, evidence_names};

/// Most missing partitions a refusal names one by one.
const MISSING_NAMED: usize = 10;

/// Checks that the partials are the shares of one suite run, each once and all of them;
/// returns the index into `loaded` of share K at K − 1.
pub(super) fn check_shares(loaded: &[Partial]) -> Result<Vec<usize>, MergeError> {
    let Some(first) = loaded.first() else {
        return Err(MergeError::NoPartials);
    };
    let a = &first.report;
    for p in loaded.iter().skip(1) {
        let b = &p.report;
        let fields: [(&'static str, String, String); 7] = [
            ("suite names", a.name.clone(), b.name.clone()),
            (
                "code revisions",
                a.git_revision.clone().unwrap_or_else(|| "unknown".into()),
                b.git_revision.clone().unwrap_or_else(|| "unknown".into()),
            ),
            (
                "bench versions",
                a.bench_version.clone(),
                b.bench_version.clone(),
            ),
            (
                "partition counts",
                first.share().count.to_string(),
                p.share().count.to_string(),
            ),
            (
                "discovered scene counts",
                a.discovered.to_string(),
                b.discovered.to_string(),
            ),
            ("seeds", format!("{:?}", a.seeds), format!("{:?}", b.seeds)),
            (
                "fault overrides",
                format!("{:?}", a.fault_overrides),
                format!("{:?}", b.fault_overrides),
            ),
        ];
        for (what, va, vb) in fields {
            if va != vb {
                return Err(MergeError::Mismatch {
                    a: first.summary.clone(),
                    b: p.summary.clone(),
                    what,
                    va,
                    vb,
                });
            }
        }
    }
    let count = first.share().count;
    let mut by_index: BTreeMap<usize, usize> = BTreeMap::new();
    for (i, p) in loaded.iter().enumerate() {
        let k = p.share().index;
        if let Some(&j) = by_index.get(&k) {
            return Err(MergeError::Duplicate {
                index: k,
                count,
                first: loaded[j].dir.clone(),
                second: p.dir.clone(),
            });
        }
        by_index.insert(k, i);
    }
    if by_index.len() < count {
        // Lazily: a count read from a damaged summary may be huge.
        let named: Vec<String> = (1..=count)
            .filter(|k| !by_index.contains_key(k))
            .take(MISSING_NAMED)
            .map(|k| k.to_string())
            .collect();
        let more = count - by_index.len() - named.len();
        let mut missing = named.join(", ");
        if more > 0 {
            missing.push_str(&format!(" and {more} more"));
        }
        let given = by_index
            .iter()
            .map(|(k, &i)| format!("{k} in {}", loaded[i].dir.display()))
            .collect::<Vec<_>>()
            .join(", ");
        return Err(MergeError::Incomplete {
            count,
            missing,
            given,
        });
    }
    Ok(by_index.into_values().collect())
}

/// Scenes of `discovered` that share `p` holds: those `i` with `i mod N + 1 == K`.
fn share_len(discovered: usize, p: Partition) -> usize {
    let first = p.index - 1;
    if first >= discovered {
        0
    } else {
        (discovered - first - 1) / p.count + 1
    }
}

/// The results of every share in the order of the single-machine run (scene `j` of share
/// `K` is scene `j·N + K − 1` of the sorted list; a scene's seeds stay together), each
/// with the index of its partial, and each result's evidence name in that run.
#[allow(clippy::type_complexity)]
pub(super) fn interleave(
    loaded: &[Partial],
    shares: &[usize],
) -> Result<(Vec<(SceneResult, usize)>, Vec<String>), MergeError> {
    let Some(first) = loaded.first() else {
        return Err(MergeError::NoPartials);
    };
    let discovered = first.report.discovered;
    let seeds = &first.report.seeds;
    let per_scene = seeds.len().max(1);
    // Every share's results cut into one group per scene.
    let mut groups: Vec<Vec<&[SceneResult]>> = Vec::with_capacity(shares.len());
    for &i in shares {
        let p = &loaded[i];
        let share = p.share();
        let scenes = share_len(discovered, share);
        let expected = scenes.checked_mul(per_scene);
        if expected != Some(p.report.results.len()) {
            return Err(damaged(
                &p.summary,
                format!(
                    "holds {} results, but share {}/{} of {discovered} scenes × {per_scene} \
                     run(s) each has {}",
                    p.report.results.len(),
                    share.index,
                    share.count,
                    expected.map_or_else(|| "too many".to_string(), |n| n.to_string())
                ),
            ));
        }
        let mut cut = Vec::with_capacity(scenes);
        for g in p.report.results.chunks(per_scene) {
            let path = g.first().map(|r| &r.path);
            let same = g.iter().all(|r| Some(&r.path) == path);
            let seeds_ok = if seeds.is_empty() {
                g.iter().all(|r| r.seed.is_none())
            } else {
                g.iter().map(|r| r.seed).eq(seeds.iter().map(|&s| Some(s)))
            };
            if !same || !seeds_ok {
                return Err(damaged(
                    &p.summary,
                    format!(
                        "the runs of {} are not one per seed of {seeds:?} in order",
                        path.map_or_else(String::new, |p| p.display().to_string())
                    ),
                ));
            }
            cut.push(g);
        }
        groups.push(cut);
    }
    let count = shares.len();
    let mut ordered: Vec<(&[SceneResult], usize)> = Vec::with_capacity(discovered);
    for i in 0..discovered {
        let (k, j) = (i % count, i / count);
        let g = groups.get(k).and_then(|g| g.get(j)).copied();
        let (Some(g), Some(&p)) = (g, shares.get(k)) else {
            return Err(MergeError::Inconsistent(format!(
                "scene {i} of {discovered} is in no share"
            )));
        };
        ordered.push((g, p));
    }
    // The single-machine run is sorted by path: shares of one scene list interleave
    // into a sorted list, anything else (shares of different lists, a mislabelled
    // partition) does not.
    for w in ordered.windows(2) {
        if let [(a, pa), (b, pb)] = w
            && let (Some(ra), Some(rb)) = (a.first(), b.first())
            && ra.path >= rb.path
        {
            return Err(MergeError::Inconsistent(format!(
                "{} (in {}) comes before {} (in {}), but a suite runs its scenes sorted: \
                 the partials are not shares of one scene list",
                ra.path.display(),
                loaded[*pa].dir.display(),
                rb.path.display(),
                loaded[*pb].dir.display()
            )));
        }
    }
    let paths: Vec<PathBuf> = ordered
        .iter()
        .filter_map(|(g, _)| g.first().map(|r| r.path.clone()))
        .collect();
    let mut results = Vec::with_capacity(ordered.len() * per_scene);
    let mut names = Vec::with_capacity(results.capacity());
    let mut seen: BTreeMap<String, PathBuf> = BTreeMap::new();
    for ((g, p), stem) in ordered.iter().zip(evidence_names(&paths)) {
        for r in g.iter() {
            let name = match r.seed {
                Some(seed) => format!("{stem}-seed{seed}"),
                None => stem.clone(),
            };
            if plain_name(Path::new(&name)).as_deref() != Some(name.as_str()) {
                return Err(MergeError::Inconsistent(format!(
                    "{}: {name:?} is not a file name for its evidence",
                    r.path.display()
                )));
            }
            if let Some(other) = seen.insert(name.clone(), r.path.clone()) {
                return Err(MergeError::Inconsistent(format!(
                    "{} and {} would both write the evidence {name}.mcap: rename one",
                    other.display(),
                    r.path.display()
                )));
            }
            results.push((r.clone(), *p));
            names.push(name);
        }
    }
    Ok((results, names))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shares_hold_every_nth_scene() {
        let p = |index, count| Partition { index, count };
        assert_eq!(share_len(5, p(1, 3)), 2);
        assert_eq!(share_len(5, p(2, 3)), 2);
        assert_eq!(share_len(5, p(3, 3)), 1);
        assert_eq!(share_len(2, p(3, 3)), 0);
        assert_eq!(share_len(0, p(1, 1)), 0);
        assert_eq!(share_len(usize::MAX, p(1, 1)), usize::MAX);
        for n in 1..6 {
            for d in 0..20 {
                let all: Vec<usize> = (0..d).collect();
                for k in 1..=n {
                    assert_eq!(share_len(d, p(k, n)), p(k, n).select(&all).len());
                }
            }
        }
    }
}
