//! Running emitted shaders on a GPU through wgpu (cargo feature `gpu`).
//!
//! [`Gpu::new`] finds an adapter (any Vulkan or GL driver; in CI, Mesa's lavapipe, a real
//! Vulkan driver on the CPU). [`Gpu::eval_points`] runs the compute entry point on a buffer
//! of points; [`Gpu::render`] runs the vertex and fragment entry points offscreen into an
//! RGBA8 image. Both compile the scene with [`crate::codegen::compile`] to WGSL first, so
//! what runs here is exactly what a user would drop into their renderer.

use wgpu::util::DeviceExt;

use crate::codegen::{self, CodegenError, Options, Stage, Target, UniformLayout};
use crate::ir::{Camera, Scene};

#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    #[error("no GPU adapter found (install a Vulkan driver, e.g. Mesa's lavapipe)")]
    NoAdapter,
    #[error("the GPU device could not be opened: {0}")]
    Device(String),
    #[error(transparent)]
    Codegen(#[from] CodegenError),
    #[error("the GPU reported an error: {0}")]
    Runtime(String),
    #[error("{0}")]
    Input(String),
}

/// An opened GPU device.
pub struct Gpu {
    device: wgpu::Device,
    queue: wgpu::Queue,
    info: wgpu::AdapterInfo,
}

/// The fallback camera of a 3D scene without a camera or bounds; the emitted shader's
/// defaults are [`crate::look::frame_camera`].
pub const DEFAULT_CAMERA: Camera = crate::look::FALLBACK_CAMERA;

/// The `Frame` camera that makes the shader's 2D view show the region centred at `centre`
/// with `pixel` world units per pixel, on an image `height` pixels high (any width).
pub fn camera_2d(centre: [f64; 2], pixel: f64, height: u32) -> Camera {
    crate::look::camera_2d(centre, [0.0, 0.5 * pixel * f64::from(height)])
}

impl Gpu {
    /// Opens the first adapter wgpu finds (Vulkan, then GL).
    pub fn new() -> Result<Gpu, GpuError> {
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
        desc.backends = wgpu::Backends::VULKAN | wgpu::Backends::GL;
        let instance = wgpu::Instance::new(desc);
        let adapter =
            pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions::default()))
                .map_err(|_| GpuError::NoAdapter)?;
        let info = adapter.get_info();
        let (device, queue) =
            pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor::default()))
                .map_err(|e| GpuError::Device(e.to_string()))?;
        Ok(Gpu {
            device,
            queue,
            info,
        })
    }

    /// The adapter's name and kind, e.g. `llvmpipe (LLVM 15.0.6, 256 bits) (Cpu)`.
    pub fn describe(&self) -> String {
        format!(
            "{} ({:?}, {:?})",
            self.info.name, self.info.device_type, self.info.backend
        )
    }

    /// Evaluates the field at `points` (2 or 3 coordinates each, as the scene's dimension)
    /// with the compute entry point, with parameter values in `Scene::params` order.
    pub fn eval_points(
        &self,
        scene: &Scene,
        points: &[[f32; 3]],
        params: &[[f64; 4]],
    ) -> Result<Vec<f32>, GpuError> {
        if points.is_empty() {
            return Ok(Vec::new());
        }
        let out = codegen::compile(
            scene,
            &Options {
                target: Target::Wgsl,
                stage: Stage::Compute,
            },
        )?;
        let module = self.module(&out.code)?;
        let n = points.len();
        let mut data = Vec::with_capacity(n * 16);
        for p in points {
            for x in [p[0], p[1], p[2], 0.0] {
                data.extend_from_slice(&x.to_le_bytes());
            }
        }
        let d = &self.device;
        let input = d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("points"),
            contents: &data,
            usage: wgpu::BufferUsages::STORAGE,
        });
        let size = (n * 4) as u64;
        let output = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("distances"),
            size,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        let staging = self.staging(size);
        let scope = d.push_error_scope(wgpu::ErrorFilter::Validation);
        let pipeline = d.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("eval_points"),
            layout: None,
            module: &module,
            entry_point: Some("eval_points"),
            compilation_options: Default::default(),
            cache: None,
        });
        let params_buf = self.params_buffer(scene, &out.uniforms, params);
        let bind_group = self.bind_group(
            &pipeline.get_bind_group_layout(0),
            params_buf.as_ref(),
            &[(1, &input), (2, &output)],
        );
        let mut enc = d.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            pass.set_pipeline(&pipeline);
            pass.set_bind_group(0, &bind_group, &[]);
            let groups = u32::try_from(n.div_ceil(64))
                .map_err(|_| GpuError::Input("too many points for one dispatch".into()))?;
            if groups > 65_535 {
                return Err(GpuError::Input(format!(
                    "{n} points exceed one dispatch (at most {} points)",
                    65_535 * 64
                )));
            }
            pass.dispatch_workgroups(groups, 1, 1);
        }
        enc.copy_buffer_to_buffer(&output, 0, &staging, 0, size);
        self.finish(enc, scope)?;
        let bytes = self.read(&staging)?;
        Ok(bytes
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect())
    }

    /// Renders the scene offscreen with its vertex and fragment entry points: `width *
    /// height` RGBA8 pixels, row by row from the top. `camera` fills the `Frame` uniform
    /// (for 2D scenes `eye.xy` is the view's centre and `look_at.xy` the half extents of the
    /// region to show; see [`crate::look::camera_2d`]).
    pub fn render(
        &self,
        scene: &Scene,
        width: u32,
        height: u32,
        camera: &Camera,
        params: &[[f64; 4]],
    ) -> Result<Vec<u8>, GpuError> {
        if width == 0 || height == 0 || width > 8192 || height > 8192 {
            return Err(GpuError::Input(format!(
                "image size {width}x{height} is outside 1..=8192"
            )));
        }
        let opts = |stage| Options {
            target: Target::Wgsl,
            stage,
        };
        let vs = codegen::compile(scene, &opts(Stage::Vertex))?;
        let fs = codegen::compile(scene, &opts(Stage::Fragment))?;
        let vm = self.module(&vs.code)?;
        let fm = self.module(&fs.code)?;
        let d = &self.device;
        let format = wgpu::TextureFormat::Rgba8Unorm;
        let extent = wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        };
        let texture = d.create_texture(&wgpu::TextureDescriptor {
            label: Some("frame"),
            size: extent,
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
            view_formats: &[],
        });
        let view = texture.create_view(&Default::default());
        let scope = d.push_error_scope(wgpu::ErrorFilter::Validation);
        let pipeline = d.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("scene"),
            layout: None,
            vertex: wgpu::VertexState {
                module: &vm,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            primitive: Default::default(),
            depth_stencil: None,
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &fm,
                entry_point: Some("fs_main"),
                compilation_options: Default::default(),
                targets: &[Some(format.into())],
            }),
            multiview_mask: None,
            cache: None,
        });
        let frame = d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("Frame"),
            contents: &UniformLayout::frame_bytes([width, height], camera),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let params_buf = self.params_buffer(scene, &fs.uniforms, params);
        let bind_group = self.bind_group(
            &pipeline.get_bind_group_layout(0),
            params_buf.as_ref(),
            &[(1, &frame)],
        );
        // Rows of a texture copy are padded to 256 bytes.
        let row = width * 4;
        let padded =
            row.div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        let staging = self.staging(u64::from(padded) * u64::from(height));
        let mut enc = d.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: None,
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color::BLACK),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                ..Default::default()
            });
            pass.set_pipeline(&pipeline);
            pass.set_bind_group(0, &bind_group, &[]);
            pass.draw(0..3, 0..1);
        }
        enc.copy_texture_to_buffer(
            texture.as_image_copy(),
            wgpu::TexelCopyBufferInfo {
                buffer: &staging,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(padded),
                    rows_per_image: Some(height),
                },
            },
            extent,
        );
        self.finish(enc, scope)?;
        let bytes = self.read(&staging)?;
        let mut pixels = Vec::with_capacity((row * height) as usize);
        for r in bytes.chunks_exact(padded as usize) {
            pixels.extend_from_slice(&r[..row as usize]);
        }
        Ok(pixels)
    }

    fn module(&self, wgsl: &str) -> Result<wgpu::ShaderModule, GpuError> {
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = self
            .device
            .create_shader_module(wgpu::ShaderModuleDescriptor {
                label: None,
                source: wgpu::ShaderSource::Wgsl(wgsl.into()),
            });
        pop_error(scope)?;
        Ok(module)
    }

    fn params_buffer(
        &self,
        scene: &Scene,
        layout: &UniformLayout,
        params: &[[f64; 4]],
    ) -> Option<wgpu::Buffer> {
        if layout.params.is_empty() {
            return None;
        }
        let values = if params.len() == scene.params.len() {
            params.to_vec()
        } else {
            scene.default_params()
        };
        Some(
            self.device
                .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some("Params"),
                    contents: &layout.params_bytes(scene, &values),
                    usage: wgpu::BufferUsages::UNIFORM,
                }),
        )
    }

    /// Group 0: `Params` at binding 0 when the shader has one, and the other buffers at
    /// their bindings.
    fn bind_group(
        &self,
        layout: &wgpu::BindGroupLayout,
        params: Option<&wgpu::Buffer>,
        buffers: &[(u32, &wgpu::Buffer)],
    ) -> wgpu::BindGroup {
        let entries: Vec<wgpu::BindGroupEntry> = params
            .map(|p| (0, p))
            .into_iter()
            .chain(buffers.iter().copied())
            .map(|(binding, buf)| wgpu::BindGroupEntry {
                binding,
                resource: buf.as_entire_binding(),
            })
            .collect();
        self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: None,
            layout,
            entries: &entries,
        })
    }

    fn staging(&self, size: u64) -> wgpu::Buffer {
        self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("staging"),
            size,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    }

    fn finish(
        &self,
        enc: wgpu::CommandEncoder,
        scope: wgpu::ErrorScopeGuard,
    ) -> Result<(), GpuError> {
        self.queue.submit([enc.finish()]);
        pop_error(scope)
    }

    fn read(&self, buffer: &wgpu::Buffer) -> Result<Vec<u8>, GpuError> {
        let slice = buffer.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| GpuError::Runtime(e.to_string()))?;
        match rx.recv() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => return Err(GpuError::Runtime(e.to_string())),
            Err(_) => return Err(GpuError::Runtime("the buffer map never completed".into())),
        }
        let data = slice
            .get_mapped_range()
            .map_err(|e| GpuError::Runtime(e.to_string()))?
            .to_vec();
        buffer.unmap();
        Ok(data)
    }
}

fn pop_error(scope: wgpu::ErrorScopeGuard) -> Result<(), GpuError> {
    match pollster::block_on(scope.pop()) {
        Some(e) => Err(GpuError::Runtime(e.to_string())),
        None => Ok(()),
    }
}
