//! `vspec plot`: a line plot of columns of a CSV table (a campaign's results, a study).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::Args;
use vspec::report::plot::{Line, Plot, line_plot};

/// Arguments of `vspec plot`.
#[derive(Args)]
pub struct PlotArgs {
    /// A CSV file with a header line
    csv: PathBuf,
    /// The x column
    #[arg(long)]
    x: String,
    /// The y columns, comma-separated (one line each)
    #[arg(long, value_delimiter = ',', required = true)]
    y: Vec<String>,
    /// The PNG to write
    #[arg(long, value_name = "FILE")]
    png: PathBuf,
    /// Title
    #[arg(long, default_value = "")]
    title: String,
    /// x axis label [default: the column name]
    #[arg(long)]
    x_label: Option<String>,
    /// y axis label [default: the first y column's name]
    #[arg(long)]
    y_label: Option<String>,
}

const COLORS: [[u8; 3]; 5] = [[30, 80, 180], [200, 60, 30], [40, 150, 60], [150, 60, 170], [90, 90, 90]];

/// Runs `vspec plot`.
pub fn run(_root: &Path, args: PlotArgs) -> Result<ExitCode> {
    let text = vspec::files::read_text(&args.csv, "csv")?;
    let mut lines = text.lines();
    let header: Vec<&str> =
        lines.next().context("csv: expected a header line")?.split(',').map(str::trim).collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .with_context(|| format!("column = {name}: expected one of {}", header.join(", ")))
    };
    let xi = col(&args.x)?;
    let yi: Vec<usize> = args.y.iter().map(|y| col(y)).collect::<Result<_>>()?;
    if yi.len() > COLORS.len() {
        bail!("y = {} columns: expected at most {}", yi.len(), COLORS.len());
    }
    let mut series = vec![Vec::new(); yi.len()];
    for (row, line) in lines.enumerate() {
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        let get = |i: usize| -> Result<f64> {
            cells
                .get(i)
                .and_then(|c| c.parse::<f64>().ok())
                .with_context(|| format!("csv row {}: column {}: expected a number", row + 2, header[i]))
        };
        let x = get(xi)?;
        for (s, &i) in series.iter_mut().zip(&yi) {
            s.push((x, get(i)?));
        }
    }
    for s in &mut series {
        s.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    let plot_lines: Vec<Line<'_>> = series
        .iter()
        .zip(&args.y)
        .zip(COLORS)
        .map(|((s, name), color)| Line { name, color, points: s })
        .collect();
    let plot = Plot {
        title: &args.title,
        x_label: args.x_label.as_deref().unwrap_or(&args.x),
        y_label: args.y_label.as_deref().unwrap_or(&args.y[0]),
        lines: &plot_lines,
        right: None,
    };
    line_plot(&args.png, &plot, 800, 500)?;
    println!("wrote {}", args.png.display());
    Ok(ExitCode::SUCCESS)
}
