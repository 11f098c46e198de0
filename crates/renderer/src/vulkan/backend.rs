//! [`VulkanBackend`]: per frame, sort and classify the piece once on the CPU (rayon) into one
//! vertex buffer, then for each tile draw the opaque pass and the volume with that tile's
//! projection, restricted to the piece's footprint, and read the result back.

use super::classify::{Bounds2, Classifier, PtVertex, P2, SLOT_INDICES, SLOT_VERTS};
use super::context::{Context, GrowBuffer};
use super::pipelines::{OpaqueVertex, Pipelines};
use super::preint::{psi_table, TfTable};
use super::sort::{self, SortKey};
use super::targets::{Descriptors, Targets};
use crate::backend::{Backend, FrameView, RenderError, RenderTimings, TileImage};
use crate::scene::Scene;
use ash::vk;
use geom::{DMat4, DVec3, DVec4, Rect};
use rayon::prelude::*;
use std::time::Instant;

/// Tets per classification chunk (one rayon task).
const CHUNK: usize = 4096;
/// Tets are clipped this fraction beyond the near plane, so that the rasterizer's own near
/// clipping never cuts a fan.
const NEAR_MARGIN: f64 = 1e-4;

/// What is kept between frames of the same scene generation.
#[derive(Default)]
struct Cache {
    generation: Option<u64>,
    sort_key: SortKey,
    prep: Vec<[f64; 4]>,
    bounds: Option<geom::Aabb>,
    tri_indices: u32,
    line_indices: u32,
    tf_cells: u32,
    tf_lo: f32,
    tf_inv_range: f32,
    // Per-frame scratch, reused.
    eye: Vec<DVec3>,
    keys: Vec<(u64, u32)>,
    order: Vec<u32>,
    chunk_slots: Vec<usize>,
    index_slots: usize,
}

struct Gpu {
    // Field order is drop order: everything before `pipelines` and the context.
    targets: Option<Targets>,
    descriptors: Descriptors,
    vertices: GrowBuffer,
    indices: GrowBuffer,
    opaque_vertices: GrowBuffer,
    opaque_indices: GrowBuffer,
    tf_nodes: GrowBuffer,
    tf_segs: GrowBuffer,
    psi: GrowBuffer,
    read_color: GrowBuffer,
    read_depth: GrowBuffer,
    pipelines: Pipelines,
}

/// Projected tetrahedra and opaque surfaces on the Vulkan graphics pipeline (any Vulkan 1.1
/// device: discrete GPUs are preferred, lavapipe works). Headless.
pub struct VulkanBackend {
    gpu: Gpu,
    cache: Cache,
    ctx: Context,
    /// The visibility-sort key (see [`SortKey`]); changing it takes effect at the next frame.
    pub sort_key: SortKey,
    /// Benchmarking only: draw the volume with a constant-colour fragment shader, to measure
    /// the device's raw triangle setup and fill rates on the frame's real geometry.
    pub trivial_shader: bool,
}

impl std::fmt::Debug for VulkanBackend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VulkanBackend")
            .field("device", &self.ctx.device_name)
            .field("sort_key", &self.sort_key)
            .finish()
    }
}

fn mat_f32(m: DMat4) -> [f32; 16] {
    m.as_mat4().to_cols_array()
}

impl VulkanBackend {
    /// Opens the first suitable Vulkan device. `RenderError::NoDevice` (naming the Debian
    /// package mesa-vulkan-drivers) when there is no loader or device.
    pub fn new() -> Result<VulkanBackend, RenderError> {
        let ctx = Context::new()?;
        let pipelines = Pipelines::new(&ctx)?;
        let descriptors = Descriptors::new(&ctx, &pipelines)?;
        use vk::BufferUsageFlags as B;
        let mut gpu = Gpu {
            targets: None,
            descriptors,
            vertices: GrowBuffer::new(B::VERTEX_BUFFER, false),
            indices: GrowBuffer::new(B::INDEX_BUFFER, false),
            opaque_vertices: GrowBuffer::new(B::VERTEX_BUFFER, false),
            opaque_indices: GrowBuffer::new(B::INDEX_BUFFER, false),
            tf_nodes: GrowBuffer::new(B::STORAGE_BUFFER, false),
            tf_segs: GrowBuffer::new(B::STORAGE_BUFFER, false),
            psi: GrowBuffer::new(B::STORAGE_BUFFER, false),
            read_color: GrowBuffer::new(B::TRANSFER_DST, true),
            read_depth: GrowBuffer::new(B::TRANSFER_DST, true),
            pipelines,
        };
        let table = psi_table();
        gpu.psi
            .ensure(&ctx, std::mem::size_of_val(table) as u64)?
            .0
            .write(table);
        Ok(VulkanBackend {
            gpu,
            cache: Cache::default(),
            ctx,
            sort_key: SortKey::default(),
            trivial_shader: false,
        })
    }

    /// The Vulkan device's name (e.g. "llvmpipe (LLVM 15.0.6, 256 bits)").
    pub fn device_name(&self) -> &str {
        &self.ctx.device_name
    }

    fn upload_scene(&mut self, scene: &Scene) -> Result<(), RenderError> {
        let c = &mut self.cache;
        let g = &mut self.gpu;
        c.prep = sort::prepare(&scene.piece.points, &scene.piece.tets, self.sort_key);
        c.sort_key = self.sort_key;
        let b = scene.bounds();
        c.bounds = (!b.is_empty()).then_some(b);
        let o = &scene.opaque;
        let verts: Vec<OpaqueVertex> = o
            .points
            .iter()
            .zip(&o.colors)
            .map(|(&pos, &color)| OpaqueVertex { pos, color })
            .collect();
        g.opaque_vertices
            .ensure(&self.ctx, std::mem::size_of_val(verts.as_slice()) as u64)?
            .0
            .write(&verts);
        let mut idx: Vec<u32> = o.triangles.iter().flatten().copied().collect();
        c.tri_indices = idx.len() as u32;
        idx.extend(o.lines.iter().flatten());
        c.line_indices = idx.len() as u32 - c.tri_indices;
        g.opaque_indices
            .ensure(&self.ctx, std::mem::size_of_val(idx.as_slice()) as u64)?
            .0
            .write(&idx);
        let tf = TfTable::build(&scene.tf);
        g.tf_nodes
            .ensure(&self.ctx, std::mem::size_of_val(tf.nodes.as_slice()) as u64)?
            .0
            .write(&tf.nodes);
        g.tf_segs
            .ensure(&self.ctx, std::mem::size_of_val(tf.segs.as_slice()) as u64)?
            .0
            .write(&tf.segs);
        c.tf_cells = tf.segs.len() as u32;
        c.tf_lo = tf.lo;
        c.tf_inv_range = tf.inv_range;
        c.generation = Some(scene.generation);
        Ok(())
    }

    /// Sorts and classifies the volume into the vertex buffer; returns slots and NDC bounds.
    fn build_volume(
        &mut self,
        scene: &Scene,
        view: &FrameView,
        proj: DMat4,
        near: f64,
        far: f64,
        t: &mut RenderTimings,
    ) -> Result<(usize, Bounds2), RenderError> {
        let piece = &scene.piece;
        if !scene.volume || piece.tets.is_empty() {
            return Ok((0, Bounds2::EMPTY));
        }
        let cam = &view.camera;
        let c = &mut self.cache;
        let start = Instant::now();
        sort::back_to_front(
            &c.prep,
            cam.position,
            cam.direction(),
            cam.parallel,
            &mut c.keys,
            &mut c.order,
        );
        t.sort_s += start.elapsed().as_secs_f64();
        let start = Instant::now();
        let v = cam.view_matrix();
        piece
            .points
            .par_iter()
            .map(|p| {
                v.transform_point3(DVec3::new(
                    f64::from(p[0]),
                    f64::from(p[1]),
                    f64::from(p[2]),
                ))
            })
            .collect_into_vec(&mut c.eye);
        let cl = Classifier {
            eye: &c.eye,
            scalars: &piece.scalars,
            proj,
            parallel: cam.parallel,
            near: near * (1.0 + NEAR_MARGIN),
            far,
        };
        let tets = &piece.tets;
        c.order
            .par_chunks(CHUNK)
            .map(|ch| ch.iter().map(|&i| cl.slots(tets[i as usize])).sum())
            .collect_into_vec(&mut c.chunk_slots);
        let slots: usize = c.chunk_slots.iter().sum();
        if slots == 0 {
            t.classify_s += start.elapsed().as_secs_f64();
            return Ok((0, Bounds2::EMPTY));
        }
        let bytes = (slots * SLOT_VERTS * std::mem::size_of::<PtVertex>()) as u64;
        let buf = self.gpu.vertices.ensure(&self.ctx, bytes)?.0;
        let all: &mut [PtVertex] = bytemuck::cast_slice_mut(&mut buf.bytes_mut()[..bytes as usize]);
        let mut parts = Vec::with_capacity(c.chunk_slots.len());
        let mut rest = all;
        for (&n, ch) in c.chunk_slots.iter().zip(c.order.chunks(CHUNK)) {
            let (head, tail) = rest.split_at_mut(n * SLOT_VERTS);
            parts.push((ch, head));
            rest = tail;
        }
        let bounds = parts
            .into_par_iter()
            .map(|(ch, out)| {
                let mut b = Bounds2::EMPTY;
                let mut at = 0;
                for &i in ch {
                    let tet = tets[i as usize];
                    let n = cl.slots(tet) * SLOT_VERTS;
                    cl.emit(tet, &mut out[at..at + n], &mut b);
                    at += n;
                }
                b
            })
            .reduce(|| Bounds2::EMPTY, Bounds2::union);
        if c.index_slots < slots {
            let want = slots + slots / 4;
            let bytes = (want * SLOT_INDICES.len() * 4) as u64;
            let ib = self.gpu.indices.ensure(&self.ctx, bytes)?.0;
            let idx: &mut [u32] = bytemuck::cast_slice_mut(&mut ib.bytes_mut()[..bytes as usize]);
            idx.par_chunks_mut(SLOT_INDICES.len())
                .enumerate()
                .for_each(|(s, out)| {
                    for (o, k) in out.iter_mut().zip(SLOT_INDICES) {
                        *o = (s * SLOT_VERTS) as u32 + k;
                    }
                });
            c.index_slots = want;
        }
        t.classify_s += start.elapsed().as_secs_f64();
        Ok((slots, bounds))
    }

    /// NDC bounds of the opaque geometry; `None` if some of it is behind the near plane
    /// (then the whole wall is its footprint).
    fn opaque_bounds(scene: &Scene, view_proj: DMat4, v: DMat4, near: f64) -> Option<Bounds2> {
        let mut b = Bounds2::EMPTY;
        for p in &scene.opaque.points {
            let w = DVec3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
            if -v.transform_point3(w).z < near {
                return None;
            }
            let c = view_proj * DVec4::new(w.x, w.y, w.z, 1.0);
            b.add(P2::new(c.x / c.w, c.y / c.w));
        }
        Some(b)
    }

    fn ensure_targets(&mut self, w: u32, h: u32) -> Result<(), RenderError> {
        let max = self.ctx.limits.max_image_dimension2_d;
        if w > max || h > max {
            return Err(RenderError::Invalid(format!(
                "a {w}×{h} tile is larger than the device's {max}-pixel image limit"
            )));
        }
        let fits = self
            .gpu
            .targets
            .as_ref()
            .is_some_and(|t| t.extent.width >= w && t.extent.height >= h);
        if !fits {
            let old = self
                .gpu
                .targets
                .take()
                .map(|t| t.extent)
                .unwrap_or_default();
            let extent = vk::Extent2D {
                width: w.max(old.width),
                height: h.max(old.height),
            };
            self.gpu.targets = Some(Targets::new(&self.ctx, &self.gpu.pipelines, extent)?);
        }
        Ok(())
    }

    /// Renders wall rectangle `r` (w × h pixels); returns its colour and depth.
    #[allow(clippy::too_many_arguments)]
    fn render_rect(
        &mut self,
        scene: &Scene,
        view: &FrameView,
        r: Rect,
        near: f64,
        far: f64,
        slots: usize,
        t: &mut RenderTimings,
    ) -> Result<(Vec<[f32; 4]>, Vec<f32>), RenderError> {
        let (w, h) = (r.w as u32, r.h as u32);
        self.ensure_targets(w, h)?;
        let cam = &view.camera;
        let proj = cam.tile_projection(view.wall_width, view.wall_height, r, near, far);
        let viewm = cam.view_matrix();
        let start = Instant::now();
        let g = &self.gpu;
        let c = &self.cache;
        let (Some(tg), Some(nodes), Some(segs), Some(psi)) =
            (&g.targets, &g.tf_nodes.buf, &g.tf_segs.buf, &g.psi.buf)
        else {
            return Err(RenderError::Vulkan("render resources missing".into()));
        };
        g.descriptors
            .update(tg.depth.view, [nodes.buffer, segs.buffer, psi.buffer]);
        let d = &self.ctx.device;
        let cmd = self.ctx.begin()?;
        let clear = [
            vk::ClearValue {
                color: vk::ClearColorValue { float32: [0.0; 4] },
            },
            vk::ClearValue {
                depth_stencil: vk::ClearDepthStencilValue {
                    depth: 1.0,
                    stencil: 0,
                },
            },
        ];
        let area = vk::Rect2D {
            offset: vk::Offset2D { x: 0, y: 0 },
            extent: vk::Extent2D {
                width: w,
                height: h,
            },
        };
        let rp = vk::RenderPassBeginInfo::default()
            .render_pass(g.pipelines.render_pass)
            .framebuffer(tg.framebuffer)
            .render_area(area)
            .clear_values(&clear);
        let viewport = vk::Viewport {
            x: 0.0,
            y: 0.0,
            width: w as f32,
            height: h as f32,
            min_depth: 0.0,
            max_depth: 1.0,
        };
        let vf = vk::ShaderStageFlags::VERTEX | vk::ShaderStageFlags::FRAGMENT;
        // SAFETY: recording into our command buffer with live resources; every buffer bound
        // is non-empty and every draw stays within the data written this frame.
        unsafe {
            d.cmd_begin_render_pass(cmd, &rp, vk::SubpassContents::INLINE);
            d.cmd_set_viewport(cmd, 0, &[viewport]);
            d.cmd_set_scissor(cmd, 0, &[area]);
            let (ov, oi) = (&g.opaque_vertices.buf, &g.opaque_indices.buf);
            if let (Some(ov), Some(oi)) = (ov, oi) {
                if c.tri_indices + c.line_indices > 0 {
                    let mut pc = [0f32; 32];
                    pc[..16].copy_from_slice(&mat_f32(proj));
                    pc[16..].copy_from_slice(&mat_f32(viewm));
                    d.cmd_bind_vertex_buffers(cmd, 0, &[ov.buffer], &[0]);
                    d.cmd_bind_index_buffer(cmd, oi.buffer, 0, vk::IndexType::UINT32);
                    for (pipe, n, first) in [
                        (g.pipelines.triangles, c.tri_indices, 0),
                        (g.pipelines.lines, c.line_indices, c.tri_indices),
                    ] {
                        if n > 0 {
                            d.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::GRAPHICS, pipe);
                            d.cmd_push_constants(
                                cmd,
                                g.pipelines.opaque_layout,
                                vf,
                                0,
                                bytemuck::cast_slice(&pc),
                            );
                            d.cmd_draw_indexed(cmd, n, 1, first, 0, 0);
                        }
                    }
                }
            }
            d.cmd_next_subpass(cmd, vk::SubpassContents::INLINE);
            if let (true, Some(vb), Some(ib)) = (slots > 0, &g.vertices.buf, &g.indices.buf) {
                let mut pc = [0f32; 24];
                pc[..16].copy_from_slice(&mat_f32(proj));
                pc[16] = proj.col(2).z as f32;
                pc[17] = proj.col(3).z as f32;
                pc[18] = near as f32;
                pc[20] = 1.0 / scene.unit_distance;
                pc[21] = c.tf_lo;
                pc[22] = c.tf_inv_range;
                pc[23] = c.tf_cells as f32;
                let pipe = if self.trivial_shader {
                    g.pipelines.volume_trivial
                } else {
                    g.pipelines.volume
                };
                d.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::GRAPHICS, pipe);
                d.cmd_bind_descriptor_sets(
                    cmd,
                    vk::PipelineBindPoint::GRAPHICS,
                    g.pipelines.volume_layout,
                    0,
                    &[g.descriptors.set],
                    &[],
                );
                d.cmd_push_constants(
                    cmd,
                    g.pipelines.volume_layout,
                    vf,
                    0,
                    bytemuck::cast_slice(&pc),
                );
                d.cmd_bind_vertex_buffers(cmd, 0, &[vb.buffer], &[0]);
                d.cmd_bind_index_buffer(cmd, ib.buffer, 0, vk::IndexType::UINT32);
                d.cmd_draw_indexed(cmd, (slots * SLOT_INDICES.len()) as u32, 1, 0, 0, 0);
            }
            d.cmd_end_render_pass(cmd);
        }
        self.ctx.submit_and_wait()?;
        t.raster_s += start.elapsed().as_secs_f64();

        let start = Instant::now();
        let px = u64::from(w) * u64::from(h);
        let half = self.gpu.pipelines.color_format == vk::Format::R16G16B16A16_SFLOAT;
        let csize = if half { 8 } else { 16 };
        self.gpu.read_color.ensure(&self.ctx, px * csize)?;
        self.gpu.read_depth.ensure(&self.ctx, px * 4)?;
        let (Some(tg), Some(rc), Some(rd)) = (
            &self.gpu.targets,
            &self.gpu.read_color.buf,
            &self.gpu.read_depth.buf,
        ) else {
            return Err(RenderError::Vulkan("readback resources missing".into()));
        };
        let cmd = self.ctx.begin()?;
        let region = |aspect| vk::BufferImageCopy {
            buffer_offset: 0,
            buffer_row_length: 0,
            buffer_image_height: 0,
            image_subresource: vk::ImageSubresourceLayers {
                aspect_mask: aspect,
                mip_level: 0,
                base_array_layer: 0,
                layer_count: 1,
            },
            image_offset: vk::Offset3D { x: 0, y: 0, z: 0 },
            image_extent: vk::Extent3D {
                width: w,
                height: h,
                depth: 1,
            },
        };
        // SAFETY: both images are in TRANSFER_SRC_OPTIMAL (the render pass's final layout);
        // the buffers hold w·h pixels.
        unsafe {
            d.cmd_copy_image_to_buffer(
                cmd,
                tg.color.image,
                vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                rc.buffer,
                &[region(vk::ImageAspectFlags::COLOR)],
            );
            d.cmd_copy_image_to_buffer(
                cmd,
                tg.depth.image,
                vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                rd.buffer,
                &[region(vk::ImageAspectFlags::DEPTH)],
            );
            let barrier = vk::MemoryBarrier::default()
                .src_access_mask(vk::AccessFlags::TRANSFER_WRITE)
                .dst_access_mask(vk::AccessFlags::HOST_READ);
            d.cmd_pipeline_barrier(
                cmd,
                vk::PipelineStageFlags::TRANSFER,
                vk::PipelineStageFlags::HOST,
                vk::DependencyFlags::empty(),
                &[barrier],
                &[],
                &[],
            );
        }
        self.ctx.submit_and_wait()?;
        let n = px as usize;
        let color: Vec<[f32; 4]> = if half {
            let src: &[[u16; 4]] = bytemuck::cast_slice(&rc.bytes()[..n * 8]);
            src.iter()
                .map(|p| p.map(|b| half::f16::from_bits(b).to_f32()))
                .collect()
        } else {
            bytemuck::cast_slice(&rc.bytes()[..n * 16]).to_vec()
        };
        let depth: Vec<f32> = bytemuck::cast_slice(&rd.bytes()[..n * 4]).to_vec();
        t.readback_s += start.elapsed().as_secs_f64();
        Ok((color, depth))
    }
}

/// Wall pixels covered by NDC bounds (with a one-pixel margin), clamped to the wall.
fn footprint(b: &Bounds2, wall_w: u32, wall_h: u32) -> Option<Rect> {
    if b.is_empty() {
        return None;
    }
    let (ww, wh) = (f64::from(wall_w), f64::from(wall_h));
    let px = |n: f64, size: f64| ((n + 1.0) * 0.5 * size).clamp(-1.0, size + 1.0);
    let x0 = px(b.min.x, ww).floor() as i64 - 1;
    let x1 = px(b.max.x, ww).ceil() as i64 + 1;
    let y0 = px(b.min.y, wh).floor() as i64 - 1;
    let y1 = px(b.max.y, wh).ceil() as i64 + 1;
    Rect::new(x0, y0, x1 - x0, y1 - y0).intersect(&Rect::new(
        0,
        0,
        i64::from(wall_w),
        i64::from(wall_h),
    ))
}

impl Backend for VulkanBackend {
    fn name(&self) -> &'static str {
        "vulkan"
    }

    fn render(
        &mut self,
        scene: &Scene,
        view: &FrameView,
    ) -> Result<(Vec<TileImage>, RenderTimings), RenderError> {
        scene.validate()?;
        view.camera
            .validate()
            .map_err(|e| RenderError::Invalid(format!("camera: {e}")))?;
        if self.cache.generation != Some(scene.generation) || self.cache.sort_key != self.sort_key {
            self.upload_scene(scene)?;
        }
        let mut t = RenderTimings::default();
        let bounds = self.cache.bounds.unwrap_or(geom::Aabb::EMPTY);
        let (near, far) = view.near_far(&bounds);
        let (ww, wh) = (view.wall_width, view.wall_height);
        let wall = Rect::new(0, 0, i64::from(ww), i64::from(wh));
        let proj = view.camera.tile_projection(ww, wh, wall, near, far);
        let (slots, vol_bounds) = self.build_volume(scene, view, proj, near, far, &mut t)?;
        let v = view.camera.view_matrix();
        let opaque = if scene.opaque.triangles.is_empty() && scene.opaque.lines.is_empty() {
            Some(Bounds2::EMPTY)
        } else {
            Self::opaque_bounds(scene, proj * v, v, near)
        };
        let fp = match opaque {
            Some(o) => footprint(&vol_bounds.union(o), ww, wh),
            None => Some(wall),
        };
        let mut out = Vec::with_capacity(view.tiles.len());
        for &tile in &view.tiles {
            let n = tile.area().max(0) as usize;
            let mut img = TileImage {
                rect: tile,
                color: vec![[0.0; 4]; n],
                depth: vec![1.0; n],
                footprint: fp.and_then(|f| f.intersect(&tile)),
            };
            if let Some(r) = img.footprint {
                let (color, depth) = self.render_rect(scene, view, r, near, far, slots, &mut t)?;
                let (rw, tw) = (r.w as usize, tile.w as usize);
                for row in 0..r.h as usize {
                    let dst = (r.y - tile.y) as usize * tw + row * tw + (r.x - tile.x) as usize;
                    img.color[dst..dst + rw].copy_from_slice(&color[row * rw..(row + 1) * rw]);
                    img.depth[dst..dst + rw].copy_from_slice(&depth[row * rw..(row + 1) * rw]);
                }
            }
            out.push(img);
        }
        Ok((out, t))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn footprint_covers_bounds_with_margin_and_clamps() {
        let b = Bounds2 {
            min: P2::new(-0.5, -1.5),
            max: P2::new(0.0, 0.1),
        };
        assert_eq!(footprint(&b, 100, 100), Some(Rect::new(24, 0, 27, 57)));
        assert_eq!(footprint(&Bounds2::EMPTY, 100, 100), None);
        let off = Bounds2 {
            min: P2::new(1.5, 0.0),
            max: P2::new(2.0, 0.5),
        };
        assert_eq!(footprint(&off, 100, 100), None);
    }
}
