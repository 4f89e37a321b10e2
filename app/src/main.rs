//! The native `umr` binary: parses the command line ([`umr_app::cli`]) and dispatches to the
//! viewer or a command of [`umr_app::commands`]; prints what it returns, or its error as one
//! line with a non-zero exit code. With no subcommand it opens the viewer on the bundled
//! sample demonstration.

use std::process::ExitCode;

use anyhow::Result;
use clap::Parser as _;
use umr_app::cli::{Cli, Command, parse_size};
use umr_app::commands;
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
        Some(Command::Segment(args)) => {
            let progress = Progress::new("segmenting", "frames");
            commands::segment::run(&args.try_into()?, &mut |done, total| {
                progress.update(done, total);
            })?
        }
        Some(Command::Augment(args)) => {
            let stop = umr_app::cli::stop_on_ctrl_c();
            let progress = Progress::new("augmenting", "episodes");
            commands::augment::run(
                &args.try_into()?,
                &mut |done, total| progress.update(done, total),
                &stop,
            )?
        }
        Some(Command::Convert(args)) => commands::convert(&args.try_into()?)?,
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
            commands::drive::run(&args.try_into()?, &stop)?
        }
    })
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
