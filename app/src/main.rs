//! The native `umr` binary: parses arguments and runs the `umr_app` commands. With no
//! subcommand it opens the viewer on the bundled sample demonstration.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::{Parser, Subcommand, ValueEnum};
use umr_app::commands::{self, ConvertOptions};
use umr_app::render::offscreen::{CameraChoice, RenderRequest, ViewFrame};
use umr_app::render::scene::{ColorMode, LayerColoring, OverlayOptions};
use umr_app::sample::sample_path;
use umr_app::viewer::ViewerState;
use umr_app::viewer::app::run_native;
use umr_core::episode::Compression;
use umr_core::geometry::horizon::DEFAULT_HORIZON;

/// UMR Studio: inspect demonstrations through World Flow and Ego Trajectory.
#[derive(Debug, Parser)]
#[command(name = "umr", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

/// Arguments of `umr segment`.
#[derive(Debug, clap::Args)]
struct SegmentArgs {
    /// Episode NPZ.
    file: PathBuf,
    /// Write the episode with the layers added (atomic; never over the input).
    #[arg(long, required_unless_present = "eval")]
    out: Option<PathBuf>,
    /// Ground truth NPZ with `labels` (T, N): print recall and false-positive rates.
    #[arg(long)]
    eval: Option<PathBuf>,
    /// Temporal offsets k, comma-separated (both signs are used).
    #[arg(long, default_value = "1,2,4,8,16,31")]
    offsets: String,
    /// Threshold on q for the scores.
    #[arg(long, default_value_t = 0.5)]
    threshold: f64,
    /// Labels of the manipulated object(s), comma-separated.
    #[arg(long, default_value = "1")]
    manipulated: String,
    /// Labels not scored (robot, supports), comma-separated.
    #[arg(long, default_value = "2,3,4")]
    ignored: String,
    /// Labels of objects never touched (scored like background), comma-separated.
    #[arg(long, default_value = "")]
    untouched: String,
    /// Replace an existing output file.
    #[arg(long)]
    force: bool,
    /// Print JSON.
    #[arg(long)]
    json: bool,
    /// Answer every co-motion question exactly, none skipped or bounded (the same result,
    /// slower: for benchmarks).
    #[arg(long)]
    every_question: bool,
}

/// Arguments of `umr augment`.
#[derive(Debug, clap::Args)]
struct AugmentArgs {
    /// Episode NPZ (with a `foreground` or `labels` layer, else the teacher runs first).
    file: PathBuf,
    /// Episodes to write.
    #[arg(long, default_value_t = 10)]
    count: usize,
    /// Seed of the first episode (episode i uses seed + i).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Radius (m) of the disc of planar translations.
    #[arg(long, default_value_t = 0.10)]
    translate_m: f64,
    /// Largest yaw (rad) about the vertical axis through an object.
    #[arg(long, default_value_t = 0.5)]
    yaw_rad: f64,
    /// Output folder (gets <stem>_des_<i>.npz and des.json).
    #[arg(long)]
    out: PathBuf,
    /// Zip compression of the episodes (stored: faster to write, larger files).
    #[arg(long, value_enum, default_value = "deflate")]
    compression: CompressionArg,
    /// Replace existing outputs (never the source).
    #[arg(long)]
    force: bool,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum CompressionArg {
    Stored,
    Deflate,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum ViewArg {
    World,
    Ego,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum ColorArg {
    Rgb,
    Height,
    Layer,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum CameraArg {
    Recording,
    Orbit,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Open the viewer (default: the bundled sample).
    View {
        /// Episode NPZ.
        file: Option<PathBuf>,
    },
    /// Frames, points, duration, gripper events, EE path length, bounding box and layers.
    Info {
        /// Episode NPZ (default: the bundled sample).
        file: Option<PathBuf>,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// The UMR chunk at one frame: Ego Trajectory, World Flow, actions and the conjugation residual.
    Flow {
        /// Episode NPZ.
        file: PathBuf,
        /// Frame t (0-based).
        #[arg(long)]
        frame: usize,
        /// Horizon H (≥ 1).
        #[arg(long, default_value_t = DEFAULT_HORIZON)]
        horizon: usize,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Render the 3D view of one frame offscreen to a PNG (no window or display needed).
    Render {
        /// Episode NPZ.
        #[arg(required_unless_present = "bench")]
        file: Option<PathBuf>,
        /// Frame t (0-based).
        #[arg(long, required_unless_present = "bench")]
        frame: Option<usize>,
        /// Horizon H (≥ 1).
        #[arg(long, default_value_t = DEFAULT_HORIZON)]
        horizon: usize,
        /// Show the scene in the world frame or in the current end-effector frame.
        #[arg(long, value_enum, default_value = "world")]
        view: ViewArg,
        /// Camera of the world view (default: recording when the file has one).
        #[arg(long, value_enum)]
        camera: Option<CameraArg>,
        /// Image size in pixels, width x height (e.g. 640x480).
        #[arg(long, default_value = "640x480")]
        size: String,
        /// Splat diameter in pixels.
        #[arg(long, default_value_t = 3.0)]
        point_size: f32,
        /// Point colouring (`layer`: labels, or foreground scores at --threshold).
        #[arg(long, value_enum, default_value = "rgb")]
        color: ColorArg,
        /// Score threshold of float layers in `--color layer`.
        #[arg(long, default_value_t = 0.5)]
        threshold: f64,
        /// Offsets k of the World Flow ghosts, comma-separated, or `none`.
        #[arg(long, default_value = "16,32")]
        ghosts: String,
        /// Output PNG.
        #[arg(long, required_unless_present = "bench")]
        out: Option<PathBuf>,
        /// Measure frame times (10 k, 100 k, 1 M points) and scrubbing CPU time instead.
        #[arg(long)]
        bench: bool,
    },
    /// Motion-aware segmentation: write `foreground` and `cue_*` layers, score against labels.
    Segment(SegmentArgs),
    /// Multiply a demonstration with the Data-Efficient Strategy: perturbed objects, edited
    /// interactions, regenerated free-space motion; writes the episodes and des.json.
    Augment(AugmentArgs),
    /// Validate and rewrite an episode (atomic; never over the input).
    Convert {
        /// Input episode NPZ.
        input: PathBuf,
        /// Output NPZ.
        output: PathBuf,
        /// Zip compression of the output.
        #[arg(long, value_enum, default_value = "deflate")]
        compression: CompressionArg,
        /// Keep at most this many points per frame (one seeded subset for all frames).
        #[arg(long)]
        max_points: Option<usize>,
        /// Seed of the point subset.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Import the (T, N) and (T,) numeric arrays of this NPZ as layers.
        #[arg(long)]
        layers_from: Option<PathBuf>,
        /// Replace an existing output file.
        #[arg(long)]
        force: bool,
    },
}

fn view(path: &std::path::Path) -> Result<String> {
    let mut state = ViewerState::default();
    state.recent = umr_app::viewer::recent::load();
    // A file that does not open is shown in the viewer's error panel; the viewer still starts.
    state.open_path(path);
    run_native(state).map_err(|e| anyhow::anyhow!("cannot open the viewer window: {e}"))?;
    Ok(String::new())
}

fn run(cli: Cli) -> Result<String> {
    Ok(match cli.command {
        None => view(&sample_path())?,
        Some(Command::View { file }) => view(&file.unwrap_or_else(sample_path))?,
        Some(Command::Info { file, json }) => {
            commands::info(&file.unwrap_or_else(sample_path), json)?
        }
        Some(Command::Flow {
            file,
            frame,
            horizon,
            json,
        }) => commands::flow::render(&commands::flow_report(&file, frame, horizon)?, json)?,
        Some(Command::Render {
            bench: true, size, ..
        }) => {
            let (width, height) = commands::render::parse_size(&size)?;
            commands::render::bench(width, height)?
        }
        Some(Command::Render {
            file,
            frame,
            horizon,
            view,
            camera,
            size,
            point_size,
            ghosts,
            color,
            threshold,
            out,
            ..
        }) => {
            let (width, height) = commands::render::parse_size(&size)?;
            let (Some(file), Some(frame), Some(out)) = (file, frame, out) else {
                anyhow::bail!("render needs FILE, --frame and --out (or --bench)");
            };
            let request = RenderRequest {
                frame,
                horizon,
                view: match view {
                    ViewArg::World => ViewFrame::World,
                    ViewArg::Ego => ViewFrame::Ego,
                },
                camera: camera.map(|c| match c {
                    CameraArg::Recording => CameraChoice::Recording,
                    CameraArg::Orbit => CameraChoice::Orbit,
                }),
                width,
                height,
                point_size_px: point_size,
                color_mode: match color {
                    ColorArg::Rgb => ColorMode::Rgb,
                    ColorArg::Height => ColorMode::Height,
                    ColorArg::Layer => ColorMode::Layer,
                },
                layer: LayerColoring {
                    name: None,
                    threshold,
                    foreground_only: false,
                },
                overlay: OverlayOptions {
                    ghost_ks: commands::render::parse_ghosts(&ghosts)?,
                    ..OverlayOptions::default()
                },
            };
            commands::render::render(&file, &out, &request)?
        }
        Some(Command::Segment(args)) => segment(args)?,
        Some(Command::Augment(args)) => augment(args)?,
        Some(Command::Convert {
            input,
            output,
            compression,
            max_points,
            seed,
            layers_from,
            force,
        }) => {
            let options = ConvertOptions {
                compression: match compression {
                    CompressionArg::Stored => Compression::Stored,
                    CompressionArg::Deflate => Compression::Deflated,
                },
                max_points,
                seed,
                layers_from,
                force,
            };
            commands::convert(&input, &output, &options)?
        }
    })
}

/// `umr segment`: run the teacher with a progress bar.
fn segment(args: SegmentArgs) -> Result<String> {
    let SegmentArgs {
        file,
        out,
        eval,
        offsets,
        threshold,
        manipulated,
        ignored,
        untouched,
        force,
        json,
        every_question,
    } = args;
    let options = commands::segment::SegmentOptions {
        config: umr_core::segmentation::TeacherConfig {
            offsets: parse_list(&offsets, "--offsets")?,
            shortcuts: !every_question,
            ..umr_core::segmentation::TeacherConfig::default()
        },
        out,
        eval,
        roles: umr_core::segmentation::LabelRoles {
            manipulated: parse_list(&manipulated, "--manipulated")?,
            ignored: parse_list(&ignored, "--ignored")?,
            untouched: parse_list(&untouched, "--untouched")?,
        },
        threshold,
        force,
        json,
    };
    // A progress bar on stderr when it is a terminal, redrawn at every whole 2 %.
    let terminal = std::io::IsTerminal::is_terminal(&std::io::stderr());
    let mut shown = None;
    let report = commands::segment::run(&file, &options, &mut |done, total| {
        let step = (done * 50) / total.max(1);
        if terminal && shown != Some(step) {
            shown = Some(step);
            eprint!(
                "\rsegmenting [{:<50}] {done}/{total} frames",
                "#".repeat(step)
            );
        }
    });
    if shown.is_some() {
        eprintln!();
    }
    Ok(report?)
}

/// `umr augment`: a progress bar, and Ctrl-C stops between episodes.
fn augment(args: AugmentArgs) -> Result<String> {
    let AugmentArgs {
        file,
        count,
        seed,
        translate_m,
        yaw_rad,
        out,
        compression,
        force,
    } = args;
    if !(translate_m >= 0.0 && translate_m.is_finite()) {
        anyhow::bail!("--translate-m must be a finite distance >= 0, not {translate_m}");
    }
    if !(yaw_rad >= 0.0 && yaw_rad.is_finite()) {
        anyhow::bail!("--yaw-rad must be a finite angle >= 0, not {yaw_rad}");
    }
    let options = commands::augment::AugmentOptions {
        count,
        seed,
        config: umr_core::des::DesConfig {
            translate_m,
            yaw_rad,
            ..umr_core::des::DesConfig::default()
        },
        out,
        compression: match compression {
            CompressionArg::Stored => Compression::Stored,
            CompressionArg::Deflate => Compression::Deflated,
        },
        force,
    };
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let handler_stop = std::sync::Arc::clone(&stop);
    // Without a handler (one already installed), Ctrl-C still never leaves a partial file:
    // every write goes to a temporary file renamed into place.
    let _ = ctrlc::set_handler(move || {
        handler_stop.store(true, std::sync::atomic::Ordering::Relaxed);
    });
    let terminal = std::io::IsTerminal::is_terminal(&std::io::stderr());
    let mut drawn = false;
    let report = commands::augment::run(
        &file,
        &options,
        &mut |done, total| {
            if terminal {
                drawn = true;
                let step = (done * 40) / total.max(1);
                eprint!("\raugmenting [{:<40}] {done}/{total}", "#".repeat(step));
            }
        },
        &stop,
    );
    if drawn {
        eprintln!();
    }
    Ok(report?)
}

/// A comma-separated list of integers (empty: none).
fn parse_list(text: &str, flag: &str) -> Result<Vec<i64>> {
    text.split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| {
            s.parse()
                .map_err(|_| anyhow::anyhow!("{flag}: `{s}` is not an integer"))
        })
        .collect()
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(text) if text.is_empty() => ExitCode::SUCCESS,
        Ok(text) => {
            use std::io::Write as _;
            // A closed pipe (`umr info | head`) is not an error worth a panic.
            match writeln!(std::io::stdout().lock(), "{}", text.trim_end()) {
                Err(error) if error.kind() != std::io::ErrorKind::BrokenPipe => {
                    eprintln!("umr: error: cannot write the output: {error}");
                    ExitCode::FAILURE
                }
                _ => ExitCode::SUCCESS,
            }
        }
        Err(error) => {
            eprintln!("umr: error: {error:#}");
            ExitCode::FAILURE
        }
    }
}
