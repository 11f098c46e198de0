//! Transfer-function loading: the TOML format and ParaView's preset JSON, against values
//! computed by hand from the formulas, and their error messages.

use renderer::transfer::{default_unit_distance, ColorSpace, TransferError, TransferFunction};

#[test]
fn toml_explicit_nodes_with_midpoint_and_sharpness() {
    let tf = TransferFunction::from_toml(
        r#"
name = "two"
color_space = "RGB"
color = [[0.0, 0.0, 0.0, 1.0, 0.25, 0.0], [10.0, 1.0, 0.0, 0.0]]
opacity = [[0.0, 0.0, 0.5, 1.0], [10.0, 0.8]]
"#,
    )
    .unwrap();
    assert_eq!(tf.name, "two");
    assert_eq!(tf.color.space, ColorSpace::Rgb);
    assert_eq!(tf.range(), (0.0, 10.0));
    // colour: m = 0.25 at x = 1.25 (t = 0.125) → s = 0.25: (0.25, 0, 0.75)
    let c = tf.color_at(1.25);
    assert!((c[0] - 0.25).abs() < 1e-12 && c[1] == 0.0 && (c[2] - 0.75).abs() < 1e-12);
    // opacity: σ = 1 → a step at t = ½
    assert_eq!(tf.opacity_at(4.9), 0.0);
    assert_eq!(tf.opacity_at(5.0), 0.8);
}

#[test]
fn toml_preset_with_range_and_default_opacity() {
    let tf =
        TransferFunction::from_toml("preset = \"grayscale\"\nrange = [100.0, 300.0]\n").unwrap();
    assert_eq!(tf.name, "Grayscale");
    assert_eq!(tf.range(), (100.0, 300.0));
    assert!((tf.opacity_at(150.0) - 0.25).abs() < 1e-12);
    assert!((tf.color_at(250.0)[1] - 0.75).abs() < 1e-12);
}

#[test]
fn toml_errors_name_the_key() {
    let e = TransferFunction::from_toml("color = [[0.0, 1.0]]")
        .unwrap_err()
        .to_string();
    assert!(e.contains("color[0]"), "{e}");
    let e = TransferFunction::from_toml("preset = \"jet\"\ncolor_space = \"CMYK\"")
        .unwrap_err()
        .to_string();
    assert!(e.contains("CMYK"), "{e}");
    let e = TransferFunction::from_toml("preset = \"jet\"\ncolour = 1")
        .unwrap_err()
        .to_string();
    assert!(e.contains("colour"), "{e}");
    let e = TransferFunction::from_toml("color = [[1.0, 0, 0, 0], [0.0, 1, 1, 1]]").unwrap_err();
    assert!(
        matches!(e, TransferError::Parse { .. }) && e.to_string().contains("node 1"),
        "{e}"
    );
    let e = TransferFunction::from_toml_named("preset = \"nope\"", "maps/x.toml")
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("maps/x.toml") && e.contains("nope"), "{e}");
}

const PARAVIEW_JSON: &str = r#"[
  {
    "ColorSpace" : "Lab",
    "Name" : "My Lab",
    "NanColor" : [1, 1, 0],
    "RGBPoints" : [-1, 0, 0, 0,  1, 1, 1, 1],
    "Points" : [-1, 0, 0.5, 0,  0, 0.2, 0.5, 0,  1, 1, 0.5, 0]
  },
  {
    "ColorSpace" : "HSV",
    "Name" : "Second",
    "RGBPoints" : [0, 1, 0, 1,  1, 1, 0, 0]
  }
]"#;

#[test]
fn paraview_json_presets() {
    let all = TransferFunction::all_from_paraview_json(PARAVIEW_JSON, "p.json").unwrap();
    assert_eq!(all.len(), 2);
    let lab = &all[0];
    assert_eq!(
        (lab.name.as_str(), lab.color.space),
        ("My Lab", ColorSpace::Lab)
    );
    assert_eq!(lab.opacity.nodes.len(), 3);
    assert!((lab.opacity_at(-0.5) - 0.1).abs() < 1e-12);
    assert!((lab.opacity_at(0.5) - 0.6).abs() < 1e-12);
    // Lab midpoint of black and white: L = 50, a = b = 0 → Y = ((50 + 16)/116)³, then sRGB
    let y = ((50.0f64 + 16.0) / 116.0).powi(3);
    let g = 1.055 * y.powf(1.0 / 2.4) - 0.055;
    let c = lab.color_at(0.0);
    for v in c {
        assert!((v - g).abs() < 2e-3, "{c:?} vs {g}");
    }
    // the HSV preset wraps the short way: magenta → red passes h = 11/12
    let c = all[1].color_at(0.5);
    assert!((c[0] - 1.0).abs() < 1e-12 && c[1].abs() < 1e-12 && (c[2] - 0.5).abs() < 1e-12);
    // no Points: the linear ramp over the colour range
    assert!((all[1].opacity_at(0.25) - 0.25).abs() < 1e-12);
    let first = TransferFunction::from_paraview_json(PARAVIEW_JSON).unwrap();
    assert_eq!(first.name, "My Lab");
}

#[test]
fn paraview_json_errors() {
    let e =
        TransferFunction::all_from_paraview_json(r#"[{"Name":"x","RGBPoints":[0,1,2]}]"#, "a.json")
            .unwrap_err()
            .to_string();
    assert!(e.contains("a.json") && e.contains("RGBPoints"), "{e}");
    let e = TransferFunction::all_from_paraview_json(
        r#"[{"Name":"x","IndexedColors":[0,1,2]}]"#,
        "a.json",
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("indexed"), "{e}");
    let e = TransferFunction::all_from_paraview_json(
        "[{\"Name\": \"x\",\n \"RGBPoints\": [0, \"a\"]}]",
        "a.json",
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("RGBPoints[1]"), "{e}");
    let e = TransferFunction::all_from_paraview_json("[{\n", "b.json")
        .unwrap_err()
        .to_string();
    assert!(e.contains("b.json") && e.contains("line"), "{e}");
}

#[test]
fn load_picks_the_format_by_extension() {
    let dir = std::env::temp_dir().join(format!("tessera-tf-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let j = dir.join("m.json");
    std::fs::write(&j, PARAVIEW_JSON).unwrap();
    assert_eq!(TransferFunction::load(&j).unwrap().name, "My Lab");
    let t = dir.join("m.toml");
    std::fs::write(&t, "preset = \"inferno\"").unwrap();
    assert_eq!(
        TransferFunction::load(&t).unwrap().name,
        "Inferno (matplotlib)"
    );
    let e = TransferFunction::load(&dir.join("missing.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("missing.toml"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn cool_to_warm_is_the_default_and_rescales() {
    let mut tf = TransferFunction::default();
    assert_eq!(tf.name, "Cool to Warm");
    tf.rescale(2.0, 4.0);
    assert_eq!(tf.range(), (2.0, 4.0));
    assert_eq!(tf.color_at(3.0), [0.865, 0.865, 0.865]);
    assert_eq!(
        tf.color_at(-10.0),
        [0.23137254902, 0.298039215686, 0.752941176471]
    );
    let baked = tf.bake(3);
    assert_eq!(baked[1], [0.865, 0.865, 0.865, 0.5]);
    // a degenerate range is widened, not collapsed
    tf.rescale(5.0, 5.0);
    let (lo, hi) = tf.range();
    assert!(lo == 5.0 && hi > 5.0 && hi < 5.0 + 1e-9);
    // ParaView's default unit distance: diagonal / cbrt(cells)
    assert!((default_unit_distance(12.0, 64) - 3.0).abs() < 1e-12);
}
