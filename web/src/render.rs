//! The 3D renderer: a custom wgpu paint callback inside egui.
//!
//! The scene is drawn in [`CallbackTrait::prepare`] into an offscreen (on GPUs 4x multisampled) colour
//! target with its own `Depth32Float` depth buffer, then copied into egui's render pass by a
//! full-viewport triangle in [`CallbackTrait::paint`]. Drawing offscreen makes the pipelines
//! independent of whether the host's render pass has a depth attachment (eframe's web runner
//! has one with `depth_buffer: 32`, the headless test renderer has none), so the browser and
//! the snapshot tests run the very same code.

use std::sync::Arc;

use bytemuck::{Pod, Zeroable};
use egui::{PaintCallbackInfo, Rect};
use egui_wgpu::{CallbackResources, CallbackTrait, ScreenDescriptor, wgpu};
use wgpu::util::DeviceExt as _;

use crate::mesh::{Mesh, Vertex};

/// Depth format of the offscreen pass.
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// Colour format of the offscreen pass (gamma-space, like egui's own targets).
const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
/// Multisampling of the offscreen pass on a GPU; software rasterizers (SwiftShader,
/// llvmpipe) draw without it, as it costs them most of the frame.
const GPU_SAMPLES: u32 = 4;

const SCENE_SHADER: &str = r"
struct Uniforms { view_proj: mat4x4<f32>, light: vec4<f32> };
@group(0) @binding(0) var<uniform> u: Uniforms;
struct Out { @builtin(position) pos: vec4<f32>, @location(0) color: vec4<f32>, @location(1) normal: vec3<f32> };
@vertex fn vs(@location(0) pos: vec3<f32>, @location(1) normal: vec3<f32>, @location(2) color: vec4<f32>) -> Out {
    var o: Out;
    o.pos = u.view_proj * vec4<f32>(pos, 1.0);
    o.color = color;
    o.normal = normal;
    return o;
}
@fragment fn fs(i: Out) -> @location(0) vec4<f32> {
    let len = length(i.normal);
    let n = i.normal / max(len, 1e-6);
    let diffuse = 0.55 + 0.45 * abs(dot(n, u.light.xyz));
    let shade = select(1.0, diffuse, len > 0.5);
    return vec4<f32>(i.color.rgb * shade, i.color.a);
}
";

const BLIT_SHADER: &str = r"
@group(0) @binding(0) var tex: texture_2d<f32>;
@group(0) @binding(1) var samp: sampler;
struct Out { @builtin(position) pos: vec4<f32>, @location(0) uv: vec2<f32> };
@vertex fn vs(@builtin(vertex_index) i: u32) -> Out {
    let x = f32(i32(i & 1u) * 4 - 1);
    let y = f32(i32(i >> 1u) * 4 - 1);
    var o: Out;
    o.pos = vec4<f32>(x, y, 0.0, 1.0);
    o.uv = vec2<f32>((x + 1.0) * 0.5, (1.0 - y) * 0.5);
    return o;
}
@fragment fn fs(i: Out) -> @location(0) vec4<f32> {
    return textureSample(tex, samp, i.uv);
}
";

#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
struct Uniforms {
    view_proj: [[f32; 4]; 4],
    light: [f32; 4],
}

/// The meshes of a frame with their versions: the GPU buffers of each are rebuilt only when
/// its version changes.
#[derive(Debug, Clone)]
pub struct Frame3d {
    /// The scene's geometry (large: rebuilt when the scene or the look changes).
    pub mesh: Arc<Mesh>,
    /// Changes whenever `mesh` does.
    pub version: u64,
    /// Geometry that follows the pointer (small: a knot being dragged), drawn over `mesh`.
    pub overlay: Arc<Mesh>,
    /// Changes whenever `overlay` does.
    pub overlay_version: u64,
    /// Column-major view-projection matrix.
    pub view_proj: [[f32; 4]; 4],
    /// Background colour (sRGB).
    pub clear: [u8; 4],
}

/// Offscreen targets of one size.
struct Targets {
    size: [u32; 2],
    /// The multisampled target resolved into `resolved`; `None` draws into `resolved` directly.
    msaa: Option<wgpu::TextureView>,
    resolved: wgpu::TextureView,
    depth: wgpu::TextureView,
    blit_group: wgpu::BindGroup,
}

/// Uploaded geometry.
struct Buffers {
    version: u64,
    tri_vertices: Option<wgpu::Buffer>,
    tri_indices: Option<wgpu::Buffer>,
    tri_count: u32,
    lines: Option<wgpu::Buffer>,
    line_count: u32,
}

/// The GPU state of the 3D view, kept in egui-wgpu's callback resources.
pub struct Renderer3d {
    samples: u32,
    triangles: wgpu::RenderPipeline,
    lines: wgpu::RenderPipeline,
    blit: wgpu::RenderPipeline,
    uniforms: wgpu::Buffer,
    uniform_group: wgpu::BindGroup,
    blit_layout: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
    targets: Option<Targets>,
    buffers: Option<Buffers>,
    overlay: Option<Buffers>,
}

/// Creates the 3D renderer and stores it in `render_state`'s callback resources. Call once,
/// before the first frame.
pub fn install(render_state: &egui_wgpu::RenderState) {
    let software = render_state.adapter.get_info().device_type == wgpu::DeviceType::Cpu;
    let samples = if software { 1 } else { GPU_SAMPLES };
    let renderer = Renderer3d::new(&render_state.device, render_state.target_format, samples);
    render_state
        .renderer
        .write()
        .callback_resources
        .insert(renderer);
}

impl Renderer3d {
    fn new(device: &wgpu::Device, target_format: wgpu::TextureFormat, samples: u32) -> Renderer3d {
        let scene_shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("flyknot scene"),
            source: wgpu::ShaderSource::Wgsl(SCENE_SHADER.into()),
        });
        let blit_shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("flyknot blit"),
            source: wgpu::ShaderSource::Wgsl(BLIT_SHADER.into()),
        });
        let uniform_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("flyknot uniforms"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            }],
        });
        let uniforms = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("flyknot uniforms"),
            size: std::mem::size_of::<Uniforms>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let uniform_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("flyknot uniforms"),
            layout: &uniform_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: uniforms.as_entire_binding(),
            }],
        });
        let scene_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("flyknot scene"),
            bind_group_layouts: &[Some(&uniform_layout)],
            immediate_size: 0,
        });
        let attributes = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Unorm8x4];
        let vertex_layout = wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<Vertex>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &attributes,
        };
        let scene_pipeline = |topology, label| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(&scene_layout),
                vertex: wgpu::VertexState {
                    module: &scene_shader,
                    entry_point: Some("vs"),
                    compilation_options: Default::default(),
                    buffers: &[Some(vertex_layout.clone())],
                },
                primitive: wgpu::PrimitiveState {
                    topology,
                    ..Default::default()
                },
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: DEPTH_FORMAT,
                    depth_write_enabled: Some(true),
                    depth_compare: Some(wgpu::CompareFunction::LessEqual),
                    stencil: Default::default(),
                    bias: Default::default(),
                }),
                multisample: wgpu::MultisampleState {
                    count: samples,
                    ..Default::default()
                },
                fragment: Some(wgpu::FragmentState {
                    module: &scene_shader,
                    entry_point: Some("fs"),
                    compilation_options: Default::default(),
                    targets: &[Some(wgpu::ColorTargetState {
                        format: COLOR_FORMAT,
                        blend: Some(wgpu::BlendState::ALPHA_BLENDING),
                        write_mask: wgpu::ColorWrites::ALL,
                    })],
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let triangles = scene_pipeline(wgpu::PrimitiveTopology::TriangleList, "flyknot triangles");
        let lines = scene_pipeline(wgpu::PrimitiveTopology::LineList, "flyknot lines");
        let blit_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("flyknot blit"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: true },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                    count: None,
                },
            ],
        });
        let blit_pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("flyknot blit"),
            bind_group_layouts: &[Some(&blit_layout)],
            immediate_size: 0,
        });
        let blit = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("flyknot blit"),
            layout: Some(&blit_pipeline_layout),
            vertex: wgpu::VertexState {
                module: &blit_shader,
                entry_point: Some("vs"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            primitive: Default::default(),
            depth_stencil: None,
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &blit_shader,
                entry_point: Some("fs"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format: target_format,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        });
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("flyknot blit"),
            ..Default::default()
        });
        Renderer3d {
            samples,
            triangles,
            lines,
            blit,
            uniforms,
            uniform_group,
            blit_layout,
            sampler,
            targets: None,
            buffers: None,
            overlay: None,
        }
    }

    fn ensure_targets(&mut self, device: &wgpu::Device, size: [u32; 2]) {
        let stale = self.targets.as_ref().is_none_or(|t| t.size != size);
        if stale {
            let texture = |label, format, samples, usage| {
                device
                    .create_texture(&wgpu::TextureDescriptor {
                        label: Some(label),
                        size: wgpu::Extent3d {
                            width: size[0],
                            height: size[1],
                            depth_or_array_layers: 1,
                        },
                        mip_level_count: 1,
                        sample_count: samples,
                        dimension: wgpu::TextureDimension::D2,
                        format,
                        usage,
                        view_formats: &[],
                    })
                    .create_view(&Default::default())
            };
            let attach = wgpu::TextureUsages::RENDER_ATTACHMENT;
            let resolved = texture(
                "flyknot resolved",
                COLOR_FORMAT,
                1,
                attach | wgpu::TextureUsages::TEXTURE_BINDING,
            );
            let blit_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("flyknot blit"),
                layout: &self.blit_layout,
                entries: &[
                    wgpu::BindGroupEntry {
                        binding: 0,
                        resource: wgpu::BindingResource::TextureView(&resolved),
                    },
                    wgpu::BindGroupEntry {
                        binding: 1,
                        resource: wgpu::BindingResource::Sampler(&self.sampler),
                    },
                ],
            });
            self.targets = Some(Targets {
                size,
                msaa: (self.samples > 1)
                    .then(|| texture("flyknot msaa", COLOR_FORMAT, self.samples, attach)),
                resolved,
                depth: texture("flyknot depth", DEPTH_FORMAT, self.samples, attach),
                blit_group,
            });
        }
    }

    /// Uploads the frame's meshes whose versions changed.
    fn upload(&mut self, device: &wgpu::Device, frame: &Frame3d) {
        Buffers::refresh(&mut self.buffers, device, &frame.mesh, frame.version);
        Buffers::refresh(
            &mut self.overlay,
            device,
            &frame.overlay,
            frame.overlay_version,
        );
    }

    /// Draws uploaded buffers into `pass` (its bind group set).
    fn draw(&self, pass: &mut wgpu::RenderPass<'_>, b: &Buffers) {
        if let (Some(v), Some(i)) = (&b.tri_vertices, &b.tri_indices) {
            pass.set_pipeline(&self.triangles);
            pass.set_vertex_buffer(0, v.slice(..));
            pass.set_index_buffer(i.slice(..), wgpu::IndexFormat::Uint32);
            pass.draw_indexed(0..b.tri_count, 0, 0..1);
        }
        if let Some(l) = &b.lines {
            pass.set_pipeline(&self.lines);
            pass.set_vertex_buffer(0, l.slice(..));
            pass.draw(0..b.line_count, 0..1);
        }
    }
}

impl Buffers {
    /// Replaces `slot` with the buffers of `mesh` unless they are of `version` already.
    fn refresh(slot: &mut Option<Buffers>, device: &wgpu::Device, mesh: &Mesh, version: u64) {
        if slot.as_ref().is_some_and(|b| b.version == version) {
            return;
        }
        let buffer = |label, contents: &[u8], usage| {
            (!contents.is_empty()).then(|| {
                device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some(label),
                    contents,
                    usage,
                })
            })
        };
        *slot = Some(Buffers {
            version,
            tri_vertices: buffer(
                "flyknot triangle vertices",
                bytemuck::cast_slice(&mesh.tri_vertices),
                wgpu::BufferUsages::VERTEX,
            ),
            tri_indices: buffer(
                "flyknot triangle indices",
                bytemuck::cast_slice(&mesh.tri_indices),
                wgpu::BufferUsages::INDEX,
            ),
            tri_count: u32::try_from(mesh.tri_indices.len()).unwrap_or(0),
            lines: buffer(
                "flyknot lines",
                bytemuck::cast_slice(&mesh.lines),
                wgpu::BufferUsages::VERTEX,
            ),
            line_count: u32::try_from(mesh.lines.len()).unwrap_or(0),
        });
    }
}

/// The paint callback of one frame of the 3D view.
pub struct SceneCallback {
    /// What to draw.
    pub frame: Frame3d,
    /// The view's rectangle (points).
    pub rect: Rect,
}

/// The size in pixels egui gives the viewport of a callback covering `rect`.
pub fn viewport_px(rect: Rect, pixels_per_point: f32) -> [u32; 2] {
    let px = |a: f32, b: f32| {
        ((b * pixels_per_point).round() - (a * pixels_per_point).round()).max(1.0) as u32
    };
    [px(rect.min.x, rect.max.x), px(rect.min.y, rect.max.y)]
}

impl CallbackTrait for SceneCallback {
    fn prepare(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        screen: &ScreenDescriptor,
        encoder: &mut wgpu::CommandEncoder,
        resources: &mut CallbackResources,
    ) -> Vec<wgpu::CommandBuffer> {
        let Some(r) = resources.get_mut::<Renderer3d>() else {
            return Vec::new();
        };
        let light = nalgebra::Vector3::new(0.3f32, -0.5, 0.8).normalize();
        let uniforms = Uniforms {
            view_proj: self.frame.view_proj,
            light: [light.x, light.y, light.z, 0.0],
        };
        queue.write_buffer(&r.uniforms, 0, bytemuck::bytes_of(&uniforms));
        r.upload(device, &self.frame);
        let size = viewport_px(self.rect, screen.pixels_per_point);
        r.ensure_targets(device, size);
        let Some(targets) = &r.targets else {
            return Vec::new();
        };
        let c = self.frame.clear.map(|x| f64::from(x) / 255.0);
        let (view, resolve_target) = match &targets.msaa {
            Some(msaa) => (msaa, Some(&targets.resolved)),
            None => (&targets.resolved, None),
        };
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("flyknot scene"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view,
                resolve_target,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color {
                        r: c[0],
                        g: c[1],
                        b: c[2],
                        a: c[3],
                    }),
                    store: if resolve_target.is_some() {
                        wgpu::StoreOp::Discard
                    } else {
                        wgpu::StoreOp::Store
                    },
                },
                depth_slice: None,
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &targets.depth,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Discard,
                }),
                stencil_ops: None,
            }),
            ..Default::default()
        });
        pass.set_bind_group(0, &r.uniform_group, &[]);
        for b in [&r.buffers, &r.overlay].into_iter().flatten() {
            r.draw(&mut pass, b);
        }
        Vec::new()
    }

    fn paint(
        &self,
        _info: PaintCallbackInfo,
        pass: &mut wgpu::RenderPass<'static>,
        resources: &CallbackResources,
    ) {
        let Some(r) = resources.get::<Renderer3d>() else {
            return;
        };
        let Some(t) = &r.targets else {
            return;
        };
        pass.set_pipeline(&r.blit);
        pass.set_bind_group(0, &t.blit_group, &[]);
        pass.draw(0..3, 0..1);
    }
}
