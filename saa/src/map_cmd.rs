//! `saa map`: distance transform of a grid file (PGM/PNG image or text grid),
//! written as CSV and/or a grey PNG of the normalised occupancy map, or
//! summarised on stdout.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context as _;
use skybench_saa::distance::{ChamferWeights, Metric, Saturation, distance_transform};
use skybench_saa::gridio;

/// Distance metric on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum MetricArg {
    /// max(|Δrow|, |Δcol|).
    Chessboard,
    /// |Δrow| + |Δcol|.
    Cityblock,
    /// Two-pass chamfer mask with weights --d1/--d2, in units of D1.
    Chamfer,
    /// Exact Euclidean.
    Euclidean,
}

/// Arguments of `saa map`.
#[derive(clap::Args)]
pub struct MapArgs {
    /// Grid file: .png/.pgm/.pbm/.ppm/.pnm (luma < 128 = occupied) or .txt/.grid/.map (`#` occupied; `.`, `S`, `G` free).
    pub grid: PathBuf,
    /// Distance metric.
    #[arg(long, value_enum, default_value_t = MetricArg::Euclidean)]
    pub metric: MetricArg,
    /// Chamfer axial weight D1.
    #[arg(long, default_value_t = 3)]
    pub d1: u32,
    /// Chamfer diagonal weight D2.
    #[arg(long, default_value_t = 4)]
    pub d2: u32,
    /// Write the distances (cells; 0 on obstacles, `inf` without any obstacle) as CSV.
    #[arg(long, value_name = "OUT")]
    pub csv: Option<PathBuf>,
    /// Write the normalised occupancy map as a grey PNG (black 0 = obstacle, white 1 = far).
    #[arg(long, value_name = "OUT")]
    pub png: Option<PathBuf>,
    /// Write the normalised map min(d / d_sat, 1) to the CSV instead of distances.
    #[arg(long)]
    pub normalize: bool,
    /// Saturation distance d_sat in cells for normalising (default: the map's largest distance).
    #[arg(long, value_name = "CELLS")]
    pub saturation: Option<f32>,
}

/// Runs `saa map`.
pub fn run(args: MapArgs) -> anyhow::Result<ExitCode> {
    let metric = match args.metric {
        MetricArg::Chessboard => Metric::Chessboard,
        MetricArg::Cityblock => Metric::CityBlock,
        MetricArg::Chamfer => {
            Metric::Chamfer(ChamferWeights::new(args.d1, args.d2).context("--d1/--d2")?)
        }
        MetricArg::Euclidean => Metric::Euclidean,
    };
    let saturation = match args.saturation {
        Some(c) => Saturation::Cells(c),
        None => Saturation::MaxDistance,
    };
    let grid = gridio::read_grid(&args.grid)?;
    let (rows, cols) = (grid.rows(), grid.cols());
    let start = Instant::now();
    let field = distance_transform(grid.occupied(), rows, cols, metric)
        .with_context(|| args.grid.display().to_string())?;
    let elapsed = start.elapsed();
    let normalized = if args.normalize || args.png.is_some() {
        Some(field.normalized(saturation).context("--saturation")?)
    } else {
        None
    };
    if let Some(out) = &args.csv {
        let values = match (&normalized, args.normalize) {
            (Some(n), true) => n.as_slice(),
            _ => field.values(),
        };
        gridio::write_csv(out, values, rows, cols)?;
    }
    if let (Some(out), Some(n)) = (&args.png, &normalized) {
        gridio::write_png(out, n, rows, cols)?;
    }
    if args.csv.is_none() && args.png.is_none() {
        let max = field
            .max_finite()
            .map_or_else(|| "inf (no obstacle)".to_string(), |m| format!("{m} cells"));
        println!("grid: {} ({rows} rows × {cols} cols)", args.grid.display());
        let label = match metric {
            Metric::Chessboard => "chessboard".to_string(),
            Metric::CityBlock => "city-block".to_string(),
            Metric::Chamfer(w) => {
                format!("chamfer {}/{} (distances in units of D1)", w.d1(), w.d2())
            }
            Metric::Euclidean => "exact Euclidean".to_string(),
        };
        println!("metric: {label}");
        println!("occupied cells: {}", grid.occupied_count());
        println!("max distance: {max}");
        println!("time: {:.3} ms", elapsed.as_secs_f64() * 1e3);
    }
    Ok(ExitCode::SUCCESS)
}
