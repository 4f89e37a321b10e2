//! The wgpu side of the 3D view: three pipelines (depth-tested splats, on-top markers, lines)
//! over instanced vertex buffers only, so the same code runs on WebGL2. Every frame of an
//! episode is uploaded once; showing frame t binds the buffer at byte offset `t · N · 16`.

use bytemuck::{Pod, Zeroable};
use nalgebra::Matrix4;
use wgpu::util::DeviceExt as _;

use super::scene::{LineVertex, Overlay, PointInstance};

/// Depth buffer format.
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

/// The uniform block of `scene.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct Globals {
    /// Column-major `clip_from_world`.
    pub clip_from_world: [[f32; 4]; 4],
    /// Target size in pixels.
    pub viewport_px: [f32; 2],
    /// Diameter of cloud splats (px).
    pub point_size_px: f32,
    /// Diameter of markers (px).
    pub marker_size_px: f32,
}

impl Globals {
    /// Globals from a `clip_from_world` matrix.
    #[must_use]
    // One linear description of three pipelines; splitting it would only scatter it.
    #[allow(clippy::too_many_lines)]
    pub fn new(
        clip_from_world: &Matrix4<f64>,
        width: u32,
        height: u32,
        point_size_px: f32,
    ) -> Self {
        let m = clip_from_world.cast::<f32>();
        Self {
            clip_from_world: std::array::from_fn(|c| std::array::from_fn(|r| m[(r, c)])),
            viewport_px: [width as f32, height as f32],
            point_size_px,
            marker_size_px: (point_size_px * 4.0).max(10.0),
        }
    }
}

const INSTANCE_LAYOUT: wgpu::VertexBufferLayout<'static> = wgpu::VertexBufferLayout {
    array_stride: size_of::<PointInstance>() as u64,
    step_mode: wgpu::VertexStepMode::Instance,
    attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Unorm8x4],
};

const LINE_LAYOUT: wgpu::VertexBufferLayout<'static> = wgpu::VertexBufferLayout {
    array_stride: size_of::<LineVertex>() as u64,
    step_mode: wgpu::VertexStepMode::Vertex,
    attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Unorm8x4],
};

/// The clouds of all frames do not fit one buffer of this device.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error(
    "the clouds of all frames need {needed_bytes} bytes in one GPU buffer, more than this \
     device's {limit_bytes}; subsample the episode (umr convert --max-points N)"
)]
pub struct CloudTooLarge {
    /// Bytes the clouds need.
    pub needed_bytes: u64,
    /// The device's `max_buffer_size`.
    pub limit_bytes: u64,
}

struct Cloud {
    buffer: wgpu::Buffer,
    frames: usize,
    points_per_frame: usize,
}

struct OverlayBuffers {
    lines: Option<(wgpu::Buffer, u32)>,
    ghosts: Option<(wgpu::Buffer, u32)>,
    markers: Option<(wgpu::Buffer, u32)>,
}

/// Pipelines and buffers of the 3D view.
pub struct SceneRenderer {
    splat_pipeline: wgpu::RenderPipeline,
    marker_pipeline: wgpu::RenderPipeline,
    line_pipeline: wgpu::RenderPipeline,
    globals: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    cloud: Option<Cloud>,
    overlay: OverlayBuffers,
}

impl SceneRenderer {
    /// Create the pipelines for a colour target of `color_format` with `sample_count` samples
    /// and a [`DEPTH_FORMAT`] depth attachment.
    #[must_use]
    // One linear description of three pipelines; splitting it would only scatter it.
    #[allow(clippy::too_many_lines)]
    pub fn new(
        device: &wgpu::Device,
        color_format: wgpu::TextureFormat,
        sample_count: u32,
    ) -> Self {
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("umr scene"),
            source: wgpu::ShaderSource::Wgsl(include_str!("scene.wgsl").into()),
        });
        let bind_group_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("umr globals"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            }],
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("umr scene"),
            bind_group_layouts: &[Some(&bind_group_layout)],
            immediate_size: 0,
        });
        let globals = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("umr globals"),
            size: size_of::<Globals>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("umr globals"),
            layout: &bind_group_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: globals.as_entire_binding(),
            }],
        });
        let pipeline = |label: &str,
                        vs: &str,
                        fs: &str,
                        buffer: wgpu::VertexBufferLayout<'static>,
                        topology,
                        on_top: bool| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(&layout),
                vertex: wgpu::VertexState {
                    module: &shader,
                    entry_point: Some(vs),
                    compilation_options: wgpu::PipelineCompilationOptions::default(),
                    buffers: &[Some(buffer)],
                },
                primitive: wgpu::PrimitiveState {
                    topology,
                    ..wgpu::PrimitiveState::default()
                },
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: DEPTH_FORMAT,
                    depth_write_enabled: Some(!on_top),
                    depth_compare: Some(if on_top {
                        wgpu::CompareFunction::Always
                    } else {
                        wgpu::CompareFunction::Less
                    }),
                    stencil: wgpu::StencilState::default(),
                    bias: wgpu::DepthBiasState::default(),
                }),
                multisample: wgpu::MultisampleState {
                    count: sample_count,
                    ..wgpu::MultisampleState::default()
                },
                fragment: Some(wgpu::FragmentState {
                    module: &shader,
                    entry_point: Some(fs),
                    compilation_options: wgpu::PipelineCompilationOptions::default(),
                    targets: &[Some(wgpu::ColorTargetState {
                        format: color_format,
                        blend: None,
                        write_mask: wgpu::ColorWrites::ALL,
                    })],
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let strip = wgpu::PrimitiveTopology::TriangleStrip;
        Self {
            splat_pipeline: pipeline(
                "umr splats",
                "vs_point",
                "fs_splat",
                INSTANCE_LAYOUT,
                strip,
                false,
            ),
            marker_pipeline: pipeline(
                "umr markers",
                "vs_marker",
                "fs_splat",
                INSTANCE_LAYOUT,
                strip,
                true,
            ),
            line_pipeline: pipeline(
                "umr lines",
                "vs_line",
                "fs_line",
                LINE_LAYOUT,
                wgpu::PrimitiveTopology::LineList,
                false,
            ),
            globals,
            bind_group,
            cloud: None,
            overlay: OverlayBuffers {
                lines: None,
                ghosts: None,
                markers: None,
            },
        }
    }

    /// Upload every frame's points once (`frames · points_per_frame` instances, frame-major).
    /// Fails, keeping nothing uploaded, when they exceed the device's largest buffer (a WebGL2
    /// device may allow only 256 MiB).
    pub fn upload_cloud(
        &mut self,
        device: &wgpu::Device,
        instances: &[PointInstance],
        points_per_frame: usize,
    ) -> Result<(), CloudTooLarge> {
        self.cloud = None;
        if instances.is_empty() || points_per_frame == 0 {
            return Ok(());
        }
        let needed_bytes = size_of_val(instances) as u64;
        let limit_bytes = device.limits().max_buffer_size;
        if needed_bytes > limit_bytes {
            return Err(CloudTooLarge {
                needed_bytes,
                limit_bytes,
            });
        }
        let buffer = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("umr cloud (all frames)"),
            contents: bytemuck::cast_slice(instances),
            usage: wgpu::BufferUsages::VERTEX,
        });
        self.cloud = Some(Cloud {
            buffer,
            frames: instances.len() / points_per_frame,
            points_per_frame,
        });
        Ok(())
    }

    /// Replace the per-frame overlay (small buffers, rebuilt when the frame or horizon changes).
    pub fn set_overlay(&mut self, device: &wgpu::Device, overlay: &Overlay) {
        fn make<T: Pod>(
            device: &wgpu::Device,
            label: &str,
            data: &[T],
        ) -> Option<(wgpu::Buffer, u32)> {
            if data.is_empty() {
                return None;
            }
            let buffer = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents: bytemuck::cast_slice(data),
                usage: wgpu::BufferUsages::VERTEX,
            });
            Some((buffer, u32::try_from(data.len()).unwrap_or(u32::MAX)))
        }
        self.overlay = OverlayBuffers {
            lines: make(device, "umr lines", &overlay.lines),
            ghosts: make(device, "umr ghosts", &overlay.ghosts),
            markers: make(device, "umr markers", &overlay.markers),
        };
    }

    /// Write the camera and sizes.
    pub fn prepare(&self, queue: &wgpu::Queue, globals: &Globals) {
        queue.write_buffer(&self.globals, 0, bytemuck::bytes_of(globals));
    }

    /// Number of frames uploaded.
    #[must_use]
    pub fn uploaded_frames(&self) -> usize {
        self.cloud.as_ref().map_or(0, |c| c.frames)
    }

    /// Record the draws for `frame` into a pass whose targets match the pipelines.
    pub fn paint(&self, pass: &mut wgpu::RenderPass<'_>, frame: usize) {
        pass.set_bind_group(0, &self.bind_group, &[]);
        if let Some(cloud) = &self.cloud
            && frame < cloud.frames
        {
            let stride = size_of::<PointInstance>() as u64;
            let start = (frame * cloud.points_per_frame) as u64 * stride;
            let end = start + cloud.points_per_frame as u64 * stride;
            pass.set_pipeline(&self.splat_pipeline);
            pass.set_vertex_buffer(0, cloud.buffer.slice(start..end));
            pass.draw(
                0..4,
                0..u32::try_from(cloud.points_per_frame).unwrap_or(u32::MAX),
            );
        }
        if let Some((buffer, count)) = &self.overlay.ghosts {
            pass.set_pipeline(&self.splat_pipeline);
            pass.set_vertex_buffer(0, buffer.slice(..));
            pass.draw(0..4, 0..*count);
        }
        if let Some((buffer, count)) = &self.overlay.lines {
            pass.set_pipeline(&self.line_pipeline);
            pass.set_vertex_buffer(0, buffer.slice(..));
            pass.draw(0..*count, 0..1);
        }
        if let Some((buffer, count)) = &self.overlay.markers {
            pass.set_pipeline(&self.marker_pipeline);
            pass.set_vertex_buffer(0, buffer.slice(..));
            pass.draw(0..4, 0..*count);
        }
    }
}

/// The render targets of the 3D view: a single-sample colour texture (what is shown or read
/// back), an MSAA colour texture resolved into it when `samples > 1`, and a depth texture.
pub struct SceneTargets {
    /// Size in pixels.
    pub size: [u32; 2],
    /// The resolved colour texture.
    pub color: wgpu::Texture,
    msaa: Option<wgpu::TextureView>,
    resolve: wgpu::TextureView,
    depth: wgpu::TextureView,
}

impl SceneTargets {
    /// Create targets of `size` with `samples` MSAA samples; `color_usage` is added to the
    /// colour texture's `RENDER_ATTACHMENT` (e.g. `COPY_SRC` to read back, `TEXTURE_BINDING` to
    /// show in egui).
    #[must_use]
    pub fn new(
        device: &wgpu::Device,
        color_format: wgpu::TextureFormat,
        size: [u32; 2],
        samples: u32,
        color_usage: wgpu::TextureUsages,
    ) -> Self {
        let make = |label: &str, format, count, usage| {
            device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size: wgpu::Extent3d {
                    width: size[0],
                    height: size[1],
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: count,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
        };
        let view = |t: &wgpu::Texture| t.create_view(&wgpu::TextureViewDescriptor::default());
        let color = make(
            "umr color",
            color_format,
            1,
            wgpu::TextureUsages::RENDER_ATTACHMENT | color_usage,
        );
        let msaa = (samples > 1).then(|| {
            view(&make(
                "umr msaa",
                color_format,
                samples,
                wgpu::TextureUsages::RENDER_ATTACHMENT,
            ))
        });
        let depth = view(&make(
            "umr depth",
            DEPTH_FORMAT,
            samples,
            wgpu::TextureUsages::RENDER_ATTACHMENT,
        ));
        Self {
            size,
            resolve: view(&color),
            color,
            msaa,
            depth,
        }
    }

    /// Record one pass that clears to `background` and draws `frame` of `renderer`.
    pub fn record(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        renderer: &SceneRenderer,
        frame: usize,
        background: wgpu::Color,
    ) {
        let (view, resolve_target) = match &self.msaa {
            Some(m) => (m, Some(&self.resolve)),
            None => (&self.resolve, None),
        };
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("umr scene"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view,
                depth_slice: None,
                resolve_target,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(background),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &self.depth,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Discard,
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        renderer.paint(&mut pass, frame);
    }
}
