//! The camera of a dataset's depth images (robomimic / LIBERO store depth but no camera), given
//! on the command line to make point clouds from them: `umr convert` and `umr view`.

use clap::Args;
use umr_core::import::depth_cloud::{CameraSpec, DepthEncoding};

use crate::AppError;

/// Arguments naming a depth camera.
#[derive(Debug, Clone, Args)]
pub struct CameraArgs {
    /// Datasets with depth images: the camera's observation key prefix (`agentview` reads
    /// `obs/agentview_depth`, coloured by `obs/agentview_image` or `_rgb`); needs --intrinsics,
    /// --extrinsics and --depth. Without it robomimic/LIBERO episodes are trajectory-only.
    #[arg(long, requires_all = ["intrinsics", "extrinsics", "depth"])]
    pub camera: Option<String>,
    /// With --camera: the pinhole as `fx,fy,cx,cy` (pixels).
    #[arg(
        long,
        requires = "camera",
        value_delimiter = ',',
        value_name = "FX,FY,CX,CY",
        allow_negative_numbers = true
    )]
    pub intrinsics: Option<Vec<f64>>,
    /// With --camera: `world_from_camera` (`OpenCV` axes: x right, y down, z forward) as 16
    /// comma-separated numbers, row-major.
    #[arg(
        long,
        requires = "camera",
        value_delimiter = ',',
        value_name = "M00,...,M33",
        allow_negative_numbers = true
    )]
    pub extrinsics: Option<Vec<f64>>,
    /// With --camera: `metric` (metres) or `normalized:NEAR,FAR` (robosuite's 0 … 1 depth with
    /// its near and far planes in metres).
    #[arg(long, requires = "camera")]
    pub depth: Option<String>,
    /// With --camera: whether the stored images are upside down (default: LIBERO's are,
    /// robomimic's are not).
    #[arg(long, requires = "camera")]
    pub camera_flip: Option<bool>,
}

impl CameraArgs {
    /// The camera, if one is named.
    pub fn spec(&self) -> Result<Option<CameraSpec>, AppError> {
        let Some(name) = &self.camera else {
            return Ok(None);
        };
        let invalid = |message: String| AppError::InvalidArgument(message);
        let pinhole: [f64; 4] = self
            .intrinsics
            .as_deref()
            .and_then(|v| v.try_into().ok())
            .ok_or_else(|| invalid("--intrinsics takes 4 numbers: fx,fy,cx,cy".into()))?;
        let pose: [f64; 16] = self
            .extrinsics
            .as_deref()
            .and_then(|v| v.try_into().ok())
            .ok_or_else(|| invalid("--extrinsics takes 16 numbers, row-major".into()))?;
        let depth = match self.depth.as_deref() {
            Some("metric") => DepthEncoding::Metric,
            Some(text) if text.starts_with("normalized:") => {
                let planes: Vec<f64> = text["normalized:".len()..]
                    .split(',')
                    .map(str::trim)
                    .map(str::parse)
                    .collect::<Result<_, _>>()
                    .map_err(|_| invalid(format!("--depth {text}: NEAR,FAR are two numbers")))?;
                let [near_m, far_m] = planes[..] else {
                    return Err(invalid(format!("--depth {text}: NEAR,FAR are two numbers")));
                };
                DepthEncoding::Normalized { near_m, far_m }
            }
            other => {
                return Err(invalid(format!(
                    "--depth must be `metric` or `normalized:NEAR,FAR`, not {}",
                    other.unwrap_or("nothing")
                )));
            }
        };
        CameraSpec::new(name, pinhole, pose, depth, self.camera_flip)
            .map(Some)
            .map_err(|e| invalid(format!("--{e}")))
    }
}
