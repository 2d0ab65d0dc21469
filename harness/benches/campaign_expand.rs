//! Criterion bench: a 10,000-run campaign (a 100 × 100 grid over the FIG. 14 tower
//! with a uniform and a discrete draw per run) loaded, expanded into scene texts,
//! and every scene checked by the scene loader `run` uses — the bookkeeping that
//! must never be a campaign's bottleneck (issue target: under a second).
//!
//! Run with
//! `cargo bench -p skybench-benches --bench campaign_expand -- --warm-up-time 1 --measurement-time 5`.

use std::hint::black_box;
use std::path::PathBuf;

use criterion::{Criterion, criterion_group, criterion_main};
use skybench_harness::campaign::{expand, file};

/// The campaign, written beside the shipped ones' base scene so its path resolves.
fn campaign_file() -> PathBuf {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let base = root.join("scenes/paper/fig14-short.toml");
    let text = format!(
        r#"
name = "bench10k"
base = "{}"
seed = 1
[[param]]
name = "d"
grid = [100, 595, 5]
[[param]]
name = "k"
grid = [0, 99, 1]
[[param]]
name = "offset_m"
uniform = [-20, 20]
[[param]]
name = "r"
choice = [2, 5, 10]
[set]
"obstacles.tower-P.position_m" = [550, "${{20 + offset_m}}", -40]
"obstacles.tower-P.cylinder.radius_m" = "${{r}}"
"mission.waypoints[0].position_m" = ["${{550 + d}}", 20, -50]
"#,
        base.display()
    );
    let path = std::env::temp_dir().join(format!("skybench-bench10k-{}.toml", std::process::id()));
    if let Err(e) = std::fs::write(&path, text) {
        panic!("{}: {e}", path.display());
    }
    path
}

fn bench(c: &mut Criterion) {
    let path = campaign_file();
    let campaign = match file::load_file(&path) {
        Ok(c) => c,
        Err(e) => panic!("{}", skybench::error_chain(&e)),
    };
    let runs = expand::expand(&campaign)
        .map(|e| e.runs)
        .unwrap_or_default();
    assert_eq!(runs.len(), 10_000);
    let mut g = c.benchmark_group("campaign_10k");
    g.sample_size(10);
    g.bench_function("load_and_expand", |b| {
        b.iter(|| {
            let c = file::load_file(black_box(&path)).ok();
            c.and_then(|c| expand::expand(&c).ok())
                .map(|e| e.runs.len())
        })
    });
    g.bench_function("check_every_scene", |b| {
        b.iter(|| expand::check_scenes(black_box(&campaign), black_box(&runs)).is_ok())
    });
    g.finish();
    let _ = std::fs::remove_file(&path);
}

criterion_group!(benches, bench);
criterion_main!(benches);
