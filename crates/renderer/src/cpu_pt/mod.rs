//! Native CPU projected-tetrahedra rasterizer (owned by renderer C).
