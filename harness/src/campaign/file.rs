//! The campaign file (`campaigns/*.toml`): its TOML surface ([`RawCampaign`], whose
//! JSON Schema `skybench campaign schema` prints) and the checked [`Campaign`] the
//! expansion reads. Every error names `file:line:col` and quotes the line, as the
//! scene loader's do. The format is documented in `docs/campaigns.md`.

use std::collections::BTreeMap;
use std::ops::Range;
use std::path::{Path, PathBuf};

use schemars::JsonSchema;
use serde::Deserialize;
use skybench::scene::{SceneError, Sp};

use super::expr::Expr;
use super::path::Step;
use super::template::Compiled;

/// Most runs one campaign may expand to: a typo (`grid = [1, 1e6, 1]`) must be refused
/// before it writes a million scene files.
pub const MAX_RUNS: usize = 1_000_000;
/// Most bins of a randomly drawn parameter.
pub const MAX_BINS: u32 = 100;
/// Default bins of a randomly drawn parameter.
pub const DEFAULT_BINS: u32 = 5;

/// An encounter campaign: a base scene (a file or an inline `[scene]` table) and the
/// parameters varied over it.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawCampaign {
    /// Short identifier: names the runs (`<name>-00042`) and the reports.
    pub name: Sp<String>,
    /// Free text shown in the report. Default "".
    pub description: Option<String>,
    /// The base scene file, relative to the campaign file. Exactly one of `base` and `scene`.
    pub base: Option<Sp<String>>,
    /// The base scene written inline, as a scene file's tables (strings may hold `${…}`).
    #[schemars(with = "Option<serde_json::Map<String, serde_json::Value>>")]
    pub scene: Option<Sp<toml::Table>>,
    /// Seed of every random draw, and of each run's scene seed. Default 0.
    pub seed: Option<u64>,
    /// Runs per grid point, each with its own random draws and scene seed. Default 1.
    pub samples: Option<Sp<u64>>,
    /// The varied parameters, in order (the grid's first parameter varies slowest).
    #[serde(default)]
    pub param: Vec<Sp<RawParam>>,
    /// Expressions every run must satisfy (non-zero); grid points that fail are left
    /// out, random draws that fail are drawn again.
    #[serde(default)]
    pub constraints: Vec<Sp<String>>,
    /// Values set in every run's scene: key = a path into the scene
    /// (`sensor.rate_hz`, `obstacles.tower.position_m`, `obstacles[0].wire.diameter_m`),
    /// value = any TOML value whose strings may hold `${expression}`.
    #[serde(default)]
    #[schemars(with = "BTreeMap<String, serde_json::Value>")]
    pub set: BTreeMap<String, Sp<toml::Value>>,
    /// Which pictures to draw besides P(pass) against each parameter.
    pub plots: Option<RawPlots>,
    /// What the campaign as a whole must show for `campaign run` to exit 0. Without
    /// it, any failed run makes the exit code 1, as in a suite.
    pub expect: Option<RawCampaignExpect>,
}

/// The campaign's pass criteria, on its statistics rather than on each run.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawCampaignExpect {
    /// Least P(pass) over all scored runs, 0–1 (the point estimate).
    pub p_pass_min: Option<Sp<f64>>,
    /// Least P(pass | feasible), sensor-limited failures left out, 0–1.
    pub p_pass_feasible_min: Option<Sp<f64>>,
    /// Least lower bound of P(pass)'s Wilson 95 % interval, 0–1: "P(pass) ≥ x with 95 %
    /// confidence".
    pub p_pass_lower_bound_min: Option<Sp<f64>>,
}

/// Checked campaign criteria (each 0–1, `None`: not asked).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CampaignExpect {
    /// Least P(pass).
    pub p_pass_min: Option<f64>,
    /// Least P(pass | feasible).
    pub p_pass_feasible_min: Option<f64>,
    /// Least Wilson lower bound of P(pass).
    pub p_pass_lower_bound_min: Option<f64>,
}

/// Pictures of a campaign besides P(pass) against each parameter.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawPlots {
    /// Heat maps of P(pass), each `[x parameter, y parameter]`. Default: the first two
    /// parameters, if there are two.
    pub heat_maps: Option<Vec<Sp<[String; 2]>>>,
}

/// One varied parameter: exactly one of `values`, `grid` (swept), `uniform`, `normal`,
/// `lognormal`, `choice` (drawn).
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawParam {
    /// Name used in expressions and reports: letters, digits, `_`.
    pub name: Sp<String>,
    /// Unit or short note for the plots' axes (`m`, `mm`, `deg`). Default "".
    pub unit: Option<String>,
    /// Swept: these values, in order (numbers or strings).
    #[schemars(with = "Option<Vec<serde_json::Value>>")]
    pub values: Option<Sp<Vec<toml::Value>>>,
    /// Bin names for `values` or `choice`, one per value (e.g. `["left", "right"]` for
    /// `values = [-1, 1]`): expressions see the value, reports the label.
    pub labels: Option<Sp<Vec<String>>>,
    /// Swept: `[start, stop, step]`, stop included when the steps reach it.
    pub grid: Option<Sp<[f64; 3]>>,
    /// Drawn uniformly in `[low, high)`.
    pub uniform: Option<Sp<[f64; 2]>>,
    /// Drawn from a normal distribution `[mean, standard deviation]`.
    pub normal: Option<Sp<[f64; 2]>>,
    /// Drawn from a log-normal distribution `[μ, σ]` of the logarithm.
    pub lognormal: Option<Sp<[f64; 2]>>,
    /// Drawn from these values (numbers or strings), equally likely or by `weights`.
    #[schemars(with = "Option<Vec<serde_json::Value>>")]
    pub choice: Option<Sp<Vec<toml::Value>>>,
    /// Relative weights of `choice`, one per value, ≥ 0, not all 0.
    pub weights: Option<Sp<Vec<f64>>>,
    /// Bins of a drawn number in the statistics (equal width between the smallest and
    /// largest draw). Default 5.
    pub bins: Option<Sp<u32>>,
}

/// A value a parameter takes: what expressions see, what the scene gets for a bare
/// `${name}`, and what the reports call it.
#[derive(Debug, Clone, PartialEq)]
pub struct Level {
    /// The number expressions see (`None` for a text value without one).
    pub number: Option<f64>,
    /// What `"${name}"` puts into the scene.
    pub value: toml::Value,
    /// The report's name of the value (its label, or the value itself).
    pub label: super::ParamValue,
}

/// How a parameter gets its values.
#[derive(Debug, Clone, PartialEq)]
pub enum Source {
    /// Swept over these levels (a grid axis).
    Sweep(Vec<Level>),
    /// Drawn uniformly in [low, high).
    Uniform(f64, f64),
    /// Drawn from N(mean, sd²).
    Normal(f64, f64),
    /// Drawn as exp(N(μ, σ²)).
    LogNormal(f64, f64),
    /// Drawn from levels with weights.
    Choice(Vec<Level>, Vec<f64>),
}

/// A checked parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct Param {
    /// Its name.
    pub name: String,
    /// Unit for axes.
    pub unit: String,
    /// Its values.
    pub source: Source,
    /// Bins of a drawn number.
    pub bins: u32,
}

/// A `${…}` template or a constraint, compiled, with where it was written.
#[derive(Debug, Clone)]
pub struct Located<T> {
    /// The compiled thing.
    pub item: T,
    /// Byte span in the campaign file.
    pub span: Range<usize>,
}

/// One `[set]` entry: where in the scene, and the value with its `${…}` compiled.
#[derive(Debug, Clone)]
pub struct SetRule {
    /// The key as written (`obstacles.tower.position_m`).
    pub key: String,
    /// The key as a path into the scene.
    pub steps: Vec<Step>,
    /// The value.
    pub value: Compiled,
    /// Byte span of the value in the campaign file.
    pub span: Range<usize>,
}

/// A checked campaign: everything the expansion needs, and the texts to locate errors in.
#[derive(Debug, Clone)]
pub struct Campaign {
    /// The name.
    pub name: String,
    /// The description.
    pub description: String,
    /// The campaign file.
    pub path: PathBuf,
    /// Its text (errors quote it).
    pub text: String,
    /// The base scene (from `base` or `scene`) with its `${…}` compiled.
    pub template: Compiled,
    /// Directory the scene's relative file paths (meshes, terrain, profile) resolve in.
    pub scene_dir: PathBuf,
    /// Seed of the draws.
    pub seed: u64,
    /// Runs per grid point.
    pub samples: usize,
    /// Parameters, in order.
    pub params: Vec<Param>,
    /// Constraints.
    pub constraints: Vec<Located<Expr>>,
    /// The `set` table, in key order.
    pub sets: Vec<SetRule>,
    /// Heat maps to draw, as parameter name pairs.
    pub heat_maps: Vec<(String, String)>,
    /// The campaign's own pass criteria, if any.
    pub expect: Option<CampaignExpect>,
    /// SHA-256 of the campaign file and its base scene file: partial results with
    /// another hash are not the same campaign and are refused by the merge.
    pub sha256: String,
}

/// Errors of a campaign file.
#[derive(Debug, thiserror::Error)]
pub enum CampaignError {
    /// The campaign or base scene file could not be read.
    #[error("{path}: {error}", path = .path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        error: String,
    },
    /// Something at a place in the campaign (or base scene) file.
    #[error(transparent)]
    At(Box<SceneError>),
    /// One run's scene does not check: which run, its parameters and the scene error.
    #[error("{campaign}: run {name} ({params}): the expanded scene does not check: {error}")]
    Run {
        /// The campaign file.
        campaign: String,
        /// Run name.
        name: String,
        /// `name = value` of each parameter.
        params: String,
        /// The scene loader's error.
        error: Box<SceneError>,
    },
}

impl CampaignError {
    /// A located error in `text` (the file `origin`).
    pub fn at(origin: &Path, text: &str, span: Range<usize>, message: String) -> Self {
        CampaignError::At(Box::new(SceneError::at(
            &origin.display().to_string(),
            text,
            span,
            message,
        )))
    }
}

/// Reads and checks a campaign file (and its base scene).
pub fn load_file(path: &Path) -> Result<Campaign, CampaignError> {
    let read = |p: &Path| {
        skybench::input_file::read(p, skybench::input_file::InputKind::Scene)
            .map_err(|e| CampaignError::Read {
                path: p.to_path_buf(),
                error: e.to_string(),
            })
            .and_then(|bytes| {
                String::from_utf8(bytes).map_err(|e| CampaignError::Read {
                    path: p.to_path_buf(),
                    error: format!(
                        "not UTF-8 text (byte offset {}): a campaign is a UTF-8 TOML file",
                        e.utf8_error().valid_up_to()
                    ),
                })
            })
    };
    let text = read(path)?;
    let dir = parent_dir(path);
    let raw: RawCampaign = toml::from_str(&text).map_err(|e| {
        CampaignError::at(
            path,
            &text,
            e.span().unwrap_or(0..0),
            e.message().trim_end().to_string(),
        )
    })?;
    let err = |span: Range<usize>, message: String| CampaignError::at(path, &text, span, message);

    let (table, template_span, scene_dir, base_text) = match (&raw.base, &raw.scene) {
        (Some(base), None) => {
            let file = dir.join(base.v());
            let base_text = read(&file).map_err(|e| err(base.span(), e.to_string()))?;
            let table: toml::Table = toml::from_str(&base_text).map_err(|e| {
                CampaignError::at(
                    &file,
                    &base_text,
                    e.span().unwrap_or(0..0),
                    e.message().trim_end().to_string(),
                )
            })?;
            let scene_dir = parent_dir(&file);
            (table, base.span(), scene_dir, base_text)
        }
        (None, Some(scene)) => (scene.v().clone(), scene.span(), dir.clone(), String::new()),
        (Some(b), Some(_)) => {
            return Err(err(
                b.span(),
                "give the base scene as `base = \"file\"` or as a `[scene]` table, not both".into(),
            ));
        }
        (None, None) => {
            return Err(err(
                raw.name.span(),
                "no base scene: add `base = \"scene.toml\"` (relative to this file) or a \
                 `[scene]` table"
                    .into(),
            ));
        }
    };

    let params = check_params(&raw, &err)?;
    let names: Vec<&str> = params.iter().map(|p| p.name.as_str()).collect();
    let var = |n: &str| names.iter().position(|k| *k == n);
    let mut constraints = Vec::new();
    for c in &raw.constraints {
        let e = Expr::parse(c.v(), &var, &names)
            .map_err(|e| err(c.span(), format!("constraint: {e}")))?;
        constraints.push(Located {
            item: e,
            span: c.span(),
        });
    }
    // Every template compiled now: a typo is an error of the file, not of run 17.
    let mut sets = Vec::new();
    for (key, value) in &raw.set {
        let located = |why: String| err(value.span(), format!("set `{key}`: {why}"));
        sets.push(SetRule {
            key: key.clone(),
            steps: super::path::parse(key).map_err(located)?,
            value: super::template::compile(value.v(), &names).map_err(located)?,
            span: value.span(),
        });
    }
    let template = super::template::compile(&toml::Value::Table(table), &names).map_err(|why| {
        let what = if raw.scene.is_some() {
            "[scene]"
        } else {
            "base scene"
        };
        err(template_span, format!("{what}: {why}"))
    })?;
    let heat_maps = match raw.plots.as_ref().and_then(|p| p.heat_maps.as_ref()) {
        Some(list) => {
            let mut out = Vec::new();
            for pair in list {
                let [x, y] = pair.v();
                for n in [x, y] {
                    if !names.contains(&n.as_str()) {
                        return Err(err(
                            pair.span(),
                            format!(
                                "plots.heat_maps: `{n}` is not a parameter (parameters: {})",
                                names.join(", ")
                            ),
                        ));
                    }
                }
                if x == y {
                    return Err(err(
                        pair.span(),
                        "plots.heat_maps: a heat map needs two different parameters".into(),
                    ));
                }
                out.push((x.clone(), y.clone()));
            }
            out
        }
        None if params.len() >= 2 => vec![(params[0].name.clone(), params[1].name.clone())],
        None => Vec::new(),
    };
    let samples = match &raw.samples {
        Some(s) if *s.v() == 0 || *s.v() as usize > MAX_RUNS => {
            return Err(err(
                s.span(),
                format!("samples must be within 1–{MAX_RUNS}, got {}", s.v()),
            ));
        }
        Some(s) => *s.v() as usize,
        None => 1,
    };
    let name = raw.name.v().clone();
    if name.is_empty()
        || !name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
    {
        return Err(err(
            raw.name.span(),
            format!("name must be letters, digits, `-` and `_` (it names files), got {name:?}"),
        ));
    }
    let expect = match &raw.expect {
        None => None,
        Some(e) => {
            let mut out = CampaignExpect::default();
            for (slot, v, key) in [
                (&mut out.p_pass_min, &e.p_pass_min, "p_pass_min"),
                (
                    &mut out.p_pass_feasible_min,
                    &e.p_pass_feasible_min,
                    "p_pass_feasible_min",
                ),
                (
                    &mut out.p_pass_lower_bound_min,
                    &e.p_pass_lower_bound_min,
                    "p_pass_lower_bound_min",
                ),
            ] {
                if let Some(v) = v {
                    if !(0.0..=1.0).contains(v.v()) {
                        return Err(err(
                            v.span(),
                            format!("expect.{key} is a probability, 0–1, got {}", v.v()),
                        ));
                    }
                    *slot = Some(*v.v());
                }
            }
            Some(out)
        }
    };
    let mut hasher = <sha2::Sha256 as sha2::Digest>::new();
    sha2::Digest::update(&mut hasher, b"skybench-campaign-v1\n");
    sha2::Digest::update(&mut hasher, text.as_bytes());
    sha2::Digest::update(&mut hasher, b"\0");
    sha2::Digest::update(&mut hasher, base_text.as_bytes());
    let sha256: String = sha2::Digest::finalize(hasher)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    let campaign = Campaign {
        name,
        description: raw.description.clone().unwrap_or_default(),
        path: path.to_path_buf(),
        text: text.clone(),
        template,
        scene_dir,
        seed: raw.seed.unwrap_or(0),
        samples,
        params,
        constraints,
        sets,
        heat_maps,
        expect,
        sha256,
    };
    super::expand::check_size(&campaign).map_err(|why| err(raw.name.span(), why))?;
    Ok(campaign)
}

fn parent_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

type ErrAt<'a> = dyn Fn(Range<usize>, String) -> CampaignError + 'a;

fn check_params(raw: &RawCampaign, err: &ErrAt<'_>) -> Result<Vec<Param>, CampaignError> {
    let mut out: Vec<Param> = Vec::new();
    for p in &raw.param {
        let p = p.v();
        let name = p.name.v();
        let valid = name
            .chars()
            .next()
            .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
            && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
        if !valid || matches!(name.as_str(), "pi" | "PI" | "true" | "false") {
            return Err(err(
                p.name.span(),
                format!(
                    "parameter name must be a letter or `_` then letters, digits, `_` (and not \
                     pi, true, false), got {name:?}"
                ),
            ));
        }
        if out.iter().any(|q| &q.name == name) {
            return Err(err(
                p.name.span(),
                format!("parameter `{name}` given twice"),
            ));
        }
        let given: Vec<(&str, Range<usize>)> = [
            p.values.as_ref().map(|v| ("values", v.span())),
            p.grid.as_ref().map(|v| ("grid", v.span())),
            p.uniform.as_ref().map(|v| ("uniform", v.span())),
            p.normal.as_ref().map(|v| ("normal", v.span())),
            p.lognormal.as_ref().map(|v| ("lognormal", v.span())),
            p.choice.as_ref().map(|v| ("choice", v.span())),
        ]
        .into_iter()
        .flatten()
        .collect();
        if given.len() != 1 {
            let span = given.get(1).map_or(p.name.span(), |g| g.1.clone());
            return Err(err(
                span,
                format!(
                    "parameter `{name}`: give exactly one of values, grid, uniform, normal, \
                     lognormal, choice (got {})",
                    if given.is_empty() {
                        "none".to_string()
                    } else {
                        given.iter().map(|g| g.0).collect::<Vec<_>>().join(", ")
                    }
                ),
            ));
        }
        let finite = |xs: &[f64], span: Range<usize>| {
            if xs.iter().all(|x| x.is_finite()) {
                Ok(())
            } else {
                Err(err(
                    span,
                    format!("parameter `{name}`: every number must be finite"),
                ))
            }
        };
        let labels = p.labels.as_ref();
        let source = if let Some(v) = &p.values {
            Source::Sweep(levels(name, v, labels, err)?)
        } else if let Some(g) = &p.grid {
            let [start, stop, step] = *g.v();
            finite(&[start, stop, step], g.span())?;
            if step <= 0.0 || stop < start {
                return Err(err(
                    g.span(),
                    format!(
                        "parameter `{name}`: grid = [start, stop, step] needs step > 0 and \
                         stop ≥ start, got [{start}, {stop}, {step}]"
                    ),
                ));
            }
            let n = ((stop - start) / step + 1e-9).floor() + 1.0;
            if n > MAX_RUNS as f64 {
                return Err(err(
                    g.span(),
                    format!("parameter `{name}`: grid has {n} values, more than {MAX_RUNS}"),
                ));
            }
            if labels.is_some() {
                return Err(err(
                    labels.map_or(g.span(), |l| l.span()),
                    format!("parameter `{name}`: labels go with values or choice, not grid"),
                ));
            }
            let levels = (0..n as usize)
                .map(|k| {
                    // start + k·step, rounded to 12 significant digits so 0.1-steps read
                    // 0.3, not 0.30000000000000004, in file names and reports.
                    let x = round_to(start + k as f64 * step, 12);
                    number_level(x)
                })
                .collect();
            Source::Sweep(levels)
        } else if let Some(u) = &p.uniform {
            let [lo, hi] = *u.v();
            finite(&[lo, hi], u.span())?;
            if hi <= lo {
                return Err(err(
                    u.span(),
                    format!("parameter `{name}`: uniform = [low, high] needs high > low"),
                ));
            }
            Source::Uniform(lo, hi)
        } else if let Some(nm) = &p.normal {
            let [mean, sd] = *nm.v();
            finite(&[mean, sd], nm.span())?;
            if sd <= 0.0 {
                return Err(err(
                    nm.span(),
                    format!("parameter `{name}`: normal = [mean, sd] needs sd > 0"),
                ));
            }
            Source::Normal(mean, sd)
        } else if let Some(ln) = &p.lognormal {
            let [mu, sigma] = *ln.v();
            finite(&[mu, sigma], ln.span())?;
            if sigma <= 0.0 {
                return Err(err(
                    ln.span(),
                    format!("parameter `{name}`: lognormal = [μ, σ] needs σ > 0"),
                ));
            }
            Source::LogNormal(mu, sigma)
        } else if let Some(c) = &p.choice {
            let lv = levels(name, c, labels, err)?;
            let weights = match &p.weights {
                Some(w) => {
                    let ws = w.v();
                    if ws.len() != lv.len()
                        || ws.iter().any(|x| !x.is_finite() || *x < 0.0)
                        || ws.iter().sum::<f64>() <= 0.0
                    {
                        return Err(err(
                            w.span(),
                            format!(
                                "parameter `{name}`: weights needs one finite weight ≥ 0 per \
                                 choice ({}), not all 0",
                                lv.len()
                            ),
                        ));
                    }
                    ws.clone()
                }
                None => vec![1.0; lv.len()],
            };
            Source::Choice(lv, weights)
        } else {
            return Err(err(
                p.name.span(),
                format!("parameter `{name}` has no values"),
            ));
        };
        if let Some(w) = &p.weights
            && p.choice.is_none()
        {
            return Err(err(
                w.span(),
                format!("parameter `{name}`: weights go with choice only"),
            ));
        }
        let bins = match &p.bins {
            Some(b) if *b.v() == 0 || *b.v() > MAX_BINS => {
                return Err(err(
                    b.span(),
                    format!("parameter `{name}`: bins must be within 1–{MAX_BINS}"),
                ));
            }
            Some(b) => *b.v(),
            None => DEFAULT_BINS,
        };
        out.push(Param {
            name: name.clone(),
            unit: p.unit.clone().unwrap_or_default(),
            source,
            bins,
        });
    }
    Ok(out)
}

/// `x` to `digits` significant digits: removes the binary noise of `start + k·step`
/// and keeps drawn numbers readable in scenes, names and reports.
pub fn round_to(x: f64, digits: usize) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    format!("{x:.*e}", digits.saturating_sub(1))
        .parse()
        .unwrap_or(x)
}

fn number_level(x: f64) -> Level {
    Level {
        number: Some(x),
        value: number_value(x),
        label: super::ParamValue::Number(x),
    }
}

/// A number as the scene gets it: an integer where it is one (so `rate_hz = 200`,
/// `baud = 115200` stay integers), else a float.
pub fn number_value(x: f64) -> toml::Value {
    if x.fract() == 0.0 && x.abs() < 9.0e15 {
        toml::Value::Integer(x as i64)
    } else {
        toml::Value::Float(x)
    }
}

fn levels(
    name: &str,
    values: &Sp<Vec<toml::Value>>,
    labels: Option<&Sp<Vec<String>>>,
    err: &ErrAt<'_>,
) -> Result<Vec<Level>, CampaignError> {
    let vs = values.v();
    if vs.is_empty() {
        return Err(err(
            values.span(),
            format!("parameter `{name}`: needs at least one value"),
        ));
    }
    if let Some(l) = labels
        && l.v().len() != vs.len()
    {
        return Err(err(
            l.span(),
            format!(
                "parameter `{name}`: {} labels for {} values (one label per value)",
                l.v().len(),
                vs.len()
            ),
        ));
    }
    let mut out = Vec::with_capacity(vs.len());
    for (k, v) in vs.iter().enumerate() {
        let number = match v {
            toml::Value::Integer(i) => Some(*i as f64),
            toml::Value::Float(f) if f.is_finite() => Some(*f),
            toml::Value::Float(_) => {
                return Err(err(
                    values.span(),
                    format!("parameter `{name}`: value {} is not finite", k + 1),
                ));
            }
            toml::Value::String(_) | toml::Value::Boolean(_) => None,
            _ if labels.is_some() => None,
            _ => {
                return Err(err(
                    values.span(),
                    format!(
                        "parameter `{name}`: value {} is a table or array; give it `labels` \
                         so the reports can name it",
                        k + 1
                    ),
                ));
            }
        };
        let label = match (labels, v) {
            (Some(l), _) => super::ParamValue::Text(l.v()[k].clone()),
            (None, toml::Value::String(s)) => super::ParamValue::Text(s.clone()),
            (None, toml::Value::Boolean(b)) => super::ParamValue::Text(b.to_string()),
            (None, _) => super::ParamValue::Number(number.unwrap_or(f64::NAN)),
        };
        if out.iter().any(|l: &Level| l.label == label) {
            return Err(err(
                values.span(),
                format!("parameter `{name}`: value `{label}` given twice"),
            ));
        }
        out.push(Level {
            number,
            value: v.clone(),
            label,
        });
    }
    Ok(out)
}
