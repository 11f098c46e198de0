//! The Vulkan context: loader, instance, the chosen physical device (discrete GPUs first),
//! one graphics queue, a command buffer with its fence, and memory for buffers and images.

use crate::backend::RenderError;
use ash::vk;

pub(crate) fn vkerr(what: &'static str) -> impl Fn(vk::Result) -> RenderError {
    move |e| RenderError::Vulkan(format!("{what}: {e}"))
}

/// Instance, device and queue, with one reusable command buffer.
pub(crate) struct Context {
    _entry: ash::Entry,
    instance: ash::Instance,
    pub physical: vk::PhysicalDevice,
    pub device: ash::Device,
    pub queue: vk::Queue,
    pool: vk::CommandPool,
    pub cmd: vk::CommandBuffer,
    fence: vk::Fence,
    memory: vk::PhysicalDeviceMemoryProperties,
    pub limits: vk::PhysicalDeviceLimits,
    pub device_name: String,
}

fn type_rank(t: vk::PhysicalDeviceType) -> u32 {
    match t {
        vk::PhysicalDeviceType::DISCRETE_GPU => 0,
        vk::PhysicalDeviceType::INTEGRATED_GPU => 1,
        vk::PhysicalDeviceType::VIRTUAL_GPU => 2,
        vk::PhysicalDeviceType::CPU => 3,
        _ => 4,
    }
}

impl Context {
    pub fn new() -> Result<Context, RenderError> {
        // SAFETY: loading the system Vulkan loader; its entry points are trusted.
        let entry = unsafe { ash::Entry::load() }
            .map_err(|e| RenderError::NoDevice(format!("cannot load the Vulkan loader: {e}")))?;
        let app = vk::ApplicationInfo::default()
            .application_name(c"tessera")
            .engine_name(c"tessera")
            .api_version(vk::make_api_version(0, 1, 1, 0));
        let ici = vk::InstanceCreateInfo::default().application_info(&app);
        // SAFETY: valid create info; the instance is destroyed in Drop.
        let instance = unsafe { entry.create_instance(&ici, None) }
            .map_err(|e| RenderError::NoDevice(format!("vkCreateInstance: {e}")))?;
        match Self::with_instance(entry.clone(), instance.clone()) {
            Ok(c) => Ok(c),
            Err(e) => {
                // SAFETY: nothing else was created from the instance.
                unsafe { instance.destroy_instance(None) };
                Err(e)
            }
        }
    }

    fn with_instance(entry: ash::Entry, instance: ash::Instance) -> Result<Context, RenderError> {
        // SAFETY: plain queries on a live instance.
        let physicals = unsafe { instance.enumerate_physical_devices() }
            .map_err(|e| RenderError::NoDevice(format!("vkEnumeratePhysicalDevices: {e}")))?;
        let mut best: Option<(u32, vk::PhysicalDevice, u32)> = None;
        for &pd in &physicals {
            // SAFETY: pd comes from this instance.
            let props = unsafe { instance.get_physical_device_properties(pd) };
            let queues = unsafe { instance.get_physical_device_queue_family_properties(pd) };
            let Some(qf) = queues
                .iter()
                .position(|q| q.queue_flags.contains(vk::QueueFlags::GRAPHICS))
            else {
                continue;
            };
            let rank = type_rank(props.device_type);
            if best.is_none_or(|(r, _, _)| rank < r) {
                best = Some((rank, pd, qf as u32));
            }
        }
        let Some((_, physical, family)) = best else {
            return Err(RenderError::NoDevice(
                "no physical device with a graphics queue".into(),
            ));
        };
        // SAFETY: queries on a live physical device.
        let props = unsafe { instance.get_physical_device_properties(physical) };
        let memory = unsafe { instance.get_physical_device_memory_properties(physical) };
        let device_name = props
            .device_name_as_c_str()
            .unwrap_or(c"?")
            .to_string_lossy()
            .into_owned();
        let prio = [1.0f32];
        let qci = [vk::DeviceQueueCreateInfo::default()
            .queue_family_index(family)
            .queue_priorities(&prio)];
        let dci = vk::DeviceCreateInfo::default().queue_create_infos(&qci);
        // SAFETY: valid create info; destroyed in Drop.
        let device = unsafe { instance.create_device(physical, &dci, None) }
            .map_err(|e| RenderError::NoDevice(format!("vkCreateDevice: {e}")))?;
        // SAFETY: family/index 0 was requested above.
        let queue = unsafe { device.get_device_queue(family, 0) };
        let pool_ci = vk::CommandPoolCreateInfo::default()
            .queue_family_index(family)
            .flags(vk::CommandPoolCreateFlags::RESET_COMMAND_BUFFER);
        let made = (|| {
            // SAFETY: objects on a live device, destroyed in Drop.
            let pool = unsafe { device.create_command_pool(&pool_ci, None) }
                .map_err(vkerr("vkCreateCommandPool"))?;
            let ai = vk::CommandBufferAllocateInfo::default()
                .command_pool(pool)
                .level(vk::CommandBufferLevel::PRIMARY)
                .command_buffer_count(1);
            let cmd = unsafe { device.allocate_command_buffers(&ai) }
                .map_err(vkerr("vkAllocateCommandBuffers"))?[0];
            let fence = unsafe { device.create_fence(&vk::FenceCreateInfo::default(), None) }
                .map_err(vkerr("vkCreateFence"))?;
            Ok((pool, cmd, fence))
        })();
        let (pool, cmd, fence) = match made {
            Ok(v) => v,
            Err(e) => {
                // SAFETY: the device is idle and owns nothing else of ours.
                unsafe { device.destroy_device(None) };
                return Err(e);
            }
        };
        Ok(Context {
            _entry: entry,
            instance,
            physical,
            device,
            queue,
            pool,
            cmd,
            fence,
            memory,
            limits: props.limits,
            device_name,
        })
    }

    pub fn format_features(&self, f: vk::Format) -> vk::FormatFeatureFlags {
        // SAFETY: a plain query.
        unsafe {
            self.instance
                .get_physical_device_format_properties(self.physical, f)
                .optimal_tiling_features
        }
    }

    /// Memory for an object with requirements `req`, of the first type in `want` it allows; on
    /// failure `release` destroys the object and the error names `what`.
    fn allocate_for(
        &self,
        req: &vk::MemoryRequirements,
        want: &[vk::MemoryPropertyFlags],
        what: &str,
        release: impl FnOnce(),
    ) -> Result<vk::DeviceMemory, RenderError> {
        let Some(mt) = self.memory_type(req.memory_type_bits, want) else {
            release();
            return Err(RenderError::Vulkan(format!("no memory type for {what}")));
        };
        let ai = vk::MemoryAllocateInfo::default()
            .allocation_size(req.size)
            .memory_type_index(mt);
        // SAFETY: a valid allocate info on a live device.
        unsafe { self.device.allocate_memory(&ai, None) }.map_err(|e| {
            release();
            RenderError::Vulkan(format!(
                "vkAllocateMemory ({what}, {} bytes): {e}",
                req.size
            ))
        })
    }

    /// A memory type allowed by `bits` having `want` (tried in order).
    pub fn memory_type(&self, bits: u32, want: &[vk::MemoryPropertyFlags]) -> Option<u32> {
        let n = self.memory.memory_type_count as usize;
        for w in want {
            for (i, t) in self.memory.memory_types[..n].iter().enumerate() {
                if bits & (1 << i) != 0 && t.property_flags.contains(*w) {
                    return Some(i as u32);
                }
            }
        }
        None
    }

    /// Begins recording the command buffer (after the previous submission finished).
    pub fn begin(&self) -> Result<vk::CommandBuffer, RenderError> {
        let bi = vk::CommandBufferBeginInfo::default()
            .flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT);
        // SAFETY: the command buffer is not pending (every submit waits for its fence).
        unsafe {
            self.device
                .reset_command_buffer(self.cmd, vk::CommandBufferResetFlags::empty())
                .map_err(vkerr("vkResetCommandBuffer"))?;
            self.device
                .begin_command_buffer(self.cmd, &bi)
                .map_err(vkerr("vkBeginCommandBuffer"))?;
        }
        Ok(self.cmd)
    }

    /// Ends, submits and waits for the command buffer.
    pub fn submit_and_wait(&self) -> Result<(), RenderError> {
        let cmds = [self.cmd];
        let si = [vk::SubmitInfo::default().command_buffers(&cmds)];
        // SAFETY: recorded by `begin`; the fence is unsignalled (reset after each wait).
        unsafe {
            self.device
                .end_command_buffer(self.cmd)
                .map_err(vkerr("vkEndCommandBuffer"))?;
            self.device
                .queue_submit(self.queue, &si, self.fence)
                .map_err(vkerr("vkQueueSubmit"))?;
            self.device
                .wait_for_fences(&[self.fence], true, u64::MAX)
                .map_err(vkerr("vkWaitForFences"))?;
            self.device
                .reset_fences(&[self.fence])
                .map_err(vkerr("vkResetFences"))?;
        }
        Ok(())
    }

    pub fn shader(&self, code: &[u8]) -> Result<vk::ShaderModule, RenderError> {
        if code.is_empty() {
            return Err(RenderError::Vulkan(
                "this build has no compiled shaders: install the Debian package `glslc` \
                 (cargo xtask setup) and rebuild"
                    .into(),
            ));
        }
        let words = ash::util::read_spv(&mut std::io::Cursor::new(code))
            .map_err(|e| RenderError::Vulkan(format!("bad SPIR-V: {e}")))?;
        let ci = vk::ShaderModuleCreateInfo::default().code(&words);
        // SAFETY: valid SPIR-V compiled by build.rs.
        unsafe { self.device.create_shader_module(&ci, None) }
            .map_err(vkerr("vkCreateShaderModule"))
    }
}

impl Drop for Context {
    fn drop(&mut self) {
        // SAFETY: every object made from the device was destroyed before (field order of the
        // owners); waiting for idle first.
        unsafe {
            let _ = self.device.device_wait_idle();
            self.device.destroy_fence(self.fence, None);
            self.device.destroy_command_pool(self.pool, None);
            self.device.destroy_device(None);
            self.instance.destroy_instance(None);
        }
    }
}

/// A buffer with its own memory, persistently mapped when host-visible.
pub(crate) struct Buffer {
    device: ash::Device,
    pub buffer: vk::Buffer,
    memory: vk::DeviceMemory,
    pub size: u64,
    mapped: *mut u8,
}

impl Buffer {
    /// A host-visible, coherent buffer of at least `size` bytes (never zero-sized).
    pub fn host(
        ctx: &Context,
        size: u64,
        usage: vk::BufferUsageFlags,
        readback: bool,
    ) -> Result<Buffer, RenderError> {
        let size = size.max(256);
        let ci = vk::BufferCreateInfo::default()
            .size(size)
            .usage(usage)
            .sharing_mode(vk::SharingMode::EXCLUSIVE);
        let d = &ctx.device;
        // SAFETY: valid create info on a live device; freed in Drop or on error below.
        let buffer = unsafe { d.create_buffer(&ci, None) }.map_err(vkerr("vkCreateBuffer"))?;
        let req = unsafe { d.get_buffer_memory_requirements(buffer) };
        use vk::MemoryPropertyFlags as M;
        let coherent = M::HOST_VISIBLE | M::HOST_COHERENT;
        let want: &[M] = if readback {
            &[coherent | M::HOST_CACHED, coherent]
        } else {
            &[coherent | M::DEVICE_LOCAL, coherent]
        };
        let memory = ctx.allocate_for(&req, want, "a host-visible coherent buffer", || unsafe {
            d.destroy_buffer(buffer, None)
        })?;
        let mapped = unsafe {
            d.bind_buffer_memory(buffer, memory, 0)
                .and_then(|_| d.map_memory(memory, 0, vk::WHOLE_SIZE, vk::MemoryMapFlags::empty()))
        };
        match mapped {
            Ok(p) => Ok(Buffer {
                device: d.clone(),
                buffer,
                memory,
                size,
                mapped: p.cast(),
            }),
            Err(e) => {
                unsafe {
                    d.destroy_buffer(buffer, None);
                    d.free_memory(memory, None);
                }
                Err(RenderError::Vulkan(format!(
                    "binding/mapping a buffer: {e}"
                )))
            }
        }
    }

    /// The mapped bytes. The GPU must not be using the buffer (every submit is waited for).
    pub fn bytes_mut(&mut self) -> &mut [u8] {
        // SAFETY: the mapping spans `size` bytes and lives as long as self; &mut self
        // excludes other host views.
        unsafe { std::slice::from_raw_parts_mut(self.mapped, self.size as usize) }
    }

    pub fn bytes(&self) -> &[u8] {
        // SAFETY: as bytes_mut, shared.
        unsafe { std::slice::from_raw_parts(self.mapped, self.size as usize) }
    }

    /// Copies `data` to the start of the buffer (which must be large enough).
    pub fn write<T: bytemuck::Pod>(&mut self, data: &[T]) {
        let src: &[u8] = bytemuck::cast_slice(data);
        self.bytes_mut()[..src.len()].copy_from_slice(src);
    }
}

impl Drop for Buffer {
    fn drop(&mut self) {
        // SAFETY: the owner waits for the GPU before dropping resources.
        unsafe {
            self.device.unmap_memory(self.memory);
            self.device.destroy_buffer(self.buffer, None);
            self.device.free_memory(self.memory, None);
        }
    }
}

/// A buffer that grows (is recreated larger) when asked for more than it holds.
pub(crate) struct GrowBuffer {
    pub buf: Option<Buffer>,
    usage: vk::BufferUsageFlags,
    readback: bool,
}

impl GrowBuffer {
    pub fn new(usage: vk::BufferUsageFlags, readback: bool) -> Self {
        GrowBuffer {
            buf: None,
            usage,
            readback,
        }
    }

    /// The buffer, at least `size` bytes; returns whether it was (re)created.
    pub fn ensure(&mut self, ctx: &Context, size: u64) -> Result<(&mut Buffer, bool), RenderError> {
        let grow = self.buf.as_ref().is_none_or(|b| b.size < size);
        if grow {
            self.buf = None;
            let cap = size.saturating_add(size / 4);
            self.buf = Some(Buffer::host(ctx, cap, self.usage, self.readback)?);
        }
        let b = self
            .buf
            .as_mut()
            .ok_or_else(|| RenderError::Vulkan("buffer missing".into()))?;
        Ok((b, grow))
    }
}

/// A 2D image with its memory and one view.
pub(crate) struct Image {
    device: ash::Device,
    pub image: vk::Image,
    pub view: vk::ImageView,
    memory: vk::DeviceMemory,
}

impl Image {
    pub fn new(
        ctx: &Context,
        format: vk::Format,
        extent: vk::Extent2D,
        usage: vk::ImageUsageFlags,
        aspect: vk::ImageAspectFlags,
    ) -> Result<Image, RenderError> {
        let d = &ctx.device;
        let ci = vk::ImageCreateInfo::default()
            .image_type(vk::ImageType::TYPE_2D)
            .format(format)
            .extent(vk::Extent3D {
                width: extent.width,
                height: extent.height,
                depth: 1,
            })
            .mip_levels(1)
            .array_layers(1)
            .samples(vk::SampleCountFlags::TYPE_1)
            .tiling(vk::ImageTiling::OPTIMAL)
            .usage(usage)
            .sharing_mode(vk::SharingMode::EXCLUSIVE)
            .initial_layout(vk::ImageLayout::UNDEFINED);
        // SAFETY: valid create infos; everything is released on error and in Drop.
        let image = unsafe { d.create_image(&ci, None) }.map_err(vkerr("vkCreateImage"))?;
        let req = unsafe { d.get_image_memory_requirements(image) };
        let want = [
            vk::MemoryPropertyFlags::DEVICE_LOCAL,
            vk::MemoryPropertyFlags::empty(),
        ];
        let memory = ctx.allocate_for(&req, &want, "an image", || unsafe {
            d.destroy_image(image, None)
        })?;
        let view = unsafe {
            d.bind_image_memory(image, memory, 0).and_then(|_| {
                let vci = vk::ImageViewCreateInfo::default()
                    .image(image)
                    .view_type(vk::ImageViewType::TYPE_2D)
                    .format(format)
                    .subresource_range(vk::ImageSubresourceRange {
                        aspect_mask: aspect,
                        base_mip_level: 0,
                        level_count: 1,
                        base_array_layer: 0,
                        layer_count: 1,
                    });
                d.create_image_view(&vci, None)
            })
        };
        match view {
            Ok(view) => Ok(Image {
                device: d.clone(),
                image,
                view,
                memory,
            }),
            Err(e) => {
                unsafe {
                    d.destroy_image(image, None);
                    d.free_memory(memory, None);
                }
                Err(RenderError::Vulkan(format!(
                    "binding an image / its view: {e}"
                )))
            }
        }
    }
}

impl Drop for Image {
    fn drop(&mut self) {
        // SAFETY: the owner waits for the GPU before dropping resources.
        unsafe {
            self.device.destroy_image_view(self.view, None);
            self.device.destroy_image(self.image, None);
            self.device.free_memory(self.memory, None);
        }
    }
}

/// Whether a hardware Vulkan GPU (discrete or integrated) is present: what `--backend auto`
/// asks before choosing Vulkan over the native CPU backend. False without a loader.
pub fn hardware_gpu_present() -> bool {
    // SAFETY: loading the system Vulkan loader; its entry points are trusted.
    let Ok(entry) = (unsafe { ash::Entry::load() }) else {
        return false;
    };
    let app = vk::ApplicationInfo::default().api_version(vk::make_api_version(0, 1, 1, 0));
    let ici = vk::InstanceCreateInfo::default().application_info(&app);
    // SAFETY: valid create info; the instance is destroyed below.
    let Ok(instance) = (unsafe { entry.create_instance(&ici, None) }) else {
        return false;
    };
    // SAFETY: plain queries on a live instance, destroyed right after.
    let found = unsafe { instance.enumerate_physical_devices() }
        .unwrap_or_default()
        .iter()
        .any(|&pd| {
            let t = unsafe { instance.get_physical_device_properties(pd) }.device_type;
            type_rank(t) <= 1
        });
    // SAFETY: nothing else was created from the instance.
    unsafe { instance.destroy_instance(None) };
    found
}
