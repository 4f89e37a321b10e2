//! The value enums of the command line, each mapped once onto the type it stands for.

use clap::ValueEnum;
use umr_core::episode::Compression;

use crate::render::offscreen::{CameraChoice, ViewFrame};
use crate::render::scene::ColorMode;

/// Zip compression of written episodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum CompressionArg {
    /// Stored entries: faster to write, larger files.
    Stored,
    /// Deflate, as `np.savez_compressed`.
    Deflate,
}

impl From<CompressionArg> for Compression {
    fn from(arg: CompressionArg) -> Self {
        match arg {
            CompressionArg::Stored => Self::Stored,
            CompressionArg::Deflate => Self::Deflated,
        }
    }
}

/// The frame a render shows the scene in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ViewArg {
    /// The world frame W.
    World,
    /// The current end-effector frame `E_t`.
    Ego,
}

impl From<ViewArg> for ViewFrame {
    fn from(arg: ViewArg) -> Self {
        match arg {
            ViewArg::World => Self::World,
            ViewArg::Ego => Self::Ego,
        }
    }
}

/// How a render colours points.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ColorArg {
    /// The recorded colours.
    Rgb,
    /// A colour map of the height.
    Height,
    /// Labels, or foreground scores at `--threshold`.
    Layer,
}

impl From<ColorArg> for ColorMode {
    fn from(arg: ColorArg) -> Self {
        match arg {
            ColorArg::Rgb => Self::Rgb,
            ColorArg::Height => Self::Height,
            ColorArg::Layer => Self::Layer,
        }
    }
}

/// The camera of a world-frame render.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum CameraArg {
    /// The recording camera (extrinsics + intrinsics).
    Recording,
    /// An orbit camera framing the scene.
    Orbit,
}

impl From<CameraArg> for CameraChoice {
    fn from(arg: CameraArg) -> Self {
        match arg {
            CameraArg::Recording => Self::Recording,
            CameraArg::Orbit => Self::Orbit,
        }
    }
}
