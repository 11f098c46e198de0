//! Writes small PLOT3D grid and solution files in every layout the reader detects (shared by
//! the PLOT3D tests and the fuzz tests).

#[derive(Clone, Copy, Debug)]
pub struct Variant {
    pub f64: bool,
    pub big: bool,
    pub iblank: bool,
    pub markers: bool,
    pub prefix: bool,
    pub trailing: usize,
}

pub const DIMS: [usize; 3] = [4, 3, 5];

pub fn all_variants() -> Vec<Variant> {
    let mut v = Vec::new();
    for bits in 0..32u32 {
        v.push(Variant {
            f64: bits & 1 != 0,
            big: bits & 2 != 0,
            iblank: bits & 4 != 0,
            markers: bits & 8 != 0,
            prefix: bits & 16 != 0,
            trailing: if bits & 8 == 0 {
                (bits as usize * 7) % 40
            } else {
                0
            },
        });
    }
    v
}

struct Out {
    v: Variant,
    b: Vec<u8>,
}

impl Out {
    fn int(&mut self, x: i32) {
        self.b.extend(if self.v.big {
            x.to_be_bytes()
        } else {
            x.to_le_bytes()
        });
    }
    fn real(&mut self, x: f64) {
        if self.v.f64 {
            self.b.extend(if self.v.big {
                x.to_be_bytes()
            } else {
                x.to_le_bytes()
            });
        } else {
            let x = x as f32;
            self.b.extend(if self.v.big {
                x.to_be_bytes()
            } else {
                x.to_le_bytes()
            });
        }
    }
    fn record(&mut self, len: usize, body: impl FnOnce(&mut Out)) {
        if self.v.markers {
            self.int(len as i32);
        }
        body(self);
        if self.v.markers {
            self.int(len as i32);
        }
    }
    fn head(&mut self) {
        if self.v.prefix {
            self.record(4, |o| o.int(1));
        }
        self.record(12, |o| DIMS.iter().for_each(|&d| o.int(d as i32)));
    }
}

fn n() -> usize {
    DIMS.iter().product()
}

/// Grid point p's coordinates: a sheared box, so every axis differs.
pub fn coord(p: usize, axis: usize) -> f64 {
    let (i, j, k) = (p % DIMS[0], p / DIMS[0] % DIMS[1], p / (DIMS[0] * DIMS[1]));
    [
        i as f64 + 0.25 * k as f64,
        0.5 * j as f64,
        2.0 * k as f64 + 0.125 * i as f64,
    ][axis]
}

/// Q value c (0..5) at point p.
pub fn qval(p: usize, c: usize) -> f64 {
    [
        1.0 + 0.5 * (p % 3) as f64,
        0.25 * p as f64,
        -0.5,
        0.125 * c as f64,
        10.0 + p as f64,
    ][c]
}

pub fn write_grid(v: Variant) -> Vec<u8> {
    let mut o = Out { v, b: Vec::new() };
    o.head();
    let w = if v.f64 { 8 } else { 4 };
    let len = n() * (3 * w + if v.iblank { 4 } else { 0 });
    o.record(len, |o| {
        for a in 0..3 {
            (0..n()).for_each(|p| o.real(coord(p, a)));
        }
        if v.iblank {
            (0..n()).for_each(|p| o.int(iblank(p)));
        }
    });
    o.b.extend(std::iter::repeat_n(0u8, v.trailing));
    o.b
}

pub fn write_q(v: Variant) -> Vec<u8> {
    let mut o = Out { v, b: Vec::new() };
    o.head();
    let w = if v.f64 { 8 } else { 4 };
    o.record(4 * w, |o| {
        [0.5, 2.0, 1000.0, 3.5].into_iter().for_each(|x| o.real(x))
    });
    o.record(5 * n() * w, |o| {
        for c in 0..5 {
            (0..n()).for_each(|p| o.real(qval(p, c)));
        }
    });
    o.b.extend(std::iter::repeat_n(0u8, v.trailing));
    o.b
}

/// IBLANK of point p: one hole (0) at point 5, -1 (kept) on every seventh point, else 1.
pub fn iblank(p: usize) -> i32 {
    if p == BLANKED {
        0
    } else if p.is_multiple_of(7) {
        -1
    } else {
        1
    }
}

/// The point with IBLANK 0: (1, 1, 0), a corner of the 4 hexes around it in layer k = 0.
pub const BLANKED: usize = 5;
