// UMR Studio 3D view: screen-space point splats (instanced quads, no storage buffers so it runs
// on WebGL2) and depth-tested line lists.

struct Globals {
    clip_from_world: mat4x4<f32>,
    viewport_px: vec2<f32>,
    point_size_px: f32,
    marker_size_px: f32,
};

@group(0) @binding(0) var<uniform> globals: Globals;

struct SplatOut {
    @builtin(position) position: vec4<f32>,
    @location(0) color: vec4<f32>,
    @location(1) corner: vec2<f32>,
};

fn splat(vertex_index: u32, center: vec3<f32>, color: vec4<f32>, size_px: f32) -> SplatOut {
    var corners = array<vec2<f32>, 4>(
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, -1.0), vec2<f32>(-1.0, 1.0), vec2<f32>(1.0, 1.0)
    );
    let corner = corners[vertex_index];
    let clip = globals.clip_from_world * vec4<f32>(center, 1.0);
    let offset = corner * size_px / globals.viewport_px * clip.w;
    var out: SplatOut;
    out.position = vec4<f32>(clip.xy + offset, clip.z, clip.w);
    out.color = color;
    out.corner = corner;
    return out;
}

@vertex
fn vs_point(@builtin(vertex_index) vertex_index: u32,
            @location(0) center: vec3<f32>,
            @location(1) color: vec4<f32>) -> SplatOut {
    return splat(vertex_index, center, color, globals.point_size_px);
}

@vertex
fn vs_marker(@builtin(vertex_index) vertex_index: u32,
             @location(0) center: vec3<f32>,
             @location(1) color: vec4<f32>) -> SplatOut {
    return splat(vertex_index, center, color, globals.marker_size_px);
}

@fragment
fn fs_splat(in: SplatOut) -> @location(0) vec4<f32> {
    // Outside the disc, or a hidden point (alpha 0: "foreground only").
    if dot(in.corner, in.corner) > 1.0 || in.color.a < 0.5 {
        discard;
    }
    return in.color;
}

struct LineOut {
    @builtin(position) position: vec4<f32>,
    @location(0) color: vec4<f32>,
};

@vertex
fn vs_line(@location(0) position: vec3<f32>, @location(1) color: vec4<f32>) -> LineOut {
    var out: LineOut;
    out.position = globals.clip_from_world * vec4<f32>(position, 1.0);
    out.color = color;
    return out;
}

@fragment
fn fs_line(in: LineOut) -> @location(0) vec4<f32> {
    return in.color;
}
