//! The native `umr` binary: parses the command line ([`umr_app::cli`]) and dispatches to the
//! viewer or a command of [`umr_app::commands`]; prints what it returns, or its error as one
//! line with a non-zero exit code. With no subcommand it opens the viewer on the bundled
//! sample demonstration.

use std::process::ExitCode;

use anyhow::Result;
use clap::Parser as _;
use umr_app::AppError;
use umr_app::batch::{BatchEvent, Status};
use umr_app::cli::{Cli, Command, ManifestAction, parse_size};
use umr_app::commands;
use umr_app::commands::dataset_run::{self, DatasetRun, Planned};
use umr_app::commands::rerun_stream::{self, RerunTarget};
use umr_app::progress::Progress;
use umr_app::sample::sample_path;
use umr_app::viewer::native;
use umr_core::geometry::horizon::DEFAULT_HORIZON;

fn run(cli: Cli) -> Result<String> {
    Ok(match cli.command {
        None => native::run(&sample_path()?).map(|()| String::new())?,
        Some(Command::View(args)) => {
            let file = match args.file {
                Some(file) => file,
                None => sample_path()?,
            };
            match args.rerun {
                // Rerun is the viewer: stream to it instead of opening a window.
                Some(target) => rerun_stream::stream(&rerun_stream::StreamOptions {
                    input: file,
                    target: RerunTarget::parse(&target),
                    model: args.model,
                    predict_every: args.predict_every,
                    log: umr_app::cli::log_options(DEFAULT_HORIZON),
                })?,
                None => native::run_with(
                    &file,
                    umr_core::import::ImportOptions {
                        episode: args.episode,
                        state_layout: args.state_layout,
                        action_layout: args.action_layout,
                        camera: args.camera.spec()?,
                        ..umr_core::import::ImportOptions::default()
                    },
                )
                .map(|()| String::new())?,
            }
        }
        Some(Command::ExportRrd(args)) => commands::export_rrd::run(&args.try_into()?)?,
        Some(Command::ExportPly(args)) => commands::export_ply::run(&args.try_into()?)?,
        Some(Command::Info(args)) => {
            let file = match args.file {
                Some(file) => file,
                None => sample_path()?,
            };
            commands::info(&file, args.json)?
        }
        Some(Command::Flow(args)) => commands::flow::render(
            &commands::flow_report(&args.file, args.frame, args.horizon)?,
            args.json,
        )?,
        Some(Command::Render(args)) if args.bench => {
            let (width, height) = parse_size(&args.size)?;
            commands::render::bench(width, height)?
        }
        Some(Command::Render(args)) => {
            let (file, out, request) = args.request()?;
            commands::render::render(&file, &out, &request)?
        }
        Some(Command::Segment(args)) => segment(args)?,
        Some(Command::Augment(args)) => augment(args)?,
        Some(Command::Convert(args)) => match args.plan()? {
            Planned::One(options) => commands::convert(&options)?,
            Planned::Dataset(run) => run_dataset(&run, "converting")?,
        },
        Some(Command::Manifest(args)) => match args.action {
            ManifestAction::Merge { inputs, out, json } => {
                commands::manifest::merge(&out, &inputs, json)?
            }
        },
        Some(Command::Train(args)) => {
            let stop = umr_app::cli::stop_on_ctrl_c();
            let progress = Progress::new("training", "steps");
            commands::train::run(
                &args.try_into()?,
                &mut |done, total| progress.update(done, total),
                &stop,
            )?
        }
        Some(Command::Infer(args)) => commands::infer::run(&args.try_into()?)?,
        Some(Command::Eval(args)) => commands::eval::run(&args.try_into()?)?,
        Some(Command::Robot(args)) => {
            let stop = umr_app::cli::stop_on_ctrl_c();
            commands::robot::run(args.try_into()?, &stop, &mut |line| eprintln!("{line}"))?
        }
        Some(Command::Replay(args)) => {
            let stop = umr_app::cli::stop_on_ctrl_c();
            commands::replay::run(&args.try_into()?, &stop)?
        }
        Some(Command::Drive(args)) => {
            let stop = umr_app::cli::stop_on_ctrl_c();
            match commands::drive::run(&args.try_into()?, &stop) {
                // The finished episodes' report goes to stdout before the error.
                Err(AppError::DriveEnded { report, reason }) => {
                    println!("{report}");
                    return Err(AppError::RobotLink(reason).into());
                }
                report => report?,
            }
        }
    })
}

fn segment(args: umr_app::cli::SegmentArgs) -> Result<String> {
    Ok(match args.plan()? {
        Planned::One(options) => {
            let progress = Progress::new("segmenting", "frames");
            commands::segment::run(&options, &mut |done, total| {
                progress.update(done, total);
            })?
        }
        Planned::Dataset(run) => run_dataset(&run, "segmenting")?,
    })
}

fn augment(args: umr_app::cli::AugmentArgs) -> Result<String> {
    Ok(match args.plan()? {
        Planned::One(options) => {
            let stop = umr_app::cli::stop_on_ctrl_c();
            let progress = Progress::new("augmenting", "episodes");
            commands::augment::run(
                &options,
                &mut |done, total| progress.update(done, total),
                &stop,
            )?
        }
        Planned::Dataset(run) => run_dataset(&run, "augmenting")?,
    })
}

/// A dataset run with one progress bar over its inputs, a log line per input (on a terminal,
/// only the failures), and a non-zero exit when any input failed.
fn run_dataset(run: &DatasetRun, label: &'static str) -> Result<String> {
    let stop = umr_app::cli::stop_on_ctrl_c();
    let progress = Progress::new(label, "inputs");
    let summary = dataset_run::run(
        run,
        &mut |event| match event {
            BatchEvent::Planned { total, .. } => progress.update(0, total),
            BatchEvent::Finished {
                done,
                total,
                line,
                skipped,
            } => {
                progress.update(done, total);
                let text = dataset_run::progress_line(done, total, line, skipped);
                if line.status == Status::Failed || !progress.is_drawn() {
                    progress.log(&text);
                }
            }
        },
        &stop,
    )?;
    drop(progress);
    let text = if run.json {
        serde_json::to_string_pretty(&summary)?
    } else {
        summary.text()
    };
    if summary.failed.is_empty() {
        return Ok(text);
    }
    if run.json {
        println!("{text}");
        return Err(AppError::BatchFailed(format!(
            "{} input(s) failed (listed in {})",
            summary.failed.len(),
            summary.manifest
        ))
        .into());
    }
    Err(AppError::BatchFailed(text).into())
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
