//! Expansion: a checked [`Campaign`] → its runs, each a complete scene file (TOML
//! text, named and hashed) with the parameter values it was drawn with. Deterministic:
//! the same campaign file gives the same runs, byte for byte, on every machine, so a
//! partition's share is known without talking to the others.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, LogNormal, Normal};

use super::file::{Campaign, CampaignError, Level, MAX_RUNS, Source, number_value, round_to};
use super::template;
use super::{Binning, ParamAxis, ParamValue};

/// Random draws that may fail a constraint before the run is refused as unsatisfiable.
pub const MAX_REDRAWS: usize = 1000;

/// One expanded run.
#[derive(Debug, Clone)]
pub struct Run {
    /// Position in the campaign, 0-based.
    pub index: usize,
    /// `<campaign>-<index>`, zero-padded: the scene's and the evidence's file stem.
    pub name: String,
    /// The value of each parameter.
    pub params: BTreeMap<String, ParamValue>,
    /// The scene file's text.
    pub scene: String,
    /// SHA-256 of `scene`.
    pub sha256: String,
}

/// A campaign's runs and how its parameters are binned.
#[derive(Debug, Clone)]
pub struct Expansion {
    /// Every run, in index order.
    pub runs: Vec<Run>,
    /// The parameters as the statistics see them.
    pub axes: Vec<ParamAxis>,
    /// Grid points left out by the constraints.
    pub rejected: usize,
}

/// Refuses a campaign whose grid × samples exceeds [`MAX_RUNS`] (before any work).
pub fn check_size(c: &Campaign) -> Result<(), String> {
    let mut n = c.samples as f64;
    for p in &c.params {
        if let Source::Sweep(l) = &p.source {
            n *= l.len() as f64;
        }
    }
    if n > MAX_RUNS as f64 {
        return Err(format!(
            "the campaign expands to {n} runs (grid × samples), more than {MAX_RUNS}"
        ));
    }
    Ok(())
}

/// SplitMix64 of the campaign seed and a run index: each run's random stream and scene
/// seed depend on nothing but these two, so any share can be expanded alone.
fn mix(seed: u64, index: u64) -> u64 {
    let mut z = seed ^ index.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Scene keys that hold a file path relative to the scene file: rewritten so the
/// expanded scene (in another directory) still finds the file.
fn rewrite_paths(scene: &mut toml::Table, dir: &Path) {
    let fix = |v: &mut toml::Value| {
        if let toml::Value::String(s) = v {
            let p = Path::new(s.as_str());
            if p.is_relative() {
                let joined = dir.join(p);
                let abs = std::fs::canonicalize(&joined).unwrap_or(joined);
                *s = abs.display().to_string();
            }
        }
    };
    if let Some(v) = scene
        .get_mut("bench")
        .and_then(|b| b.get_mut("signing_key_file"))
    {
        fix(v);
    }
    if let Some(v) = scene.get_mut("sensor").and_then(|b| b.get_mut("profile")) {
        fix(v);
    }
    if let Some(v) = scene.get_mut("terrain").and_then(|b| b.get_mut("file")) {
        fix(v);
    }
    if let Some(toml::Value::Array(obs)) = scene.get_mut("obstacles") {
        for o in obs {
            if let Some(v) = o.get_mut("mesh").and_then(|m| m.get_mut("file")) {
                fix(v);
            }
        }
    }
}

/// A campaign with its parameters split into sweeps and draws, made once for all runs.
struct Prepared<'a> {
    c: &'a Campaign,
    sweeps: Vec<usize>,
    draws: Vec<usize>,
}

impl<'a> Prepared<'a> {
    fn new(c: &'a Campaign) -> Self {
        let (sweeps, draws) =
            (0..c.params.len()).partition(|&i| matches!(c.params[i].source, Source::Sweep(_)));
        Prepared { c, sweeps, draws }
    }

    /// The grid points, first sweep slowest: each a level index per sweep.
    fn grid(&self) -> Vec<Vec<usize>> {
        let sizes: Vec<usize> = self
            .sweeps
            .iter()
            .map(|&i| match &self.c.params[i].source {
                Source::Sweep(l) => l.len(),
                _ => 1,
            })
            .collect();
        let total: usize = sizes.iter().product();
        let mut out = Vec::with_capacity(total);
        let mut idx = vec![0usize; sizes.len()];
        for _ in 0..total {
            out.push(idx.clone());
            for k in (0..idx.len()).rev() {
                idx[k] += 1;
                if idx[k] < sizes[k] {
                    break;
                }
                idx[k] = 0;
            }
        }
        out
    }

    /// Draws one value of a random parameter.
    fn draw(&self, p: usize, rng: &mut ChaCha8Rng) -> Level {
        // Six significant digits: a drawn 7.607952203152088 m reads 7.60795 m in the
        // scene, the file name and the report, and flies the same.
        let number = |x: f64| {
            let x = round_to(x, 6);
            Level {
                number: Some(x),
                value: number_value(x),
                label: ParamValue::Number(x),
            }
        };
        match &self.c.params[p].source {
            Source::Uniform(lo, hi) => number(lo + (hi - lo) * rng.random::<f64>()),
            Source::Normal(m, s) => match Normal::new(*m, *s) {
                Ok(d) => number(d.sample(rng)),
                Err(_) => number(*m),
            },
            Source::LogNormal(m, s) => match LogNormal::new(*m, *s) {
                Ok(d) => number(d.sample(rng)),
                Err(_) => number(m.exp()),
            },
            Source::Choice(levels, weights) => {
                let total: f64 = weights.iter().sum();
                let mut u = rng.random::<f64>() * total;
                let mut pick = levels.len() - 1;
                for (k, w) in weights.iter().enumerate() {
                    if u < *w {
                        pick = k;
                        break;
                    }
                    u -= w;
                }
                levels[pick].clone()
            }
            Source::Sweep(l) => l[0].clone(),
        }
    }
}

/// Expands a campaign into its runs (every scene rendered and hashed, not yet checked
/// by the scene loader: see [`check_scenes`]).
pub fn expand(c: &Campaign) -> Result<Expansion, CampaignError> {
    let prep = Prepared::new(c);
    let grid = prep.grid();
    let n_params = c.params.len();
    let width = ((grid.len() * c.samples).max(1) as f64).log10().floor() as usize + 1;
    let width = width.max(4);
    let mut chosen: Vec<Vec<Level>> = Vec::with_capacity(grid.len() * c.samples);
    let mut rejected = 0usize;
    let mut levels: Vec<Level> = Vec::with_capacity(n_params);
    let placeholder = Level {
        number: None,
        value: toml::Value::Boolean(false),
        label: ParamValue::Text(String::new()),
    };
    let mut candidate = 0u64;
    for point in &grid {
        for _ in 0..c.samples {
            // The stream of this candidate alone (see `mix`).
            let stream = candidate;
            candidate += 1;
            let mut rng = ChaCha8Rng::seed_from_u64(mix(c.seed, stream));
            levels.clear();
            levels.resize(n_params, placeholder.clone());
            for (k, &p) in prep.sweeps.iter().enumerate() {
                if let Source::Sweep(l) = &c.params[p].source {
                    levels[p] = l[point[k]].clone();
                }
            }
            let mut accepted = false;
            for _ in 0..MAX_REDRAWS {
                for &p in &prep.draws {
                    levels[p] = prep.draw(p, &mut rng);
                }
                let numbers: Vec<f64> = levels
                    .iter()
                    .map(|l| l.number.unwrap_or(f64::NAN))
                    .collect();
                let mut ok = true;
                for con in &c.constraints {
                    match con.item.eval(&numbers) {
                        Ok(x) if x != 0.0 => {}
                        Ok(_) => {
                            ok = false;
                            break;
                        }
                        Err(why) => {
                            return Err(CampaignError::at(
                                &c.path,
                                &c.text,
                                con.span.clone(),
                                format!("constraint at {}: {why}", describe(c, &levels)),
                            ));
                        }
                    }
                }
                if ok {
                    accepted = true;
                    break;
                }
                if prep.draws.is_empty() {
                    break;
                }
            }
            if !accepted {
                if prep.draws.is_empty() {
                    rejected += 1;
                    continue;
                }
                let span = c.constraints.first().map_or(0..0, |k| k.span.clone());
                return Err(CampaignError::at(
                    &c.path,
                    &c.text,
                    span,
                    format!(
                        "the constraints rejected {MAX_REDRAWS} draws in a row at {}: they \
                         (nearly) never hold",
                        describe(c, &levels)
                    ),
                ));
            }
            chosen.push(levels.clone());
        }
    }
    // The draws above are sequential (cheap); rendering and hashing the scenes is
    // most of the work and each run's needs only its levels and index: spread it
    // over the cores, in order.
    let runs = render_all(&prep, &chosen, width)?;
    let axes = axes(c, &runs);
    Ok(Expansion {
        runs,
        axes,
        rejected,
    })
}

/// Renders the chosen runs' scenes on all cores, keeping their order (the first
/// error, by run index, is the one reported).
fn render_all(
    prep: &Prepared<'_>,
    chosen: &[Vec<Level>],
    width: usize,
) -> Result<Vec<Run>, CampaignError> {
    let c = prep.c;
    let one = |index: usize, levels: &[Level]| -> Result<Run, CampaignError> {
        let name = format!("{}-{index:0width$}", c.name);
        let scene = render_scene(prep, levels, &name, index)?;
        let sha256 = crate::evidence::sha256_hex(scene.as_bytes());
        let params = c
            .params
            .iter()
            .zip(levels)
            .map(|(p, l)| (p.name.clone(), l.label.clone()))
            .collect();
        Ok(Run {
            index,
            name,
            params,
            scene,
            sha256,
        })
    };
    on_all_cores(chosen, 256, |i, levels| one(i, levels))
        .ok_or_else(|| {
            CampaignError::at(
                &c.path,
                &c.text,
                0..0,
                "internal: a rendering thread panicked".into(),
            )
        })?
        .into_iter()
        .collect()
}

/// `f(i, item)` for every item, on all cores in chunks of at least `min_chunk` items
/// (a thread costs more than a few cheap items), the results in item order; `None`
/// when a thread panicked, so no caller can take a missing chunk for a clean one.
fn on_all_cores<T: Sync, R: Send>(
    items: &[T],
    min_chunk: usize,
    f: impl Fn(usize, &T) -> R + Sync,
) -> Option<Vec<R>> {
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(items.len().div_ceil(min_chunk.max(1)).max(1));
    let chunk = items.len().div_ceil(threads).max(1);
    let f = &f;
    std::thread::scope(|s| {
        let handles: Vec<_> = items
            .chunks(chunk)
            .enumerate()
            .map(|(k, part)| {
                s.spawn(move || {
                    part.iter()
                        .enumerate()
                        .map(|(j, item)| f(k * chunk + j, item))
                        .collect::<Vec<R>>()
                })
            })
            .collect();
        let mut out = Vec::with_capacity(items.len());
        for h in handles {
            out.extend(h.join().ok()?);
        }
        Some(out)
    })
}

/// `name = value, …` of a run, for errors.
fn describe(c: &Campaign, levels: &[Level]) -> String {
    c.params
        .iter()
        .zip(levels)
        .map(|(p, l)| format!("{} = {}", p.name, l.label))
        .collect::<Vec<_>>()
        .join(", ")
}

fn render_scene(
    prep: &Prepared<'_>,
    levels: &[Level],
    name: &str,
    index: usize,
) -> Result<String, CampaignError> {
    let c = prep.c;
    let refs: Vec<&Level> = levels.iter().collect();
    let numbers: Vec<f64> = levels
        .iter()
        .map(|l| l.number.unwrap_or(f64::NAN))
        .collect();
    let at = |span: std::ops::Range<usize>, m: String| {
        CampaignError::at(
            &c.path,
            &c.text,
            span,
            format!("{m} (run {name}: {})", describe(c, levels)),
        )
    };
    let mut scene = match template::render(&c.template, &refs, &numbers) {
        Ok(toml::Value::Table(t)) => t,
        Ok(_) => return Err(at(0..0, "base scene is not a table".into())),
        Err(m) => return Err(at(0..0, format!("base scene: {m}"))),
    };
    let has_seed = c.sets.iter().any(|r| r.key == "seed");
    for r in &c.sets {
        let located = |m: String| at(r.span.clone(), format!("set `{}`: {m}", r.key));
        let v = template::render(&r.value, &refs, &numbers).map_err(located)?;
        super::path::set(&mut scene, &r.steps, v).map_err(located)?;
    }
    scene.insert("name".into(), toml::Value::String(name.to_string()));
    let base_desc = scene
        .get("description")
        .and_then(|d| d.as_str())
        .unwrap_or_default()
        .to_string();
    let params = describe(c, levels);
    scene.insert(
        "description".into(),
        toml::Value::String(if base_desc.is_empty() {
            format!("campaign {} run {index}: {params}", c.name)
        } else {
            format!("campaign {} run {index}: {params} — {base_desc}", c.name)
        }),
    );
    if !has_seed {
        // 53 bits: a TOML integer, and exact in every JSON reader.
        let seed = mix(c.seed ^ 0x5EED, index as u64) >> 11;
        scene.insert("seed".into(), toml::Value::Integer(seed as i64));
    }
    rewrite_paths(&mut scene, &c.scene_dir);
    let body = toml::to_string(&scene).map_err(|e| at(0..0, format!("writing the scene: {e}")))?;
    Ok(format!(
        "# Expanded by `skybench campaign expand` from {} (campaign {}, sha256 {}).\n# {params}\n{body}",
        c.path.display(),
        c.name,
        &c.sha256[..16]
    ))
}

/// The parameters' bins: sweeps and choices by value, drawn numbers in equal-width bins
/// over the whole expansion's range (never one share's).
fn axes(c: &Campaign, runs: &[Run]) -> Vec<ParamAxis> {
    c.params
        .iter()
        .map(|p| {
            let binning = match &p.source {
                Source::Sweep(l) | Source::Choice(l, _) => Binning::Values {
                    values: l.iter().map(|l| l.label.clone()).collect(),
                },
                Source::Uniform(lo, hi) => Binning::Edges {
                    // The distribution's own range, so the bins read -20, -10, 0, …
                    edges: (0..=p.bins)
                        .map(|k| round_to(lo + (hi - lo) * f64::from(k) / f64::from(p.bins), 9))
                        .collect(),
                },
                _ => {
                    let xs = runs
                        .iter()
                        .filter_map(|r| r.params.get(&p.name).and_then(ParamValue::as_number));
                    let (lo, hi) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                        (a.min(x), b.max(x))
                    });
                    if !lo.is_finite() {
                        Binning::Edges {
                            edges: vec![0.0, 1.0],
                        }
                    } else if hi <= lo {
                        Binning::Edges {
                            edges: vec![lo, lo],
                        }
                    } else {
                        let n = p.bins as usize;
                        let edges = (0..=n)
                            .map(|k| {
                                if k == n {
                                    hi
                                } else {
                                    lo + (hi - lo) * k as f64 / n as f64
                                }
                            })
                            .collect();
                        Binning::Edges { edges }
                    }
                }
            };
            ParamAxis {
                name: p.name.clone(),
                unit: p.unit.clone(),
                binning,
            }
        })
        .collect()
}

/// Checks every run's scene with the scene loader `run` uses (on all cores): the first
/// that does not check is the error, naming the run and its parameters.
pub fn check_scenes(c: &Campaign, runs: &[Run]) -> Result<(), CampaignError> {
    let errors = on_all_cores(runs, 1, |_, r| {
        skybench::scene::load_str(&r.scene, &r.name, &c.scene_dir).err()
    });
    let Some(errors) = errors else {
        return Err(CampaignError::at(
            &c.path,
            &c.text,
            0..0,
            "internal: a scene-checking thread panicked".into(),
        ));
    };
    match runs.iter().zip(errors).find_map(|(r, e)| e.map(|e| (r, e))) {
        None => Ok(()),
        Some((r, e)) => Err(CampaignError::Run {
            campaign: c.path.display().to_string(),
            name: r.name.clone(),
            params: super::params_text(&r.params),
            error: Box::new(e),
        }),
    }
}

/// Writes the runs' scenes into `dir` (`<name>.toml`, each complete under its name or
/// absent: see [`crate::output::write_many_atomic`]), returning the paths in run order.
pub fn write_scenes(runs: &[&Run], dir: &Path) -> Result<Vec<PathBuf>, crate::output::OutputError> {
    std::fs::create_dir_all(dir).map_err(|source| crate::output::OutputError::Io {
        path: dir.to_path_buf(),
        what: "cannot create the directory",
        source,
    })?;
    let files: Vec<(PathBuf, &[u8])> = runs
        .iter()
        .map(|r| (dir.join(format!("{}.toml", r.name)), r.scene.as_bytes()))
        .collect();
    crate::output::write_many_atomic(dir, &files)?;
    Ok(files.into_iter().map(|(p, _)| p).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped(name: &str) -> Campaign {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../campaigns")
            .join(name);
        match super::super::file::load_file(&path) {
            Ok(c) => c,
            Err(e) => panic!("{}", skybench::error_chain(&e)),
        }
    }

    /// Every shipped campaign expands, and every scene it expands to checks.
    #[test]
    fn shipped_campaigns_expand_into_scenes_that_check() {
        for (file, runs) in [
            ("wires.toml", 54),
            ("towers.toml", 32),
            ("wind.toml", 33),
            ("movers.toml", 24),
        ] {
            let c = shipped(file);
            let exp = expand(&c).unwrap_or_else(|e| panic!("{}", skybench::error_chain(&e)));
            assert_eq!(exp.runs.len(), runs, "{file}");
            if let Err(e) = check_scenes(&c, &exp.runs) {
                panic!("{}", skybench::error_chain(&e));
            }
        }
    }

    /// The same file expands to the same bytes; another seed draws other values.
    #[test]
    fn expansion_is_deterministic_and_seeded() {
        let c = shipped("towers.toml");
        let a = expand(&c).ok().map(|e| e.runs).unwrap_or_default();
        let b = expand(&c).ok().map(|e| e.runs).unwrap_or_default();
        assert!(!a.is_empty());
        assert!(
            a.iter()
                .zip(&b)
                .all(|(x, y)| x.scene == y.scene && x.sha256 == y.sha256)
        );
        let mut other = c.clone();
        other.seed += 1;
        let d = expand(&other).ok().map(|e| e.runs).unwrap_or_default();
        assert!(a.iter().zip(&d).any(|(x, y)| x.params != y.params));
        // Runs are named in order and their scenes carry their names.
        assert_eq!(a[7].name, "towers-0007");
        assert!(
            a[7].scene.contains("name = \"towers-0007\""),
            "{}",
            a[7].scene
        );
    }
}
