//! The render pass (subpass 0: opaque triangles and lines into colour + depth; subpass 1: the
//! volume, reading the opaque depth as an input attachment, blending into colour) and its
//! three graphics pipelines.

use super::classify::PtVertex;
use super::context::{vkerr, Context};
use super::preint::PSI_N;
use crate::backend::RenderError;
use ash::vk;

/// Maximum pieces per fragment in the volume shader's integration loop.
pub const MAX_STEPS: i32 = 64;

const OPAQUE_VERT: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/opaque.vert.spv"));
const OPAQUE_FRAG: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/opaque.frag.spv"));
const LINE_FRAG: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/line.frag.spv"));
const VOLUME_VERT: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/volume.vert.spv"));
const VOLUME_FRAG: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/volume.frag.spv"));

pub const DEPTH_FORMAT: vk::Format = vk::Format::D32_SFLOAT;

/// Opaque vertex: world position and colour.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct OpaqueVertex {
    pub pos: [f32; 3],
    pub color: [f32; 3],
}

pub(crate) struct Pipelines {
    device: ash::Device,
    pub color_format: vk::Format,
    pub render_pass: vk::RenderPass,
    pub set_layout: vk::DescriptorSetLayout,
    pub opaque_layout: vk::PipelineLayout,
    pub volume_layout: vk::PipelineLayout,
    pub triangles: vk::Pipeline,
    pub lines: vk::Pipeline,
    pub volume: vk::Pipeline,
    /// The volume pipeline with a constant-colour fragment shader (raw-rate benchmarks).
    pub volume_trivial: vk::Pipeline,
}

impl Drop for Pipelines {
    fn drop(&mut self) {
        // SAFETY: the owner waited for the device; null handles are ignored by Vulkan.
        unsafe {
            for p in [self.triangles, self.lines, self.volume, self.volume_trivial] {
                self.device.destroy_pipeline(p, None);
            }
            self.device
                .destroy_pipeline_layout(self.opaque_layout, None);
            self.device
                .destroy_pipeline_layout(self.volume_layout, None);
            self.device
                .destroy_descriptor_set_layout(self.set_layout, None);
            self.device.destroy_render_pass(self.render_pass, None);
        }
    }
}

fn render_pass(d: &ash::Device, color: vk::Format) -> Result<vk::RenderPass, RenderError> {
    // Colour and depth alike: cleared, stored, read back by a transfer.
    let attachment = |format: vk::Format| {
        vk::AttachmentDescription::default()
            .format(format)
            .samples(vk::SampleCountFlags::TYPE_1)
            .load_op(vk::AttachmentLoadOp::CLEAR)
            .store_op(vk::AttachmentStoreOp::STORE)
            .stencil_load_op(vk::AttachmentLoadOp::DONT_CARE)
            .stencil_store_op(vk::AttachmentStoreOp::DONT_CARE)
            .initial_layout(vk::ImageLayout::UNDEFINED)
            .final_layout(vk::ImageLayout::TRANSFER_SRC_OPTIMAL)
    };
    let att = [attachment(color), attachment(DEPTH_FORMAT)];
    let color_ref = [vk::AttachmentReference {
        attachment: 0,
        layout: vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
    }];
    let depth_ref = vk::AttachmentReference {
        attachment: 1,
        layout: vk::ImageLayout::DEPTH_STENCIL_ATTACHMENT_OPTIMAL,
    };
    let depth_in = [vk::AttachmentReference {
        attachment: 1,
        layout: vk::ImageLayout::DEPTH_STENCIL_READ_ONLY_OPTIMAL,
    }];
    let subpasses = [
        vk::SubpassDescription::default()
            .pipeline_bind_point(vk::PipelineBindPoint::GRAPHICS)
            .color_attachments(&color_ref)
            .depth_stencil_attachment(&depth_ref),
        vk::SubpassDescription::default()
            .pipeline_bind_point(vk::PipelineBindPoint::GRAPHICS)
            .color_attachments(&color_ref)
            .input_attachments(&depth_in),
    ];
    use vk::AccessFlags as A;
    use vk::PipelineStageFlags as S;
    let deps = [
        vk::SubpassDependency::default()
            .src_subpass(vk::SUBPASS_EXTERNAL)
            .dst_subpass(0)
            .src_stage_mask(S::TRANSFER)
            .dst_stage_mask(
                S::COLOR_ATTACHMENT_OUTPUT | S::EARLY_FRAGMENT_TESTS | S::LATE_FRAGMENT_TESTS,
            )
            .src_access_mask(A::TRANSFER_READ)
            .dst_access_mask(A::COLOR_ATTACHMENT_WRITE | A::DEPTH_STENCIL_ATTACHMENT_WRITE),
        vk::SubpassDependency::default()
            .src_subpass(0)
            .dst_subpass(1)
            .src_stage_mask(S::COLOR_ATTACHMENT_OUTPUT | S::LATE_FRAGMENT_TESTS)
            .dst_stage_mask(S::FRAGMENT_SHADER | S::COLOR_ATTACHMENT_OUTPUT)
            .src_access_mask(A::COLOR_ATTACHMENT_WRITE | A::DEPTH_STENCIL_ATTACHMENT_WRITE)
            .dst_access_mask(
                A::INPUT_ATTACHMENT_READ | A::COLOR_ATTACHMENT_READ | A::COLOR_ATTACHMENT_WRITE,
            )
            .dependency_flags(vk::DependencyFlags::BY_REGION),
        vk::SubpassDependency::default()
            .src_subpass(1)
            .dst_subpass(vk::SUBPASS_EXTERNAL)
            .src_stage_mask(
                S::COLOR_ATTACHMENT_OUTPUT | S::FRAGMENT_SHADER | S::LATE_FRAGMENT_TESTS,
            )
            .dst_stage_mask(S::TRANSFER)
            .src_access_mask(A::COLOR_ATTACHMENT_WRITE | A::DEPTH_STENCIL_ATTACHMENT_WRITE)
            .dst_access_mask(A::TRANSFER_READ),
    ];
    let ci = vk::RenderPassCreateInfo::default()
        .attachments(&att)
        .subpasses(&subpasses)
        .dependencies(&deps);
    // SAFETY: valid create info.
    unsafe { d.create_render_pass(&ci, None) }.map_err(vkerr("vkCreateRenderPass"))
}

struct Stage<'a> {
    vert: vk::ShaderModule,
    frag: vk::ShaderModule,
    spec: &'a vk::SpecializationInfo<'a>,
}

#[allow(clippy::too_many_arguments)]
fn pipeline(
    d: &ash::Device,
    pass: vk::RenderPass,
    subpass: u32,
    layout: vk::PipelineLayout,
    stage: Stage<'_>,
    topology: vk::PrimitiveTopology,
    bindings: &[vk::VertexInputBindingDescription],
    attrs: &[vk::VertexInputAttributeDescription],
    opaque: bool,
) -> Result<vk::Pipeline, RenderError> {
    let stages = [
        vk::PipelineShaderStageCreateInfo::default()
            .stage(vk::ShaderStageFlags::VERTEX)
            .module(stage.vert)
            .name(c"main"),
        vk::PipelineShaderStageCreateInfo::default()
            .stage(vk::ShaderStageFlags::FRAGMENT)
            .module(stage.frag)
            .name(c"main")
            .specialization_info(stage.spec),
    ];
    let vi = vk::PipelineVertexInputStateCreateInfo::default()
        .vertex_binding_descriptions(bindings)
        .vertex_attribute_descriptions(attrs);
    let ia = vk::PipelineInputAssemblyStateCreateInfo::default().topology(topology);
    let vp = vk::PipelineViewportStateCreateInfo::default()
        .viewport_count(1)
        .scissor_count(1);
    let rs = vk::PipelineRasterizationStateCreateInfo::default()
        .polygon_mode(vk::PolygonMode::FILL)
        .cull_mode(vk::CullModeFlags::NONE)
        .front_face(vk::FrontFace::COUNTER_CLOCKWISE)
        .line_width(1.0);
    let ms = vk::PipelineMultisampleStateCreateInfo::default()
        .rasterization_samples(vk::SampleCountFlags::TYPE_1);
    let ds = vk::PipelineDepthStencilStateCreateInfo::default()
        .depth_test_enable(true)
        .depth_write_enable(true)
        .depth_compare_op(vk::CompareOp::LESS);
    let blend = [if opaque {
        vk::PipelineColorBlendAttachmentState::default()
            .blend_enable(false)
            .color_write_mask(vk::ColorComponentFlags::RGBA)
    } else {
        vk::PipelineColorBlendAttachmentState::default()
            .blend_enable(true)
            .src_color_blend_factor(vk::BlendFactor::ONE)
            .dst_color_blend_factor(vk::BlendFactor::ONE_MINUS_SRC_ALPHA)
            .color_blend_op(vk::BlendOp::ADD)
            .src_alpha_blend_factor(vk::BlendFactor::ONE)
            .dst_alpha_blend_factor(vk::BlendFactor::ONE_MINUS_SRC_ALPHA)
            .alpha_blend_op(vk::BlendOp::ADD)
            .color_write_mask(vk::ColorComponentFlags::RGBA)
    }];
    let cb = vk::PipelineColorBlendStateCreateInfo::default().attachments(&blend);
    let dyns = [vk::DynamicState::VIEWPORT, vk::DynamicState::SCISSOR];
    let dy = vk::PipelineDynamicStateCreateInfo::default().dynamic_states(&dyns);
    let mut ci = vk::GraphicsPipelineCreateInfo::default()
        .stages(&stages)
        .vertex_input_state(&vi)
        .input_assembly_state(&ia)
        .viewport_state(&vp)
        .rasterization_state(&rs)
        .multisample_state(&ms)
        .color_blend_state(&cb)
        .dynamic_state(&dy)
        .layout(layout)
        .render_pass(pass)
        .subpass(subpass);
    if opaque {
        ci = ci.depth_stencil_state(&ds);
    }
    // SAFETY: valid create info with live modules and layout.
    unsafe { d.create_graphics_pipelines(vk::PipelineCache::null(), &[ci], None) }
        .map_err(|(_, e)| RenderError::Vulkan(format!("vkCreateGraphicsPipelines: {e}")))
        .map(|v| v[0])
}

fn attr(location: u32, offset: u32) -> vk::VertexInputAttributeDescription {
    vk::VertexInputAttributeDescription {
        location,
        binding: 0,
        format: vk::Format::R32G32B32_SFLOAT,
        offset,
    }
}

impl Pipelines {
    pub fn new(ctx: &Context) -> Result<Pipelines, RenderError> {
        use vk::FormatFeatureFlags as F;
        let d = &ctx.device;
        let rgba32 = ctx.format_features(vk::Format::R32G32B32A32_SFLOAT);
        let color_format = if rgba32.contains(F::COLOR_ATTACHMENT_BLEND | F::TRANSFER_SRC) {
            vk::Format::R32G32B32A32_SFLOAT
        } else {
            vk::Format::R16G16B16A16_SFLOAT
        };
        let depth = ctx.format_features(DEPTH_FORMAT);
        if !depth.contains(F::DEPTH_STENCIL_ATTACHMENT) {
            return Err(RenderError::NoDevice(
                "the device cannot render to D32_SFLOAT depth".into(),
            ));
        }
        let mut p = Pipelines {
            device: d.clone(),
            color_format,
            render_pass: vk::RenderPass::null(),
            set_layout: vk::DescriptorSetLayout::null(),
            opaque_layout: vk::PipelineLayout::null(),
            volume_layout: vk::PipelineLayout::null(),
            triangles: vk::Pipeline::null(),
            lines: vk::Pipeline::null(),
            volume: vk::Pipeline::null(),
            volume_trivial: vk::Pipeline::null(),
        };
        p.render_pass = render_pass(d, color_format)?;
        let fs = vk::ShaderStageFlags::FRAGMENT;
        let storage = |b: u32| {
            vk::DescriptorSetLayoutBinding::default()
                .binding(b)
                .descriptor_type(vk::DescriptorType::STORAGE_BUFFER)
                .descriptor_count(1)
                .stage_flags(fs)
        };
        let bindings = [
            vk::DescriptorSetLayoutBinding::default()
                .binding(0)
                .descriptor_type(vk::DescriptorType::INPUT_ATTACHMENT)
                .descriptor_count(1)
                .stage_flags(fs),
            storage(1),
            storage(2),
            storage(3),
        ];
        let sci = vk::DescriptorSetLayoutCreateInfo::default().bindings(&bindings);
        // SAFETY: valid create infos; everything is destroyed in Drop (also on error).
        p.set_layout = unsafe { d.create_descriptor_set_layout(&sci, None) }
            .map_err(vkerr("vkCreateDescriptorSetLayout"))?;
        let vf = vk::ShaderStageFlags::VERTEX | vk::ShaderStageFlags::FRAGMENT;
        let opaque_pc = [vk::PushConstantRange {
            stage_flags: vf,
            offset: 0,
            size: 128,
        }];
        let volume_pc = [vk::PushConstantRange {
            stage_flags: vf,
            offset: 0,
            size: 96,
        }];
        let oli = vk::PipelineLayoutCreateInfo::default().push_constant_ranges(&opaque_pc);
        p.opaque_layout = unsafe { d.create_pipeline_layout(&oli, None) }
            .map_err(vkerr("vkCreatePipelineLayout"))?;
        let sets = [p.set_layout];
        let vli = vk::PipelineLayoutCreateInfo::default()
            .set_layouts(&sets)
            .push_constant_ranges(&volume_pc);
        p.volume_layout = unsafe { d.create_pipeline_layout(&vli, None) }
            .map_err(vkerr("vkCreatePipelineLayout"))?;

        let modules = [
            OPAQUE_VERT,
            OPAQUE_FRAG,
            LINE_FRAG,
            VOLUME_VERT,
            VOLUME_FRAG,
        ]
        .iter()
        .map(|code| ctx.shader(code))
        .collect::<Vec<_>>();
        let result = (|| -> Result<(), RenderError> {
            let m = modules
                .iter()
                .map(|r| {
                    r.as_ref()
                        .map(|m| *m)
                        .map_err(|e| RenderError::Vulkan(e.to_string()))
                })
                .collect::<Result<Vec<_>, _>>()?;
            let shade = [crate::scene::AMBIENT, crate::scene::DIFFUSE];
            let entries = [0u32, 1, 2].map(|i| vk::SpecializationMapEntry {
                constant_id: i,
                offset: 4 * i,
                size: 4,
            });
            let shade_spec = vk::SpecializationInfo::default()
                .map_entries(&entries[..2])
                .data(bytemuck::cast_slice(&shade));
            let vol = [PSI_N as i32, MAX_STEPS, 0];
            let vol_spec = vk::SpecializationInfo::default()
                .map_entries(&entries)
                .data(bytemuck::cast_slice(&vol));
            let trivial = [PSI_N as i32, MAX_STEPS, 1];
            let trivial_spec = vk::SpecializationInfo::default()
                .map_entries(&entries)
                .data(bytemuck::cast_slice(&trivial));
            let none = vk::SpecializationInfo::default();
            let ob = [vk::VertexInputBindingDescription {
                binding: 0,
                stride: std::mem::size_of::<OpaqueVertex>() as u32,
                input_rate: vk::VertexInputRate::VERTEX,
            }];
            let oa = [attr(0, 0), attr(1, 12)];
            let vb = [vk::VertexInputBindingDescription {
                binding: 0,
                stride: std::mem::size_of::<PtVertex>() as u32,
                input_rate: vk::VertexInputRate::VERTEX,
            }];
            let st = |v: usize, f: usize, spec| Stage {
                vert: m[v],
                frag: m[f],
                spec,
            };
            use vk::PrimitiveTopology as T;
            let (rp, ol, vl) = (p.render_pass, p.opaque_layout, p.volume_layout);
            p.triangles = pipeline(
                d,
                rp,
                0,
                ol,
                st(0, 1, &shade_spec),
                T::TRIANGLE_LIST,
                &ob,
                &oa,
                true,
            )?;
            p.lines = pipeline(d, rp, 0, ol, st(0, 2, &none), T::LINE_LIST, &ob, &oa, true)?;
            p.volume = pipeline(
                d,
                rp,
                1,
                vl,
                st(3, 4, &vol_spec),
                T::TRIANGLE_LIST,
                &vb,
                &oa,
                false,
            )?;
            p.volume_trivial = pipeline(
                d,
                rp,
                1,
                vl,
                st(3, 4, &trivial_spec),
                T::TRIANGLE_LIST,
                &vb,
                &oa,
                false,
            )?;
            Ok(())
        })();
        for m in modules.into_iter().flatten() {
            // SAFETY: modules are no longer needed once pipelines exist.
            unsafe { d.destroy_shader_module(m, None) };
        }
        result?;
        Ok(p)
    }
}
