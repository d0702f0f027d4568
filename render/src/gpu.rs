//! The wgpu side: adapter, device, the scene pipeline and the sun's
//! depth-only shadow pipeline, offscreen targets and read-back.
//!
//! Headless: no window, no surface. On a machine without a GPU it runs on
//! Mesa's software Vulkan (lavapipe) or, failing that, GL through EGL. In one
//! submission a day or dusk frame first draws the sun's shadow map, then
//! every frame is rendered twice: the whole scene (colour, ids, depth) and
//! the deer alone (ids), so each deer's visible fraction is known.
//! This module draws what it is given; it never decides what is in a scene.

use crate::mesh::{Mesh, Tile, Vertex};
use bytemuck::{Pod, Zeroable};
use guard_core::camera::Camera;
use wgpu::util::DeviceExt;

/// Why rendering failed.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// No graphics adapter at all.
    #[error(
        "no graphics adapter GUARD can render with ({0}). GUARD renders offscreen on a Vulkan driver \
         (or a GL one that can draw to R32Float targets); on a machine without a GPU install Mesa's software Vulkan: \
         `apt-get install mesa-vulkan-drivers libvulkan1` (scripts/setup.sh does this)"
    )]
    NoAdapter(String),
    /// The adapter refused the device.
    #[error("the graphics adapter '{adapter}' refused a device: {reason}")]
    Device {
        /// Adapter name.
        adapter: String,
        /// What it said.
        reason: String,
    },
    /// A frame could not be read back.
    #[error("reading the frame back failed: {0}")]
    Readback(String),
    /// A size the renderer cannot make.
    #[error("image size {0} x {1} is out of range (16..=4096 pixels a side)")]
    Size(u32, u32),
    /// A supersampling factor the renderer cannot draw.
    #[error(
        "supersampling {factor} x {factor} would draw {side_px} pixels a side; at most {max_px} (a factor of 1 or more, smaller for large frames)"
    )]
    Supersample {
        /// The factor asked for.
        factor: u32,
        /// The side it would draw.
        side_px: u32,
        /// The largest side drawn.
        max_px: u32,
    },
    /// A field of view the renderer cannot make.
    #[error("horizontal field of view {0} degrees is out of range (1..170)")]
    FieldOfView(f64),
    /// Writing an output file failed.
    #[error("{path}: {reason}")]
    Io {
        /// File.
        path: String,
        /// Why.
        reason: String,
    },
}

/// Shader globals (see `shader.wgsl`).
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub(crate) struct Globals {
    pub view_proj: [[f32; 4]; 4],
    pub cam_pos: [f32; 4],
    pub cam_fwd: [f32; 4],
    pub sun_dir: [f32; 4],
    pub sun_color: [f32; 4],
    pub ambient: [f32; 4],
    pub fog: [f32; 4],
    pub params: [f32; 4],
    /// World to the sun's shadow map (clip space).
    pub shadow_view_proj: [[f32; 4]; 4],
    /// x: sun shadows on (0/1), y: one shadow-map texel in uv, z: depth bias.
    pub shadow: [f32; 4],
}

/// Side of the sun's shadow map, texels.
const SHADOW_PX: u32 = 2048;
/// Half side of the ground square the shadow map covers, metres.
const SHADOW_HALF_M: f32 = 45.0;

/// The sun's orthographic view of the square around where `cam` looks (the
/// ground point on its axis, at most 20 m ahead), or `None` when the sun is
/// too low to cast shadows worth drawing.
fn shadow_view_proj(cam: &Camera, sun: glam::Vec3) -> Option<glam::Mat4> {
    if sun.z < 0.05 {
        return None;
    }
    let c = cam.centre().as_vec3();
    let fwd = cam.axes().2.as_vec3();
    let flat = fwd.truncate().normalize_or_zero();
    let ahead = if fwd.z < -1e-3 {
        (c.z / -fwd.z * fwd.truncate().length()).min(20.0)
    } else {
        20.0
    };
    let centre = (c.truncate() + flat * ahead).extend(0.0);
    let up = if sun.truncate().length() < 1e-3 {
        glam::Vec3::Y
    } else {
        glam::Vec3::Z
    };
    let view = glam::camera::rh::view::look_at_mat4(centre + sun * 400.0, centre, up);
    let h = SHADOW_HALF_M;
    Some(glam::camera::rh::proj::directx::orthographic(-h, h, -h, h, 1.0, 800.0) * view)
}

/// Near and far planes, metres.
const NEAR_M: f32 = 0.05;
const FAR_M: f32 = 3000.0;

/// The clip-space matrix that puts world points exactly where
/// [`Camera::project`] says: pixel u = W/2 + f x/z, row v = H/2 + f y/z in
/// the camera's (right, down, forward) frame.
pub(crate) fn view_proj(cam: &Camera) -> [[f32; 4]; 4] {
    let intr = cam.intrinsics();
    let (w, h) = (f64::from(intr.width_px), f64::from(intr.height_px));
    let f = intr.focal_px();
    let (r, d, fw) = cam.axes();
    let c = cam.centre();
    let (near, far) = (f64::from(NEAR_M), f64::from(FAR_M));
    let sx = 2.0 * f / w;
    let sy = -2.0 * f / h;
    let a = far / (far - near);
    // Rows of the 4x4 (clip = M * [p, 1]).
    let row = |v: glam::DVec3, s: f64, off: f64| [v.x * s, v.y * s, v.z * s, -v.dot(c) * s + off];
    let rx = row(r, sx, 0.0);
    let ry = row(d, sy, 0.0);
    let rz = row(fw, a, -a * near);
    let rw = row(fw, 1.0, 0.0);
    // Column-major for WGSL.
    let mut m = [[0.0f32; 4]; 4];
    for col in 0..4 {
        m[col] = [
            rx[col] as f32,
            ry[col] as f32,
            rz[col] as f32,
            rw[col] as f32,
        ];
    }
    m
}

/// Tile side for culling static meshes, metres.
const TILE_M: f32 = 8.0;

/// A mesh uploaded once and drawn in many frames (the farm), in tiles that
/// are skipped when outside the view.
pub struct StaticMesh {
    buffer: Option<wgpu::Buffer>,
    tiles: Vec<Tile>,
}

/// Tiles whose boxes may be in view, nearest first (so the depth test
/// rejects hidden fragments before they are shaded), with tiles larger than
/// the view's reach (the land around the farm) last.
fn visible_tiles<'t>(cam: &Camera, tiles: &'t [Tile]) -> Vec<&'t Tile> {
    let c = cam.centre().as_vec3();
    let mut v: Vec<(bool, f32, &Tile)> = tiles
        .iter()
        .filter(|t| box_in_view(cam, t.min, t.max))
        .map(|t| {
            let huge = (t.max - t.min).truncate().max_element() > 4.0 * TILE_M;
            let nearest = c.clamp(t.min, t.max).distance(c);
            (huge, nearest, t)
        })
        .collect();
    v.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
    v.into_iter().map(|(_, _, t)| t).collect()
}

/// Whether any part of the box `min..max` can be in `cam`'s view: false
/// only when all eight corners lie outside one plane of the view frustum.
pub(crate) fn box_in_view(cam: &Camera, min: glam::Vec3, max: glam::Vec3) -> bool {
    let intr = cam.intrinsics();
    let f = intr.focal_px();
    let (r, d, fw) = cam.axes();
    let (tx, ty) = (
        f64::from(intr.width_px) / (2.0 * f),
        f64::from(intr.height_px) / (2.0 * f),
    );
    let planes = [r + fw * tx, -r + fw * tx, d + fw * ty, -d + fw * ty, fw];
    let c = cam.centre();
    let corners = (0..8).map(|k| {
        glam::DVec3::new(
            f64::from(if k & 1 == 0 { min.x } else { max.x }),
            f64::from(if k & 2 == 0 { min.y } else { max.y }),
            f64::from(if k & 4 == 0 { min.z } else { max.z }),
        ) - c
    });
    let corners: Vec<glam::DVec3> = corners.collect();
    planes
        .iter()
        .all(|n| corners.iter().any(|p| p.dot(*n) >= -1e-6))
}

/// Whether any part of a tile's box falls inside the shadow map's square.
fn in_shadow_map(m: &glam::Mat4, t: &Tile) -> bool {
    let (mut lo, mut hi) = (
        glam::Vec2::splat(f32::INFINITY),
        glam::Vec2::splat(f32::NEG_INFINITY),
    );
    for k in 0..8 {
        let p = glam::Vec3::new(
            if k & 1 == 0 { t.min.x } else { t.max.x },
            if k & 2 == 0 { t.min.y } else { t.max.y },
            if k & 4 == 0 { t.min.z } else { t.max.z },
        );
        let q = m.project_point3(p).truncate();
        lo = lo.min(q);
        hi = hi.max(q);
    }
    lo.x <= 1.0 && hi.x >= -1.0 && lo.y <= 1.0 && hi.y >= -1.0
}

/// The pixels of one frame, as read back.
pub struct RawFrame {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// sRGB colour, 3 bytes a pixel, rows top to bottom.
    pub rgb: Vec<u8>,
    /// [`crate::mesh::Id`] bits a pixel.
    pub ids: Vec<u32>,
    /// Depth along the optical axis, metres; 0 where nothing was hit.
    pub depth: Vec<f32>,
    /// Ids with only the deer drawn.
    pub ids_alone: Vec<u32>,
}

struct Targets {
    color: wgpu::Texture,
    id: wgpu::Texture,
    depth_m: wgpu::Texture,
    zbuf: wgpu::Texture,
    readback: wgpu::Buffer,
    row_bytes: u32,
}

/// The renderer: one device and pipeline, targets of one size.
pub struct Gpu {
    device: wgpu::Device,
    queue: wgpu::Queue,
    pipeline: wgpu::RenderPipeline,
    /// Depth only, from the sun, into `shadow_map`.
    shadow_pipeline: wgpu::RenderPipeline,
    globals: wgpu::Buffer,
    bind: wgpu::BindGroup,
    /// The globals alone, for the shadow pass.
    shadow_bind: wgpu::BindGroup,
    shadow_map: wgpu::TextureView,
    targets: Targets,
    width: u32,
    height: u32,
    adapter: String,
}

const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;
const ID_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R32Uint;
const DEPTH_M_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R32Float;
const ZBUF_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

impl Gpu {
    /// A renderer for `width` x `height` frames on the first adapter found
    /// (Vulkan, then GL).
    pub fn new(width: u32, height: u32) -> Result<Gpu, RenderError> {
        if !(16..=crate::MAX_DRAWN_SIDE_PX).contains(&width)
            || !(16..=crate::MAX_DRAWN_SIDE_PX).contains(&height)
        {
            return Err(RenderError::Size(width, height));
        }
        pollster::block_on(Self::new_async(width, height))
    }

    async fn new_async(width: u32, height: u32) -> Result<Gpu, RenderError> {
        // Vulkan first (lavapipe where there is no GPU); GL through EGL only
        // when no Vulkan adapter is found, since probing EGL prints noise.
        let mut errors = Vec::new();
        let mut found = None;
        for backends in [wgpu::Backends::VULKAN, wgpu::Backends::GL] {
            let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
            desc.backends = backends;
            desc.flags = wgpu::InstanceFlags::empty();
            let instance = wgpu::Instance::new(desc);
            match instance
                .request_adapter(&wgpu::RequestAdapterOptions {
                    power_preference: wgpu::PowerPreference::HighPerformance,
                    force_fallback_adapter: false,
                    compatible_surface: None,
                    apply_limit_buckets: false,
                })
                .await
            {
                // An adapter that cannot draw the depth-in-metres target
                // (Mesa's GL fall-back, say) would fail wgpu's validation
                // mid-frame: skip it, and say why.
                Ok(a)
                    if !a
                        .get_texture_format_features(DEPTH_M_FORMAT)
                        .allowed_usages
                        .contains(wgpu::TextureUsages::RENDER_ATTACHMENT) =>
                {
                    let info = a.get_info();
                    errors.push(format!(
                        "{backends:?}: '{}' ({}) cannot render to {DEPTH_M_FORMAT:?}",
                        info.name, info.driver
                    ));
                }
                Ok(a) => {
                    found = Some(a);
                    break;
                }
                Err(e) => errors.push(format!("{backends:?}: {e}")),
            }
        }
        let adapter = found.ok_or_else(|| RenderError::NoAdapter(errors.join("; ")))?;
        let info = adapter.get_info();
        let name = format!("{} ({:?}, {})", info.name, info.backend, info.driver);
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("guard-render"),
                required_features: wgpu::Features::empty(),
                required_limits: wgpu::Limits::downlevel_defaults()
                    .using_resolution(adapter.limits()),
                experimental_features: wgpu::ExperimentalFeatures::disabled(),
                memory_hints: wgpu::MemoryHints::Performance,
                trace: wgpu::Trace::Off,
            })
            .await
            .map_err(|e| RenderError::Device {
                adapter: name.clone(),
                reason: e.to_string(),
            })?;
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("guard shader"),
            source: wgpu::ShaderSource::Wgsl(include_str!("shader.wgsl").into()),
        });
        let uniform = wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        };
        let bgl = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("globals and shadow map"),
            entries: &[
                uniform,
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Depth,
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 2,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Comparison),
                    count: None,
                },
            ],
        });
        let shadow_bgl = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("globals"),
            entries: &[uniform],
        });
        let globals = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("globals"),
            size: std::mem::size_of::<Globals>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let shadow_tex = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("shadow map"),
            size: wgpu::Extent3d {
                width: SHADOW_PX,
                height: SHADOW_PX,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: ZBUF_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
            view_formats: &[],
        });
        let shadow_map = shadow_tex.create_view(&Default::default());
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("shadow"),
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            compare: Some(wgpu::CompareFunction::LessEqual),
            ..Default::default()
        });
        let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("globals and shadow map"),
            layout: &bgl,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: globals.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::TextureView(&shadow_map),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: wgpu::BindingResource::Sampler(&sampler),
                },
            ],
        });
        let shadow_bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("globals"),
            layout: &shadow_bgl,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: globals.as_entire_binding(),
            }],
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("guard layout"),
            bind_group_layouts: &[Some(&bgl)],
            immediate_size: 0,
        });
        let shadow_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("shadow layout"),
            bind_group_layouts: &[Some(&shadow_bgl)],
            immediate_size: 0,
        });
        let attrs = wgpu::vertex_attr_array![
            0 => Float32x3, 1 => Float32x3, 2 => Float32x3, 3 => Uint32, 4 => Uint32
        ];
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("guard pipeline"),
            layout: Some(&layout),
            vertex: wgpu::VertexState {
                module: &shader,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &[Some(wgpu::VertexBufferLayout {
                    array_stride: std::mem::size_of::<Vertex>() as u64,
                    step_mode: wgpu::VertexStepMode::Vertex,
                    attributes: &attrs,
                })],
            },
            primitive: wgpu::PrimitiveState {
                topology: wgpu::PrimitiveTopology::TriangleList,
                front_face: wgpu::FrontFace::Ccw,
                cull_mode: Some(wgpu::Face::Back),
                ..Default::default()
            },
            depth_stencil: Some(wgpu::DepthStencilState {
                format: ZBUF_FORMAT,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::Less),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &shader,
                entry_point: Some("fs_main"),
                compilation_options: Default::default(),
                targets: &[
                    Some(COLOR_FORMAT.into()),
                    Some(ID_FORMAT.into()),
                    Some(DEPTH_M_FORMAT.into()),
                ],
            }),
            multiview_mask: None,
            cache: None,
        });
        let shadow_pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("shadow pipeline"),
            layout: Some(&shadow_layout),
            vertex: wgpu::VertexState {
                module: &shader,
                entry_point: Some("vs_shadow"),
                compilation_options: Default::default(),
                buffers: &[Some(wgpu::VertexBufferLayout {
                    array_stride: std::mem::size_of::<Vertex>() as u64,
                    step_mode: wgpu::VertexStepMode::Vertex,
                    attributes: &attrs,
                })],
            },
            primitive: wgpu::PrimitiveState {
                topology: wgpu::PrimitiveTopology::TriangleList,
                cull_mode: None,
                ..Default::default()
            },
            depth_stencil: Some(wgpu::DepthStencilState {
                format: ZBUF_FORMAT,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::Less),
                stencil: Default::default(),
                bias: wgpu::DepthBiasState {
                    constant: 2,
                    slope_scale: 2.0,
                    clamp: 0.0,
                },
            }),
            multisample: Default::default(),
            fragment: None,
            multiview_mask: None,
            cache: None,
        });
        let targets = Self::targets(&device, width, height);
        Ok(Gpu {
            device,
            queue,
            pipeline,
            shadow_pipeline,
            globals,
            bind,
            shadow_bind,
            shadow_map,
            targets,
            width,
            height,
            adapter: name,
        })
    }

    fn targets(device: &wgpu::Device, width: u32, height: u32) -> Targets {
        let tex = |label: &str, format: wgpu::TextureFormat| {
            device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size: wgpu::Extent3d {
                    width,
                    height,
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
                view_formats: &[],
            })
        };
        let row_bytes = (width * 4).div_ceil(256) * 256;
        let readback = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: u64::from(row_bytes) * u64::from(height) * 4,
            usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
            mapped_at_creation: false,
        });
        Targets {
            color: tex("color", COLOR_FORMAT),
            id: tex("id", ID_FORMAT),
            depth_m: tex("depth m", DEPTH_M_FORMAT),
            zbuf: tex("zbuf", ZBUF_FORMAT),
            readback,
            row_bytes,
        }
    }

    /// The adapter in use, e.g. "llvmpipe (LLVM 15.0.6, 256 bits) (Vulkan, llvmpipe)".
    pub fn adapter(&self) -> &str {
        &self.adapter
    }

    /// Uploads a mesh to be drawn in many frames, tiled for culling.
    pub fn upload(&self, mesh: &Mesh) -> StaticMesh {
        let (mesh, tiles) = mesh.tiled(TILE_M);
        self.upload_tiles(&mesh, tiles)
    }

    fn upload_tiles(&self, mesh: &Mesh, tiles: Vec<Tile>) -> StaticMesh {
        if mesh.vertices.is_empty() {
            return StaticMesh {
                buffer: None,
                tiles: Vec::new(),
            };
        }
        let buffer = self
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("mesh"),
                contents: bytemuck::cast_slice(&mesh.vertices),
                usage: wgpu::BufferUsages::VERTEX,
            });
        StaticMesh {
            buffer: Some(buffer),
            tiles,
        }
    }

    /// Renders `statics` and `deer` seen by `cam` with `globals`, and the
    /// deer alone, and reads everything back.
    pub(crate) fn render(
        &self,
        statics: &[&StaticMesh],
        deer: &Mesh,
        cam: &Camera,
        mut globals: Globals,
        clear: [f64; 3],
    ) -> Result<RawFrame, RenderError> {
        globals.view_proj = view_proj(cam);
        let sun = glam::Vec3::new(globals.sun_dir[0], globals.sun_dir[1], globals.sun_dir[2]);
        let shadow = if globals.params[0] > 0.5 {
            None // night: the illuminator sits at the lens, its shadows hidden
        } else {
            shadow_view_proj(cam, sun)
        };
        if let Some(m) = shadow {
            globals.shadow_view_proj = m.to_cols_array_2d();
            globals.shadow = [1.0, 1.0 / SHADOW_PX as f32, 0.0005, 0.0];
        }
        self.queue
            .write_buffer(&self.globals, 0, bytemuck::bytes_of(&globals));
        let n = deer.vertices.len() as u32;
        let deer_mesh = self.upload_tiles(
            deer,
            vec![Tile {
                min: glam::Vec3::ZERO,
                max: glam::Vec3::ZERO,
                vertices: 0..n,
            }],
        );
        let t = &self.targets;
        let views = [
            t.color.create_view(&Default::default()),
            t.id.create_view(&Default::default()),
            t.depth_m.create_view(&Default::default()),
        ];
        let zview = t.zbuf.create_view(&Default::default());
        let mut enc = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("frame"),
            });
        let plane = u64::from(t.row_bytes) * u64::from(self.height);
        if let Some(m) = shadow {
            let mut rp = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("sun shadow"),
                color_attachments: &[],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &self.shadow_map,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Store,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            rp.set_pipeline(&self.shadow_pipeline);
            rp.set_bind_group(0, &self.shadow_bind, &[]);
            for mesh in statics.iter().copied().chain([&deer_mesh]) {
                let Some(b) = &mesh.buffer else { continue };
                rp.set_vertex_buffer(0, b.slice(..));
                for t in &mesh.tiles {
                    if std::ptr::eq(mesh, &deer_mesh) || in_shadow_map(&m, t) {
                        rp.draw(t.vertices.clone(), 0..1);
                    }
                }
            }
        }
        for (pass, meshes) in [
            (
                0u64,
                statics
                    .iter()
                    .copied()
                    .chain([&deer_mesh])
                    .collect::<Vec<_>>(),
            ),
            (1u64, vec![&deer_mesh]),
        ] {
            {
                let clear_color = wgpu::Color {
                    r: clear[0],
                    g: clear[1],
                    b: clear[2],
                    a: 1.0,
                };
                fn att(
                    v: &wgpu::TextureView,
                    c: wgpu::Color,
                ) -> Option<wgpu::RenderPassColorAttachment<'_>> {
                    Some(wgpu::RenderPassColorAttachment {
                        view: v,
                        depth_slice: None,
                        resolve_target: None,
                        ops: wgpu::Operations {
                            load: wgpu::LoadOp::Clear(c),
                            store: wgpu::StoreOp::Store,
                        },
                    })
                }
                let zero = wgpu::Color::TRANSPARENT;
                let colors = [
                    att(&views[0], clear_color),
                    att(&views[1], zero),
                    att(&views[2], zero),
                ];
                let mut rp = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: Some("scene"),
                    color_attachments: &colors,
                    depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                        view: &zview,
                        depth_ops: Some(wgpu::Operations {
                            load: wgpu::LoadOp::Clear(1.0),
                            store: wgpu::StoreOp::Store,
                        }),
                        stencil_ops: None,
                    }),
                    timestamp_writes: None,
                    occlusion_query_set: None,
                    multiview_mask: None,
                });
                rp.set_pipeline(&self.pipeline);
                rp.set_bind_group(0, &self.bind, &[]);
                for m in meshes {
                    let Some(b) = &m.buffer else { continue };
                    rp.set_vertex_buffer(0, b.slice(..));
                    if std::ptr::eq(m, &deer_mesh) {
                        rp.draw(0..deer.vertices.len() as u32, 0..1);
                        continue;
                    }
                    for t in visible_tiles(cam, &m.tiles) {
                        rp.draw(t.vertices.clone(), 0..1);
                    }
                }
            }
            let copy = |enc: &mut wgpu::CommandEncoder, tex: &wgpu::Texture, slot: u64| {
                enc.copy_texture_to_buffer(
                    wgpu::TexelCopyTextureInfo {
                        texture: tex,
                        mip_level: 0,
                        origin: wgpu::Origin3d::ZERO,
                        aspect: wgpu::TextureAspect::All,
                    },
                    wgpu::TexelCopyBufferInfo {
                        buffer: &t.readback,
                        layout: wgpu::TexelCopyBufferLayout {
                            offset: slot * plane,
                            bytes_per_row: Some(t.row_bytes),
                            rows_per_image: Some(self.height),
                        },
                    },
                    wgpu::Extent3d {
                        width: self.width,
                        height: self.height,
                        depth_or_array_layers: 1,
                    },
                );
            };
            if pass == 0 {
                copy(&mut enc, &t.color, 0);
                copy(&mut enc, &t.id, 1);
                copy(&mut enc, &t.depth_m, 2);
            } else {
                copy(&mut enc, &t.id, 3);
            }
        }
        self.queue.submit([enc.finish()]);
        let (tx, rx) = std::sync::mpsc::channel();
        t.readback.map_async(wgpu::MapMode::Read, .., move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| RenderError::Readback(e.to_string()))?;
        rx.recv()
            .map_err(|e| RenderError::Readback(e.to_string()))?
            .map_err(|e| RenderError::Readback(e.to_string()))?;
        let frame = {
            let data = t
                .readback
                .get_mapped_range(..)
                .map_err(|e| RenderError::Readback(e.to_string()))?;
            let (w, h) = (self.width as usize, self.height as usize);
            let row = t.row_bytes as usize;
            let plane = plane as usize;
            let mut rgb = Vec::with_capacity(w * h * 3);
            let mut ids = Vec::with_capacity(w * h);
            let mut depth = Vec::with_capacity(w * h);
            let mut ids_alone = Vec::with_capacity(w * h);
            for y in 0..h {
                let c = &data[y * row..y * row + w * 4];
                for px in c.chunks_exact(4) {
                    rgb.extend_from_slice(&px[..3]);
                }
                let i = &data[plane + y * row..plane + y * row + w * 4];
                ids.extend(
                    i.chunks_exact(4)
                        .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]])),
                );
                let d = &data[2 * plane + y * row..2 * plane + y * row + w * 4];
                depth.extend(
                    d.chunks_exact(4)
                        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])),
                );
                let a = &data[3 * plane + y * row..3 * plane + y * row + w * 4];
                ids_alone.extend(
                    a.chunks_exact(4)
                        .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]])),
                );
            }
            RawFrame {
                width: self.width,
                height: self.height,
                rgb,
                ids,
                depth,
                ids_alone,
            }
        };
        t.readback.unmap();
        Ok(frame)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use guard_core::camera::{CameraPose, Intrinsics};

    /// The clip matrix puts points where the core's camera model does.
    #[test]
    fn view_proj_matches_the_camera_model() {
        let intr = Intrinsics {
            width_px: 640,
            height_px: 480,
            hfov_deg: 80.0,
        };
        let cam = Camera::new(
            intr,
            &CameraPose {
                position_m: [12.0, -7.0, 15.0],
                yaw_rad: 0.8,
                pitch_rad: -1.0,
            },
        );
        let m = glam::Mat4::from_cols_array_2d(&view_proj(&cam));
        for p in [[12.0, 3.0, 0.0], [20.0, 5.0, 1.0], [5.0, 0.0, 0.3]] {
            let p = glam::DVec3::from_array(p);
            let (px, depth) = cam.project(p).expect("in front");
            let clip = m * p.as_vec3().extend(1.0);
            let ndc = clip.truncate() / clip.w;
            let u = (f64::from(ndc.x) + 1.0) / 2.0 * 640.0;
            let v = (1.0 - f64::from(ndc.y)) / 2.0 * 480.0;
            assert!(
                (u - px[0]).abs() < 1e-2 && (v - px[1]).abs() < 1e-2,
                "{u},{v} vs {px:?}"
            );
            assert!((f64::from(clip.w) - depth).abs() < 1e-3);
            assert!((0.0..=1.0).contains(&ndc.z));
        }
    }

    #[test]
    fn culling_keeps_what_is_in_view_and_drops_what_is_behind() {
        let cam = Camera::new(
            Intrinsics::default(),
            &CameraPose {
                position_m: [0.0, 0.0, 15.0],
                yaw_rad: 0.0,
                pitch_rad: -1.0,
            },
        );
        let g = cam.ground_point([320.0, 320.0]).expect("ground").as_vec3();
        assert!(box_in_view(&cam, g - glam::Vec3::ONE, g + glam::Vec3::ONE));
        let behind = glam::Vec3::new(-60.0, 0.0, 0.0);
        assert!(!box_in_view(
            &cam,
            behind - glam::Vec3::ONE,
            behind + glam::Vec3::ONE
        ));
    }
}
