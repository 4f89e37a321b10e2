//! Rendering the 3D view without a window: a headless wgpu device (a real GPU when present,
//! else a software adapter such as Mesa's lavapipe), an offscreen colour + depth target with
//! MSAA, and a read-back to RGBA and PNG.

#[cfg(not(target_arch = "wasm32"))]
use std::path::Path;

use nalgebra::Matrix4;
use umr_core::GeometryError;
use umr_core::episode::Episode;
use umr_core::fs::FileError;
#[cfg(not(target_arch = "wasm32"))]
use umr_core::geometry::UmrChunk;

use super::camera::{OrbitCamera, ego_clip_from_world, recording_clip_from_world};
use super::gpu::CloudTooLarge;
#[cfg(not(target_arch = "wasm32"))]
use super::gpu::{Globals, SceneRenderer, SceneTargets};
use super::scene::{ColorMode, LayerColoring, OverlayOptions};
#[cfg(not(target_arch = "wasm32"))]
use super::scene::{cloud_instances, overlay};

/// Colour format of offscreen images (bytes as written to PNG).
pub const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
/// Background colour (RGB, 0..1).
pub const BACKGROUND: [f64; 3] = [0.07, 0.075, 0.09];

/// Errors of headless rendering.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// No wgpu adapter at all (install `mesa-vulkan-drivers` for a software one).
    #[error(
        "no graphics adapter found ({0}); on a machine without a GPU install mesa-vulkan-drivers"
    )]
    NoAdapter(#[source] wgpu::RequestAdapterError),
    /// The device could not be created.
    #[error("cannot create the graphics device: {0}")]
    Device(#[from] wgpu::RequestDeviceError),
    /// Waiting for the GPU failed.
    #[error("cannot read the rendered image back: {0}")]
    Poll(#[from] wgpu::PollError),
    /// The read-back buffer could not be mapped.
    #[error("cannot read the rendered image back: {0}")]
    Map(#[from] wgpu::BufferAsyncError),
    /// The mapped range could not be read.
    #[error("cannot read the rendered image back: {0}")]
    MapRange(#[from] wgpu::MapRangeError),
    /// The mapping callback never answered.
    #[error("cannot read the rendered image back: the device dropped the mapping request")]
    MapDropped,
    /// An image size the device cannot render.
    #[error("--size {width}x{height} must be within 1..={max} pixels per side")]
    Size {
        /// Requested width (px).
        width: u32,
        /// Requested height (px).
        height: u32,
        /// The device's largest texture side (px).
        max: u32,
    },
    /// The recording camera was asked for and the file has none.
    #[error("--camera recording: the file has no camera_intrinsics/camera_extrinsics")]
    NoRecordingCamera,
    /// The chunk of the requested frame and horizon.
    #[error(transparent)]
    Chunk(#[from] GeometryError),
    /// The episode's clouds do not fit the device.
    #[error(transparent)]
    TooLarge(#[from] CloudTooLarge),
    /// PNG encoding failed.
    #[error("cannot encode the PNG: {0}")]
    Png(#[from] png::EncodingError),
    /// Writing the PNG failed.
    #[error("cannot write the PNG: {0}")]
    Write(#[from] FileError),
}

/// The scene is shown in the world frame W or re-expressed in the current end-effector frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ViewFrame {
    /// World frame W.
    #[default]
    World,
    /// Current end-effector frame `E_t` (camera fixed in it).
    Ego,
}

/// Which camera a headless render uses in the world view.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CameraChoice {
    /// The recording camera (extrinsics + intrinsics).
    Recording,
    /// An orbit camera framing the scene.
    Orbit,
}

/// What to render.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderRequest {
    /// Frame t.
    pub frame: usize,
    /// Horizon H.
    pub horizon: usize,
    /// World or ego view.
    pub view: ViewFrame,
    /// Camera for the world view (`None`: recording when the file has one, else orbit).
    pub camera: Option<CameraChoice>,
    /// Output size (px).
    pub width: u32,
    /// Output size (px).
    pub height: u32,
    /// Splat diameter (px).
    pub point_size_px: f32,
    /// Point colouring.
    pub color_mode: ColorMode,
    /// Layer and threshold of [`ColorMode::Layer`].
    pub layer: LayerColoring,
    /// Overlay content.
    pub overlay: OverlayOptions,
}

/// An RGBA8 image, rows top to bottom.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Image {
    /// Width (px).
    pub width: u32,
    /// Height (px).
    pub height: u32,
    /// `width · height · 4` bytes.
    pub rgba: Vec<u8>,
}

impl Image {
    /// The RGBA of pixel (column, row).
    #[must_use]
    pub fn pixel(&self, column: u32, row: u32) -> Option<[u8; 4]> {
        if column >= self.width || row >= self.height {
            return None;
        }
        let i = ((row * self.width + column) * 4) as usize;
        self.rgba.get(i..i + 4).map(|p| [p[0], p[1], p[2], p[3]])
    }

    /// Encode as PNG.
    pub fn to_png(&self) -> Result<Vec<u8>, RenderError> {
        let mut out = Vec::new();
        {
            let mut encoder = png::Encoder::new(&mut out, self.width, self.height);
            encoder.set_color(png::ColorType::Rgba);
            encoder.set_depth(png::BitDepth::Eight);
            let mut writer = encoder.write_header()?;
            writer.write_image_data(&self.rgba)?;
        }
        Ok(out)
    }
}

#[cfg(not(target_arch = "wasm32"))]
/// A headless device.
pub struct HeadlessGpu {
    /// The device.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
    /// What adapter it runs on (name and backend).
    pub adapter: String,
    sample_count: u32,
}

#[cfg(not(target_arch = "wasm32"))]
impl HeadlessGpu {
    /// Open the best available adapter, falling back to a software one.
    pub fn new() -> Result<Self, RenderError> {
        // Vulkan/Metal/DX12 first (quiet probing; lavapipe counts); GL only when they give none.
        // `WGPU_BACKEND` overrides both.
        let attempt = |backends: wgpu::Backends, force_fallback_adapter: bool| {
            let mut descriptor = wgpu::InstanceDescriptor::new_without_display_handle();
            descriptor.backends = backends;
            let instance = wgpu::Instance::new(descriptor.with_env());
            pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
                power_preference: wgpu::PowerPreference::HighPerformance,
                force_fallback_adapter,
                compatible_surface: None,
                ..wgpu::RequestAdapterOptions::default()
            }))
        };
        let adapter = attempt(wgpu::Backends::PRIMARY, false)
            .or_else(|_| attempt(wgpu::Backends::PRIMARY, true))
            .or_else(|_| attempt(wgpu::Backends::all(), false))
            .map_err(RenderError::NoAdapter)?;
        let info = adapter.get_info();
        let flags = adapter.get_texture_format_features(COLOR_FORMAT).flags;
        let sample_count = if flags.sample_count_supported(4) {
            4
        } else {
            1
        };
        let (device, queue) =
            pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
                label: Some("umr headless"),
                required_limits:
                    wgpu::Limits::downlevel_webgl2_defaults().using_resolution(adapter.limits()),
                ..wgpu::DeviceDescriptor::default()
            }))?;
        Ok(Self {
            device,
            queue,
            adapter: format!("{} ({:?})", info.name, info.backend),
            sample_count,
        })
    }
}

#[cfg(not(target_arch = "wasm32"))]
impl HeadlessGpu {
    /// MSAA samples used for targets (4 where the adapter allows, else 1).
    #[must_use]
    pub fn sample_count(&self) -> u32 {
        self.sample_count
    }
}

/// `clip_from_world` of a request.
#[must_use]
pub fn request_clip_from_world(episode: &Episode, request: &RenderRequest) -> Matrix4<f64> {
    let (w, h) = (request.width, request.height);
    let c = episode
        .world_from_ee()
        .get(request.frame)
        .copied()
        .unwrap_or_default();
    if request.view == ViewFrame::Ego {
        return ego_clip_from_world(&c, w, h);
    }
    let recording = match (episode.camera_extrinsics(), episode.camera_intrinsics()) {
        (Some(e), Some(k)) => Some((e, k)),
        _ => None,
    };
    if let (Some(CameraChoice::Recording) | None, Some((e, k))) = (request.camera, recording) {
        recording_clip_from_world(e, k, w, h)
    } else {
        let (lo, hi) = episode.bounds();
        OrbitCamera::framing(lo, hi).clip_from_world(w, h)
    }
}

/// Render one frame of `episode` offscreen.
#[cfg(not(target_arch = "wasm32"))]
pub fn render_image(
    gpu: &HeadlessGpu,
    episode: &Episode,
    request: &RenderRequest,
) -> Result<Image, RenderError> {
    let (width, height) = (request.width, request.height);
    let max = gpu.device.limits().max_texture_dimension_2d;
    if width == 0 || height == 0 || width > max || height > max {
        return Err(RenderError::Size { width, height, max });
    }
    if request.camera == Some(CameraChoice::Recording)
        && request.view == ViewFrame::World
        && (episode.camera_extrinsics().is_none() || episode.camera_intrinsics().is_none())
    {
        return Err(RenderError::NoRecordingCamera);
    }
    let chunk = UmrChunk::new(
        episode.world_from_ee(),
        episode.gripper(),
        request.frame,
        request.horizon,
    )?;
    let mut renderer = SceneRenderer::new(&gpu.device, COLOR_FORMAT, gpu.sample_count);
    // Headless renders need one frame only; the viewer uploads all frames once.
    let n = episode.points_per_frame();
    let cloud = cloud_instances(
        episode,
        request.color_mode,
        &request.layer,
        request.frame..request.frame + 1,
    );
    renderer.upload_cloud(&gpu.device, &cloud, n)?;
    renderer.set_overlay(&gpu.device, &overlay(episode, &chunk, &request.overlay));
    let clip_from_world = request_clip_from_world(episode, request);
    renderer.prepare(
        &gpu.queue,
        &Globals::new(&clip_from_world, width, height, request.point_size_px),
    );
    draw_and_read(gpu, &renderer, 0, width, height)
}

/// The background as a wgpu colour.
#[must_use]
pub fn background() -> wgpu::Color {
    wgpu::Color {
        r: BACKGROUND[0],
        g: BACKGROUND[1],
        b: BACKGROUND[2],
        a: 1.0,
    }
}

#[cfg(not(target_arch = "wasm32"))]
/// Draw `frame` of an uploaded scene and read the image back.
pub fn draw_and_read(
    gpu: &HeadlessGpu,
    renderer: &SceneRenderer,
    frame: usize,
    width: u32,
    height: u32,
) -> Result<Image, RenderError> {
    let targets = SceneTargets::new(
        &gpu.device,
        COLOR_FORMAT,
        [width, height],
        gpu.sample_count,
        wgpu::TextureUsages::COPY_SRC,
    );
    let mut encoder = gpu
        .device
        .create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("umr render"),
        });
    targets.record(&mut encoder, renderer, frame, background());
    let resolve = &targets.color;
    let row_bytes = width * 4;
    let padded =
        row_bytes.div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
    let readback = gpu.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("umr readback"),
        size: u64::from(padded) * u64::from(height),
        usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
        mapped_at_creation: false,
    });
    encoder.copy_texture_to_buffer(
        wgpu::TexelCopyTextureInfo {
            texture: resolve,
            mip_level: 0,
            origin: wgpu::Origin3d::ZERO,
            aspect: wgpu::TextureAspect::All,
        },
        wgpu::TexelCopyBufferInfo {
            buffer: &readback,
            layout: wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(padded),
                rows_per_image: Some(height),
            },
        },
        wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        },
    );
    gpu.queue.submit([encoder.finish()]);
    let slice = readback.slice(..);
    let (sender, receiver) = std::sync::mpsc::channel();
    slice.map_async(wgpu::MapMode::Read, move |result| {
        let _ = sender.send(result);
    });
    gpu.device.poll(wgpu::PollType::wait_indefinitely())?;
    receiver.recv().map_err(|_| RenderError::MapDropped)??;
    let mapped = slice.get_mapped_range()?;
    let mut rgba = Vec::with_capacity((row_bytes * height) as usize);
    for row in mapped.chunks_exact(padded as usize).take(height as usize) {
        rgba.extend_from_slice(&row[..row_bytes as usize]);
    }
    drop(mapped);
    readback.unmap();
    Ok(Image {
        width,
        height,
        rgba,
    })
}

#[cfg(not(target_arch = "wasm32"))]
/// Write a PNG atomically (temporary file, then rename).
pub fn write_png(path: &Path, image: &Image) -> Result<(), RenderError> {
    let bytes = image.to_png()?;
    Ok(umr_core::fs::write_atomic(path, &bytes)?)
}
