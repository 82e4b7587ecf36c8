//! A minimal wgpu host for sdfc's shaders: compiles a scene to WGSL, fills the uniform
//! buffers from `Output::layout` alone, draws one frame offscreen at the defaults (what
//! `sdfc render` draws) and writes it as a PNG.
//! `cargo run --example wgpu_host -- examples/snowman.sdf /tmp/snowman.png`

use sdfc::codegen::{compile, layout::ShaderLayout, Options, Stage, Target};
use wgpu::util::DeviceExt;

/// The bytes of one uniform buffer, placed by the layout: the default camera and framing,
/// and every param the shader reads at its default.
fn uniform_data(layout: &ShaderLayout, name: &str, size: u32, width: u32, height: u32) -> Vec<u8> {
    let mut data = vec![0f32; size as usize / 4];
    let mut put = |offset: u32, values: &[f32]| {
        let at = offset as usize / 4;
        data[at..at + values.len()].copy_from_slice(values);
    };
    if let (Some(d), "frame") = (&layout.defaults, name) {
        for m in &layout.frame {
            match m.name {
                "resolution" => put(m.offset, &[width as f32, height as f32]),
                "fov" => put(m.offset, &[d.fov]),
                "eye" => put(m.offset, &d.eye),
                "look_at" => put(m.offset, &d.look_at),
                _ => {}
            }
        }
    }
    if name == "params" {
        for p in &layout.params {
            if let Some(offset) = p.offset {
                put(offset, &p.default);
            }
        }
    }
    data.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// One frame of `scene` at `width` x `height`: RGBA8 rows, top row first.
pub fn draw(
    scene: &sdfc::Scene,
    width: u32,
    height: u32,
) -> Result<Vec<u8>, Box<dyn std::error::Error>> {
    let wgsl = |stage| {
        compile(
            scene,
            &Options {
                target: Target::Wgsl,
                stage,
            },
        )
    };
    let (vs, fs) = (wgsl(Stage::Vertex)?, wgsl(Stage::Fragment)?);
    let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle());
    let adapter = pollster::block_on(instance.request_adapter(&Default::default()))?;
    let (device, queue) = pollster::block_on(adapter.request_device(&Default::default()))?;
    let module = |code: &str| {
        device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: None,
            source: wgpu::ShaderSource::Wgsl(code.into()),
        })
    };
    let (vm, fm) = (module(&vs.code), module(&fs.code));
    // A plain unorm target: the shader's colours are already display-encoded.
    let format = wgpu::TextureFormat::Rgba8Unorm;
    let layout = &fs.layout;
    // One bind group layout per group, one uniform buffer per binding, as the layout says.
    let groups = layout
        .buffers
        .iter()
        .map(|b| b.group + 1)
        .max()
        .unwrap_or(0);
    let mut bind_group_layouts = Vec::new();
    let mut bind_groups = Vec::new();
    for g in 0..groups {
        let members: Vec<_> = layout.buffers.iter().filter(|b| b.group == g).collect();
        let entries: Vec<_> = members
            .iter()
            .map(|b| wgpu::BindGroupLayoutEntry {
                binding: b.binding,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            })
            .collect();
        let bgl = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: None,
            entries: &entries,
        });
        let buffers: Vec<_> = members
            .iter()
            .map(|b| {
                device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some(b.name),
                    contents: &uniform_data(layout, b.name, b.size.unwrap_or(0), width, height),
                    usage: wgpu::BufferUsages::UNIFORM,
                })
            })
            .collect();
        let entries: Vec<_> = members
            .iter()
            .zip(&buffers)
            .map(|(b, buf)| wgpu::BindGroupEntry {
                binding: b.binding,
                resource: buf.as_entire_binding(),
            })
            .collect();
        bind_groups.push(device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: None,
            layout: &bgl,
            entries: &entries,
        }));
        bind_group_layouts.push(bgl);
    }
    let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: None,
        bind_group_layouts: &bind_group_layouts.iter().map(Some).collect::<Vec<_>>(),
        immediate_size: 0,
    });
    let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: None,
        layout: Some(&pipeline_layout),
        vertex: wgpu::VertexState {
            module: &vm,
            entry_point: Some(vs.layout.entry_point),
            compilation_options: Default::default(),
            buffers: &[],
        },
        primitive: Default::default(), // a triangle list: 3 vertices, no vertex buffers
        depth_stencil: None,
        multisample: Default::default(),
        fragment: Some(wgpu::FragmentState {
            module: &fm,
            entry_point: Some(layout.entry_point),
            compilation_options: Default::default(),
            targets: &[Some(format.into())],
        }),
        multiview_mask: None,
        cache: None,
    });
    let size = wgpu::Extent3d {
        width,
        height,
        depth_or_array_layers: 1,
    };
    let texture = device.create_texture(&wgpu::TextureDescriptor {
        label: None,
        size,
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format,
        usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
        view_formats: &[],
    });
    // Rows of a texture copy are padded to 256 bytes.
    let row = (width * 4).div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT)
        * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
    let readback = device.create_buffer(&wgpu::BufferDescriptor {
        label: None,
        size: u64::from(row) * u64::from(height),
        usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
        mapped_at_creation: false,
    });
    let mut encoder = device.create_command_encoder(&Default::default());
    {
        let view = texture.create_view(&Default::default());
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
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
        for (g, group) in bind_groups.iter().enumerate() {
            pass.set_bind_group(g as u32, group, &[]);
        }
        pass.draw(0..layout.invocation.vertices.unwrap_or(3), 0..1);
    }
    encoder.copy_texture_to_buffer(
        texture.as_image_copy(),
        wgpu::TexelCopyBufferInfo {
            buffer: &readback,
            layout: wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(row),
                rows_per_image: None,
            },
        },
        size,
    );
    queue.submit([encoder.finish()]);
    let slice = readback.slice(..);
    slice.map_async(wgpu::MapMode::Read, |_| {});
    device.poll(wgpu::PollType::wait_indefinitely())?;
    let bytes = slice.get_mapped_range()?;
    Ok(bytes
        .chunks(row as usize)
        .flat_map(|r| &r[..width as usize * 4])
        .copied()
        .collect())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let input = args.next().unwrap_or_else(|| "examples/snowman.sdf".into());
    let output = args.next().unwrap_or_else(|| "frame.png".into());
    let scene = sdfc::load(&input, &std::fs::read_to_string(&input)?)
        .map_err(|d| format!("{input} has errors: {d:?}"))?;
    let (width, height) = (640, 480);
    let pixels = draw(&scene, width, height)?;
    let mut png = png::Encoder::new(std::fs::File::create(&output)?, width, height);
    png.set_color(png::ColorType::Rgba);
    png.write_header()?.write_image_data(&pixels)?;
    println!("wrote {output}");
    Ok(())
}
