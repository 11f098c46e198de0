//! Offscreen render targets (colour + depth images and their framebuffer), grown on demand,
//! and the descriptor pool of the volume pass.

use super::context::{vkerr, Context, Image};
use super::pipelines::{Pipelines, DEPTH_FORMAT};
use crate::backend::RenderError;
use ash::vk;

pub(crate) struct Targets {
    device: ash::Device,
    pub framebuffer: vk::Framebuffer,
    pub color: Image,
    pub depth: Image,
    pub extent: vk::Extent2D,
}

impl Targets {
    pub fn new(ctx: &Context, p: &Pipelines, extent: vk::Extent2D) -> Result<Targets, RenderError> {
        use vk::ImageUsageFlags as U;
        let color = Image::new(
            ctx,
            p.color_format,
            extent,
            U::COLOR_ATTACHMENT | U::TRANSFER_SRC,
            vk::ImageAspectFlags::COLOR,
        )?;
        let depth = Image::new(
            ctx,
            DEPTH_FORMAT,
            extent,
            U::DEPTH_STENCIL_ATTACHMENT | U::INPUT_ATTACHMENT | U::TRANSFER_SRC,
            vk::ImageAspectFlags::DEPTH,
        )?;
        let views = [color.view, depth.view];
        let ci = vk::FramebufferCreateInfo::default()
            .render_pass(p.render_pass)
            .attachments(&views)
            .width(extent.width)
            .height(extent.height)
            .layers(1);
        // SAFETY: live views compatible with the render pass.
        let framebuffer = unsafe { ctx.device.create_framebuffer(&ci, None) }
            .map_err(vkerr("vkCreateFramebuffer"))?;
        Ok(Targets {
            device: ctx.device.clone(),
            framebuffer,
            color,
            depth,
            extent,
        })
    }
}

impl Drop for Targets {
    fn drop(&mut self) {
        // SAFETY: the owner waited for the GPU.
        unsafe { self.device.destroy_framebuffer(self.framebuffer, None) };
    }
}

/// One descriptor set for the volume pipeline.
pub(crate) struct Descriptors {
    device: ash::Device,
    pool: vk::DescriptorPool,
    pub set: vk::DescriptorSet,
}

impl Descriptors {
    pub fn new(ctx: &Context, p: &Pipelines) -> Result<Descriptors, RenderError> {
        let sizes = [
            vk::DescriptorPoolSize {
                ty: vk::DescriptorType::INPUT_ATTACHMENT,
                descriptor_count: 1,
            },
            vk::DescriptorPoolSize {
                ty: vk::DescriptorType::STORAGE_BUFFER,
                descriptor_count: 3,
            },
        ];
        let ci = vk::DescriptorPoolCreateInfo::default()
            .max_sets(1)
            .pool_sizes(&sizes);
        // SAFETY: valid create/allocate infos; the pool is destroyed in Drop.
        let pool = unsafe { ctx.device.create_descriptor_pool(&ci, None) }
            .map_err(vkerr("vkCreateDescriptorPool"))?;
        let layouts = [p.set_layout];
        let ai = vk::DescriptorSetAllocateInfo::default()
            .descriptor_pool(pool)
            .set_layouts(&layouts);
        match unsafe { ctx.device.allocate_descriptor_sets(&ai) } {
            Ok(s) => Ok(Descriptors {
                device: ctx.device.clone(),
                pool,
                set: s[0],
            }),
            Err(e) => {
                unsafe { ctx.device.destroy_descriptor_pool(pool, None) };
                Err(RenderError::Vulkan(format!(
                    "vkAllocateDescriptorSets: {e}"
                )))
            }
        }
    }

    /// Points the set at the depth view and the three storage buffers.
    pub fn update(&self, depth: vk::ImageView, buffers: [vk::Buffer; 3]) {
        let img = [vk::DescriptorImageInfo {
            sampler: vk::Sampler::null(),
            image_view: depth,
            image_layout: vk::ImageLayout::DEPTH_STENCIL_READ_ONLY_OPTIMAL,
        }];
        let infos = buffers.map(|b| {
            [vk::DescriptorBufferInfo {
                buffer: b,
                offset: 0,
                range: vk::WHOLE_SIZE,
            }]
        });
        let mut writes = vec![vk::WriteDescriptorSet::default()
            .dst_set(self.set)
            .dst_binding(0)
            .descriptor_type(vk::DescriptorType::INPUT_ATTACHMENT)
            .image_info(&img)];
        for (i, info) in infos.iter().enumerate() {
            writes.push(
                vk::WriteDescriptorSet::default()
                    .dst_set(self.set)
                    .dst_binding(i as u32 + 1)
                    .descriptor_type(vk::DescriptorType::STORAGE_BUFFER)
                    .buffer_info(info),
            );
        }
        // SAFETY: the set is not in use by a pending command buffer (submits are waited for).
        unsafe { self.device.update_descriptor_sets(&writes, &[]) };
    }
}

impl Drop for Descriptors {
    fn drop(&mut self) {
        // SAFETY: the owner waited for the GPU.
        unsafe { self.device.destroy_descriptor_pool(self.pool, None) };
    }
}
