//! Marching tetrahedra on a grid: a sphere's level set has the sphere's area to within the
//! linear interpolation's error, lies on the sphere, and is oriented towards lower scalars.

use renderer::isosurface::piece_isosurface;
use renderer::reference::scenes::grid_piece;

#[test]
fn sphere_level_set() {
    let piece = grid_piece(24, [-1.0; 3], [1.0; 3], |p| {
        (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt()
    });
    let m = piece_isosurface(&piece, 0.7, [0.5, 0.5, 0.5]);
    assert!(m.triangles.len() > 1000);
    assert_eq!(m.colors.len(), m.points.len());
    let mut area = 0.0f64;
    for t in &m.triangles {
        let [a, b, c] = t.map(|i| geom::Vec3::from(m.points[i as usize]).as_dvec3());
        let n = (b - a).cross(c - a);
        area += n.length() / 2.0;
        // s = |p| grows outwards: normals point inwards, towards lower scalars
        assert!(n.dot((a + b + c) / 3.0) < 0.0);
    }
    let exact = 4.0 * std::f64::consts::PI * 0.49;
    assert!((area / exact - 1.0).abs() < 0.02, "{area} vs {exact}");
    // every vertex is on the level set of the interpolated distance: within a cell's chord error
    for p in &m.points {
        let r = geom::Vec3::from(*p).length();
        assert!((r - 0.7).abs() < 0.01, "{r}");
    }
}
