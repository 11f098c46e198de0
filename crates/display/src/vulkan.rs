//! The Vulkan side of a window: instance, device, UNORM swapchain, and the per-frame upload of an
//! RGBA8 image (staging buffer → image → blit, scaled, to the swapchain image).

use crate::error::{DisplayError, VkCtx};
use crate::overlay::StatusOverlay;
use ash::{khr, vk};
use std::ffi::CString;

/// GPU waits longer than this are errors, never hangs.
const WAIT_NS: u64 = 5_000_000_000;
/// The format of the uploaded image.
const SRC_FORMAT: vk::Format = vk::Format::R8G8B8A8_UNORM;

struct Swap {
    handle: vk::SwapchainKHR,
    images: Vec<vk::Image>,
    /// One "blit done" semaphore per swapchain image, waited by present.
    done: Vec<vk::Semaphore>,
    extent: vk::Extent2D,
}

struct Buffer {
    buffer: vk::Buffer,
    memory: vk::DeviceMemory,
    ptr: *mut u8,
    size: u64,
}

struct SrcImage {
    image: vk::Image,
    memory: vk::DeviceMemory,
    w: u32,
    h: u32,
}

/// What `prepare` left for `present`.
#[derive(Clone, Copy, PartialEq, Eq)]
pub(crate) enum Pending {
    Nothing,
    /// The surface has no area (minimized): nothing to present.
    Skipped,
    Image(u32),
}

pub(crate) struct Gpu {
    _entry: ash::Entry,
    instance: ash::Instance,
    surface_fn: khr::surface::Instance,
    surface: vk::SurfaceKHR,
    phys: vk::PhysicalDevice,
    device: ash::Device,
    queue: vk::Queue,
    swap_fn: khr::swapchain::Device,
    format: vk::Format,
    filter: vk::Filter,
    swap: Option<Swap>,
    pub(crate) stale: bool,
    pool: vk::CommandPool,
    cmd: vk::CommandBuffer,
    acquired: vk::Semaphore,
    fence: vk::Fence,
    staging: Option<Buffer>,
    src: Option<SrcImage>,
    pub(crate) pending: Pending,
}

/// Loads Vulkan and creates an instance with the extensions GLFW needs.
pub(crate) fn instance(exts: &[String]) -> Result<(ash::Entry, ash::Instance), DisplayError> {
    // SAFETY: loading the system Vulkan loader; no Vulkan objects exist yet.
    let entry = unsafe { ash::Entry::load() }.map_err(|e| DisplayError::NoVulkan(e.to_string()))?;
    let names: Vec<CString> = exts
        .iter()
        .map(|e| {
            CString::new(e.as_str())
                .map_err(|_| DisplayError::NoVulkan(format!("bad extension {e}")))
        })
        .collect::<Result<_, _>>()?;
    let ptrs: Vec<_> = names.iter().map(|n| n.as_ptr()).collect();
    let app = vk::ApplicationInfo::default()
        .application_name(c"tessera")
        .api_version(vk::make_api_version(0, 1, 1, 0));
    let info = vk::InstanceCreateInfo::default()
        .application_info(&app)
        .enabled_extension_names(&ptrs);
    // SAFETY: `info` and the strings it points to outlive the call.
    let instance = unsafe { entry.create_instance(&info, None) }
        .map_err(|e| DisplayError::NoVulkan(format!("vkCreateInstance: {e}")))?;
    Ok((entry, instance))
}

impl Gpu {
    /// Picks a device that can present to `surface` and sets up the per-frame objects.
    /// Takes ownership of `instance` and `surface` (destroyed on error and on drop).
    pub(crate) fn new(
        entry: ash::Entry,
        instance: ash::Instance,
        surface: vk::SurfaceKHR,
    ) -> Result<Gpu, DisplayError> {
        let surface_fn = khr::surface::Instance::new(&entry, &instance);
        let destroy = |e: DisplayError| {
            // SAFETY: nothing else uses the surface or instance on this error path.
            unsafe {
                surface_fn.destroy_surface(surface, None);
                instance.destroy_instance(None);
            }
            e
        };
        let (phys, family) = pick_device(&instance, &surface_fn, surface).map_err(destroy)?;
        let prio = [1.0f32];
        let qinfo = [vk::DeviceQueueCreateInfo::default()
            .queue_family_index(family)
            .queue_priorities(&prio)];
        let dev_exts = [khr::swapchain::NAME.as_ptr()];
        let dinfo = vk::DeviceCreateInfo::default()
            .queue_create_infos(&qinfo)
            .enabled_extension_names(&dev_exts);
        // SAFETY: `phys` comes from this instance; the create info outlives the call.
        let device = unsafe { instance.create_device(phys, &dinfo, None) }
            .ctx("vkCreateDevice")
            .map_err(destroy)?;
        // SAFETY: queue 0 of `family` was requested above.
        let queue = unsafe { device.get_device_queue(family, 0) };
        let swap_fn = khr::swapchain::Device::new(&instance, &device);
        // From here on, `Drop for Gpu` cleans up whatever has been created (null handles are
        // skipped by Vulkan's destroy functions).
        let mut gpu = Gpu {
            _entry: entry,
            instance,
            surface_fn,
            surface,
            phys,
            device,
            queue,
            swap_fn,
            format: vk::Format::UNDEFINED,
            filter: vk::Filter::NEAREST,
            swap: None,
            stale: true,
            pool: vk::CommandPool::null(),
            cmd: vk::CommandBuffer::null(),
            acquired: vk::Semaphore::null(),
            fence: vk::Fence::null(),
            staging: None,
            src: None,
            pending: Pending::Nothing,
        };
        gpu.init_objects(family)?;
        Ok(gpu)
    }

    fn init_objects(&mut self, family: u32) -> Result<(), DisplayError> {
        let d = &self.device;
        // SAFETY: plain object creation on a live device.
        unsafe {
            self.pool = d
                .create_command_pool(
                    &vk::CommandPoolCreateInfo::default()
                        .queue_family_index(family)
                        .flags(vk::CommandPoolCreateFlags::RESET_COMMAND_BUFFER),
                    None,
                )
                .ctx("vkCreateCommandPool")?;
            self.cmd = d
                .allocate_command_buffers(
                    &vk::CommandBufferAllocateInfo::default()
                        .command_pool(self.pool)
                        .level(vk::CommandBufferLevel::PRIMARY)
                        .command_buffer_count(1),
                )
                .ctx("vkAllocateCommandBuffers")?[0];
            self.acquired = d
                .create_semaphore(&vk::SemaphoreCreateInfo::default(), None)
                .ctx("vkCreateSemaphore")?;
            self.fence = d
                .create_fence(
                    &vk::FenceCreateInfo::default().flags(vk::FenceCreateFlags::SIGNALED),
                    None,
                )
                .ctx("vkCreateFence")?;
            let src_props = self
                .instance
                .get_physical_device_format_properties(self.phys, SRC_FORMAT);
            if !src_props
                .optimal_tiling_features
                .contains(vk::FormatFeatureFlags::BLIT_SRC)
            {
                return Err(DisplayError::NoVulkan(
                    "R8G8B8A8_UNORM cannot be a blit source".into(),
                ));
            }
            if src_props
                .optimal_tiling_features
                .contains(vk::FormatFeatureFlags::SAMPLED_IMAGE_FILTER_LINEAR)
            {
                self.filter = vk::Filter::LINEAR;
            }
        }
        Ok(())
    }

    /// The current swapchain size (0×0 before the first frame or while minimized).
    pub(crate) fn extent(&self) -> (u32, u32) {
        self.swap
            .as_ref()
            .map_or((0, 0), |s| (s.extent.width, s.extent.height))
    }

    /// (Re)creates the swapchain for a framebuffer of `fb` pixels; false if it has no area.
    fn recreate(&mut self, fb: (u32, u32)) -> Result<bool, DisplayError> {
        let d = &self.device;
        // SAFETY: waiting for idle makes the old swapchain and semaphores unused.
        unsafe { d.device_wait_idle() }.ctx("vkDeviceWaitIdle")?;
        // SAFETY: queries on live handles.
        let caps = unsafe {
            self.surface_fn
                .get_physical_device_surface_capabilities(self.phys, self.surface)
        }
        .ctx("vkGetPhysicalDeviceSurfaceCapabilitiesKHR")?;
        let extent = if caps.current_extent.width != u32::MAX {
            caps.current_extent
        } else {
            vk::Extent2D {
                width: fb
                    .0
                    .clamp(caps.min_image_extent.width, caps.max_image_extent.width),
                height: fb
                    .1
                    .clamp(caps.min_image_extent.height, caps.max_image_extent.height),
            }
        };
        if extent.width == 0 || extent.height == 0 {
            return Ok(false);
        }
        if !caps
            .supported_usage_flags
            .contains(vk::ImageUsageFlags::TRANSFER_DST)
        {
            return Err(DisplayError::NoVulkan(
                "swapchain images cannot be transfer destinations".into(),
            ));
        }
        // SAFETY: as above.
        let formats = unsafe {
            self.surface_fn
                .get_physical_device_surface_formats(self.phys, self.surface)
        }
        .ctx("vkGetPhysicalDeviceSurfaceFormatsKHR")?;
        let chosen = [vk::Format::B8G8R8A8_UNORM, vk::Format::R8G8B8A8_UNORM]
            .into_iter()
            .find_map(|f| formats.iter().find(|s| s.format == f).copied())
            .ok_or_else(|| {
                DisplayError::NoVulkan(format!("no 8-bit UNORM swapchain format in {formats:?}"))
            })?;
        self.format = chosen.format;
        let alpha = [
            vk::CompositeAlphaFlagsKHR::OPAQUE,
            vk::CompositeAlphaFlagsKHR::INHERIT,
            vk::CompositeAlphaFlagsKHR::PRE_MULTIPLIED,
            vk::CompositeAlphaFlagsKHR::POST_MULTIPLIED,
        ]
        .into_iter()
        .find(|a| caps.supported_composite_alpha.contains(*a))
        .unwrap_or(vk::CompositeAlphaFlagsKHR::OPAQUE);
        let mut count = caps.min_image_count + 1;
        if caps.max_image_count > 0 {
            count = count.min(caps.max_image_count);
        }
        let old = self.swap.take();
        let info = vk::SwapchainCreateInfoKHR::default()
            .surface(self.surface)
            .min_image_count(count)
            .image_format(chosen.format)
            .image_color_space(chosen.color_space)
            .image_extent(extent)
            .image_array_layers(1)
            .image_usage(vk::ImageUsageFlags::TRANSFER_DST)
            .image_sharing_mode(vk::SharingMode::EXCLUSIVE)
            .pre_transform(caps.current_transform)
            .composite_alpha(alpha)
            .present_mode(vk::PresentModeKHR::FIFO)
            .clipped(true)
            .old_swapchain(old.as_ref().map_or(vk::SwapchainKHR::null(), |s| s.handle));
        // SAFETY: the old swapchain is idle; it is retired by this call and destroyed after.
        let created = unsafe { self.swap_fn.create_swapchain(&info, None) };
        if let Some(o) = old {
            self.destroy_swap(o);
        }
        let handle = created.ctx("vkCreateSwapchainKHR")?;
        let mut swap = Swap {
            handle,
            images: Vec::new(),
            done: Vec::new(),
            extent,
        };
        // SAFETY: the swapchain was just created on this device.
        let images = unsafe { self.swap_fn.get_swapchain_images(handle) };
        match images {
            Ok(i) => swap.images = i,
            Err(e) => {
                self.destroy_swap(swap);
                return Err(DisplayError::Vulkan {
                    call: "vkGetSwapchainImagesKHR",
                    result: e,
                });
            }
        }
        for _ in 0..swap.images.len() {
            // SAFETY: plain creation.
            match unsafe {
                self.device
                    .create_semaphore(&vk::SemaphoreCreateInfo::default(), None)
            } {
                Ok(s) => swap.done.push(s),
                Err(e) => {
                    self.destroy_swap(swap);
                    return Err(DisplayError::Vulkan {
                        call: "vkCreateSemaphore",
                        result: e,
                    });
                }
            }
        }
        self.swap = Some(swap);
        self.stale = false;
        Ok(true)
    }

    fn destroy_swap(&self, s: Swap) {
        // SAFETY: callers made the device idle; the handles belong to this device.
        unsafe {
            for sem in s.done {
                self.device.destroy_semaphore(sem, None);
            }
            self.swap_fn.destroy_swapchain(s.handle, None);
        }
    }

    fn memory_type(&self, bits: u32, want: vk::MemoryPropertyFlags) -> Option<u32> {
        // SAFETY: a query on a live physical device.
        let props = unsafe {
            self.instance
                .get_physical_device_memory_properties(self.phys)
        };
        (0..props.memory_type_count).find(|&i| {
            bits & (1 << i) != 0 && props.memory_types[i as usize].property_flags.contains(want)
        })
    }

    fn alloc(
        &self,
        req: vk::MemoryRequirements,
        want: vk::MemoryPropertyFlags,
    ) -> Result<vk::DeviceMemory, DisplayError> {
        let ty = self
            .memory_type(req.memory_type_bits, want)
            .or_else(|| self.memory_type(req.memory_type_bits, vk::MemoryPropertyFlags::empty()))
            .ok_or(DisplayError::Vulkan {
                call: "memory type",
                result: vk::Result::ERROR_OUT_OF_DEVICE_MEMORY,
            })?;
        let info = vk::MemoryAllocateInfo::default()
            .allocation_size(req.size)
            .memory_type_index(ty);
        // SAFETY: plain allocation.
        unsafe { self.device.allocate_memory(&info, None) }.ctx("vkAllocateMemory")
    }

    /// Makes the staging buffer at least `size` bytes (host visible, mapped).
    fn ensure_staging(&mut self, size: u64) -> Result<(), DisplayError> {
        if self.staging.as_ref().is_some_and(|b| b.size >= size) {
            return Ok(());
        }
        if let Some(b) = self.staging.take() {
            self.free_buffer(b);
        }
        let d = &self.device;
        let info = vk::BufferCreateInfo::default()
            .size(size)
            .usage(vk::BufferUsageFlags::TRANSFER_SRC)
            .sharing_mode(vk::SharingMode::EXCLUSIVE);
        // SAFETY: creation, binding and mapping of a fresh buffer that no command uses yet.
        unsafe {
            let buffer = d.create_buffer(&info, None).ctx("vkCreateBuffer")?;
            let req = d.get_buffer_memory_requirements(buffer);
            let host =
                vk::MemoryPropertyFlags::HOST_VISIBLE | vk::MemoryPropertyFlags::HOST_COHERENT;
            let ty = self.memory_type(req.memory_type_bits, host);
            let Some(ty) = ty else {
                d.destroy_buffer(buffer, None);
                return Err(DisplayError::Vulkan {
                    call: "host-visible memory",
                    result: vk::Result::ERROR_OUT_OF_HOST_MEMORY,
                });
            };
            let memory = match d.allocate_memory(
                &vk::MemoryAllocateInfo::default()
                    .allocation_size(req.size)
                    .memory_type_index(ty),
                None,
            ) {
                Ok(m) => m,
                Err(e) => {
                    d.destroy_buffer(buffer, None);
                    return Err(DisplayError::Vulkan {
                        call: "vkAllocateMemory",
                        result: e,
                    });
                }
            };
            let mapped = d
                .bind_buffer_memory(buffer, memory, 0)
                .and_then(|()| d.map_memory(memory, 0, size, vk::MemoryMapFlags::empty()));
            match mapped {
                Ok(p) => {
                    self.staging = Some(Buffer {
                        buffer,
                        memory,
                        ptr: p.cast(),
                        size,
                    })
                }
                Err(e) => {
                    d.destroy_buffer(buffer, None);
                    d.free_memory(memory, None);
                    return Err(DisplayError::Vulkan {
                        call: "vkMapMemory",
                        result: e,
                    });
                }
            }
        }
        Ok(())
    }

    fn free_buffer(&self, b: Buffer) {
        // SAFETY: the fence wait before every upload means no command uses the buffer.
        unsafe {
            self.device.destroy_buffer(b.buffer, None);
            self.device.free_memory(b.memory, None);
        }
    }

    fn free_src(&self, s: SrcImage) {
        // SAFETY: as for `free_buffer`.
        unsafe {
            self.device.destroy_image(s.image, None);
            self.device.free_memory(s.memory, None);
        }
    }

    /// Makes the upload image exactly `w`×`h`.
    fn ensure_src(&mut self, w: u32, h: u32) -> Result<(), DisplayError> {
        if self.src.as_ref().is_some_and(|s| s.w == w && s.h == h) {
            return Ok(());
        }
        if let Some(s) = self.src.take() {
            self.free_src(s);
        }
        let info = vk::ImageCreateInfo::default()
            .image_type(vk::ImageType::TYPE_2D)
            .format(SRC_FORMAT)
            .extent(vk::Extent3D {
                width: w,
                height: h,
                depth: 1,
            })
            .mip_levels(1)
            .array_layers(1)
            .samples(vk::SampleCountFlags::TYPE_1)
            .tiling(vk::ImageTiling::OPTIMAL)
            .usage(vk::ImageUsageFlags::TRANSFER_DST | vk::ImageUsageFlags::TRANSFER_SRC)
            .initial_layout(vk::ImageLayout::UNDEFINED);
        // SAFETY: creation of a fresh image.
        let image = unsafe { self.device.create_image(&info, None) }.ctx("vkCreateImage")?;
        // SAFETY: query on the image just created.
        let req = unsafe { self.device.get_image_memory_requirements(image) };
        let memory = match self.alloc(req, vk::MemoryPropertyFlags::DEVICE_LOCAL) {
            Ok(m) => m,
            Err(e) => {
                // SAFETY: unused image.
                unsafe { self.device.destroy_image(image, None) };
                return Err(e);
            }
        };
        self.src = Some(SrcImage {
            image,
            memory,
            w,
            h,
        });
        // SAFETY: binding fresh memory to a fresh image.
        unsafe { self.device.bind_image_memory(image, memory, 0) }.ctx("vkBindImageMemory")
    }

    /// Uploads `rgba` (`w`×`h`) and records and submits its blit to the next swapchain image.
    /// `fb` is the window's framebuffer size, used when the surface does not fix the extent;
    /// `overlay` is blended in on the way (its mask must be built already).
    pub(crate) fn prepare(
        &mut self,
        rgba: &[u8],
        w: u32,
        h: u32,
        fb: (u32, u32),
        overlay: &mut StatusOverlay,
    ) -> Result<(), DisplayError> {
        let need = (w as usize) * (h as usize) * 4;
        if w == 0 || h == 0 || rgba.len() != need {
            return Err(DisplayError::BadImage {
                w,
                h,
                len: rgba.len(),
                need,
            });
        }
        // SAFETY: waiting on our own fence, with a timeout.
        unsafe { self.device.wait_for_fences(&[self.fence], true, WAIT_NS) }
            .ctx("vkWaitForFences")?;
        self.pending = Pending::Nothing;
        let mut index = None;
        for _ in 0..3 {
            if (self.stale || self.swap.is_none()) && !self.recreate(fb)? {
                self.pending = Pending::Skipped;
                return Ok(());
            }
            let handle = self
                .swap
                .as_ref()
                .map_or(vk::SwapchainKHR::null(), |s| s.handle);
            // SAFETY: the semaphore is unsignalled: its last wait completed before the fence.
            match unsafe {
                self.swap_fn
                    .acquire_next_image(handle, WAIT_NS, self.acquired, vk::Fence::null())
            } {
                Ok((i, suboptimal)) => {
                    self.stale = suboptimal;
                    index = Some(i);
                    break;
                }
                Err(vk::Result::ERROR_OUT_OF_DATE_KHR) => self.stale = true,
                Err(e) => return Err(e).ctx("vkAcquireNextImageKHR"),
            }
        }
        let Some(index) = index else {
            return Err(DisplayError::Vulkan {
                call: "vkAcquireNextImageKHR",
                result: vk::Result::ERROR_OUT_OF_DATE_KHR,
            });
        };
        self.ensure_staging(need as u64)?;
        self.ensure_src(w, h)?;
        let (Some(st), Some(src), Some(swap)) = (&self.staging, &self.src, &self.swap) else {
            return Err(DisplayError::NotPrepared);
        };
        // SAFETY: the mapping is at least `need` bytes, no command reads it (fence waited) and
        // nothing else aliases it while the slice lives.
        let mapped = unsafe { std::slice::from_raw_parts_mut(st.ptr, need) };
        overlay.compose(rgba, mapped, w, h)?;
        let dst = swap.images[index as usize];
        self.record(st.buffer, src, dst, swap.extent)?;
        let waits = [self.acquired];
        let stages = [vk::PipelineStageFlags::TRANSFER];
        let cmds = [self.cmd];
        let signal = [swap.done[index as usize]];
        let submit = vk::SubmitInfo::default()
            .wait_semaphores(&waits)
            .wait_dst_stage_mask(&stages)
            .command_buffers(&cmds)
            .signal_semaphores(&signal);
        // SAFETY: the command buffer is fully recorded; the fence is reset just before use.
        unsafe {
            self.device
                .reset_fences(&[self.fence])
                .ctx("vkResetFences")?;
            self.device
                .queue_submit(self.queue, &[submit], self.fence)
                .ctx("vkQueueSubmit")?;
        }
        self.pending = Pending::Image(index);
        Ok(())
    }

    fn record(
        &self,
        buf: vk::Buffer,
        src: &SrcImage,
        dst: vk::Image,
        ext: vk::Extent2D,
    ) -> Result<(), DisplayError> {
        let d = &self.device;
        let range = vk::ImageSubresourceRange::default()
            .aspect_mask(vk::ImageAspectFlags::COLOR)
            .level_count(1)
            .layer_count(1);
        let layers = vk::ImageSubresourceLayers::default()
            .aspect_mask(vk::ImageAspectFlags::COLOR)
            .layer_count(1);
        let barrier = |image, old, new, src_access, dst_access| {
            vk::ImageMemoryBarrier::default()
                .image(image)
                .old_layout(old)
                .new_layout(new)
                .src_access_mask(src_access)
                .dst_access_mask(dst_access)
                .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                .subresource_range(range)
        };
        use vk::AccessFlags as A;
        use vk::ImageLayout as L;
        let t = vk::PipelineStageFlags::TRANSFER;
        let corner = |w: u32, h: u32| {
            [
                vk::Offset3D::default(),
                vk::Offset3D {
                    x: w as i32,
                    y: h as i32,
                    z: 1,
                },
            ]
        };
        // SAFETY: the command buffer is idle (fence waited) and every handle is live.
        unsafe {
            d.reset_command_buffer(self.cmd, vk::CommandBufferResetFlags::empty())
                .ctx("vkResetCommandBuffer")?;
            d.begin_command_buffer(
                self.cmd,
                &vk::CommandBufferBeginInfo::default()
                    .flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT),
            )
            .ctx("vkBeginCommandBuffer")?;
            d.cmd_pipeline_barrier(
                self.cmd,
                vk::PipelineStageFlags::TOP_OF_PIPE,
                t,
                vk::DependencyFlags::empty(),
                &[],
                &[],
                &[
                    barrier(
                        src.image,
                        L::UNDEFINED,
                        L::TRANSFER_DST_OPTIMAL,
                        A::empty(),
                        A::TRANSFER_WRITE,
                    ),
                    barrier(
                        dst,
                        L::UNDEFINED,
                        L::TRANSFER_DST_OPTIMAL,
                        A::empty(),
                        A::TRANSFER_WRITE,
                    ),
                ],
            );
            let copy = vk::BufferImageCopy::default()
                .image_subresource(layers)
                .image_extent(vk::Extent3D {
                    width: src.w,
                    height: src.h,
                    depth: 1,
                });
            d.cmd_copy_buffer_to_image(self.cmd, buf, src.image, L::TRANSFER_DST_OPTIMAL, &[copy]);
            d.cmd_pipeline_barrier(
                self.cmd,
                t,
                t,
                vk::DependencyFlags::empty(),
                &[],
                &[],
                &[barrier(
                    src.image,
                    L::TRANSFER_DST_OPTIMAL,
                    L::TRANSFER_SRC_OPTIMAL,
                    A::TRANSFER_WRITE,
                    A::TRANSFER_READ,
                )],
            );
            let same = src.w == ext.width && src.h == ext.height;
            let blit = vk::ImageBlit::default()
                .src_subresource(layers)
                .src_offsets(corner(src.w, src.h))
                .dst_subresource(layers)
                .dst_offsets(corner(ext.width, ext.height));
            let filter = if same {
                vk::Filter::NEAREST
            } else {
                self.filter
            };
            d.cmd_blit_image(
                self.cmd,
                src.image,
                L::TRANSFER_SRC_OPTIMAL,
                dst,
                L::TRANSFER_DST_OPTIMAL,
                &[blit],
                filter,
            );
            d.cmd_pipeline_barrier(
                self.cmd,
                t,
                vk::PipelineStageFlags::BOTTOM_OF_PIPE,
                vk::DependencyFlags::empty(),
                &[],
                &[],
                &[barrier(
                    dst,
                    L::TRANSFER_DST_OPTIMAL,
                    L::PRESENT_SRC_KHR,
                    A::TRANSFER_WRITE,
                    A::empty(),
                )],
            );
            d.end_command_buffer(self.cmd).ctx("vkEndCommandBuffer")?;
        }
        Ok(())
    }

    /// Presents the prepared image (FIFO: waits for vertical blank where the server has one).
    pub(crate) fn present(&mut self) -> Result<(), DisplayError> {
        let pending = std::mem::replace(&mut self.pending, Pending::Nothing);
        let index = match pending {
            Pending::Nothing => return Err(DisplayError::NotPrepared),
            Pending::Skipped => return Ok(()),
            Pending::Image(i) => i,
        };
        let Some(swap) = &self.swap else {
            return Err(DisplayError::NotPrepared);
        };
        let waits = [swap.done[index as usize]];
        let chains = [swap.handle];
        let indices = [index];
        let info = vk::PresentInfoKHR::default()
            .wait_semaphores(&waits)
            .swapchains(&chains)
            .image_indices(&indices);
        // SAFETY: the image was acquired and its blit submitted, signalling `waits`.
        match unsafe { self.swap_fn.queue_present(self.queue, &info) } {
            Ok(suboptimal) => self.stale |= suboptimal,
            Err(vk::Result::ERROR_OUT_OF_DATE_KHR) => self.stale = true,
            Err(e) => return Err(e).ctx("vkQueuePresentKHR"),
        }
        Ok(())
    }
}

fn pick_device(
    instance: &ash::Instance,
    surface_fn: &khr::surface::Instance,
    surface: vk::SurfaceKHR,
) -> Result<(vk::PhysicalDevice, u32), DisplayError> {
    // SAFETY: queries on a live instance and surface.
    unsafe {
        let devices = instance
            .enumerate_physical_devices()
            .ctx("vkEnumeratePhysicalDevices")?;
        for &p in &devices {
            let families = instance.get_physical_device_queue_family_properties(p);
            for (i, f) in families.iter().enumerate() {
                let i = i as u32;
                let ok = f
                    .queue_flags
                    .intersects(vk::QueueFlags::GRAPHICS | vk::QueueFlags::TRANSFER)
                    && surface_fn
                        .get_physical_device_surface_support(p, i, surface)
                        .unwrap_or(false);
                if ok {
                    return Ok((p, i));
                }
            }
        }
        Err(DisplayError::NoVulkan(format!(
            "none of {} Vulkan device(s) can present to this window",
            devices.len()
        )))
    }
}

impl Drop for Gpu {
    fn drop(&mut self) {
        // SAFETY: after the device is idle nothing uses any of these handles; null ones are
        // ignored by Vulkan.
        unsafe {
            let _ = self.device.device_wait_idle();
            if let Some(s) = self.swap.take() {
                self.destroy_swap(s);
            }
            if let Some(b) = self.staging.take() {
                self.free_buffer(b);
            }
            if let Some(s) = self.src.take() {
                self.free_src(s);
            }
            self.device.destroy_fence(self.fence, None);
            self.device.destroy_semaphore(self.acquired, None);
            self.device.destroy_command_pool(self.pool, None);
            self.device.destroy_device(None);
            self.surface_fn.destroy_surface(self.surface, None);
            self.instance.destroy_instance(None);
        }
    }
}
