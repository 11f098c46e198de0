//! Wall files: the examples resolve, every validation error names its key and line, and any
//! valid grid tiles the wall viewport exactly with its mullion gaps.

use geom::Rect;
use proptest::prelude::*;
use std::path::Path;
use wall_config::{parse, WallError};

fn err(text: &str) -> WallError {
    parse(text, Path::new("w.toml")).expect_err("must fail")
}

fn examples() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../walls")
}

#[test]
fn examples_resolve() {
    let p = wall_config::load(&examples().join("powerwall-4x3.toml")).unwrap();
    assert_eq!(p.tiles.len(), 12);
    assert_eq!(
        p.viewport,
        Rect::new(0, 0, 4 * 1920 + 3 * 64, 3 * 1080 + 2 * 54)
    );
    assert_eq!(
        p.tiles[5].viewport,
        Rect::new(1920 + 64, 1080 + 54, 1920, 1080)
    );
    assert_eq!(p.tiles[5].host.as_deref(), Some("wall06"));
    assert_eq!(p.tiles_per_host().len(), 12);
    assert_eq!(p.controller().id, 0);

    let d = wall_config::load(&examples().join("desktop-2x2.toml")).unwrap();
    assert_eq!(d.viewport, Rect::new(0, 0, 1296, 736));
    assert_eq!(d.tiles[3].viewport, Rect::new(656, 376, 640, 360));
    assert_eq!(d.tile_of_rank(2).map(|t| t.id), Some(2));

    let s = wall_config::load(&examples().join("single.toml")).unwrap();
    assert_eq!(s.viewport, Rect::new(0, 0, 800, 800));

    let i = wall_config::load(&examples().join("irregular.toml")).unwrap();
    assert_eq!(i.tiles.len(), 4);
    assert_eq!(i.viewport, Rect::new(0, 0, 6080, 2920));
    assert_eq!(i.controller().id, 1);
    assert!(!i.tiles[3].fullscreen);
    assert_eq!(i.tiles_per_host()["right"], vec![2, 3]);
    assert_eq!(i.ranks_needed(), 4);
    assert!(i.check_world(4).is_ok());
    let e = i.check_world(3).unwrap_err();
    assert!(
        e.contains("tile 3 has display_rank 3") && e.contains("-np 4"),
        "{e}"
    );
}

#[test]
fn single_is_one_tile() {
    let w = wall_config::single(256, 128);
    assert_eq!(w.tiles.len(), 1);
    assert_eq!(w.viewport, Rect::new(0, 0, 256, 128));
    assert_eq!(w.tiles[0].display_rank, 0);
}

#[test]
fn unknown_key_names_key_and_line() {
    let e = err("[wall]\ntile_size = [10, 10]\ncolour = 3\n[grid]\ncolumns = 1\nrows = 1\n");
    assert_eq!(e.line, Some(3), "{e}");
    assert!(e.message.contains("colour"), "{e}");
    assert!(e.to_string().starts_with("w.toml:3: "), "{e}");
}

#[test]
fn overlapping_tiles() {
    let e = err("[[tile]]\nid = 0\nviewport = [0, 0, 100, 100]\n\n[[tile]]\nid = 1\nviewport = [50, 50, 100, 100]\n");
    assert!(e.message.contains("tiles 0 and 1 overlap"), "{e}");
    assert_eq!(e.line, Some(5), "{e}");
}

#[test]
fn sizes_must_be_positive() {
    let e = err("[wall]\ntile_size = [0, 10]\n[grid]\ncolumns = 1\nrows = 1\n");
    assert_eq!(e.line, Some(2));
    assert!(e.message.contains("tile_size"));
    let e = err("[[tile]]\nid = 0\nviewport = [0, 0, -5, 100]\n");
    assert_eq!(e.line, Some(3));
    assert!(e.message.contains("positive"));
    let e = err("[grid]\ncolumns = 0\nrows = 2\n");
    assert_eq!(e.line, Some(2));
    let e = err("[wall]\nmullion = [-1, 0]\n[grid]\ncolumns = 2\nrows = 2\n");
    assert_eq!(e.line, Some(2));
}

#[test]
fn a_rank_displays_one_tile() {
    let e = err("[[tile]]\nid = 0\nviewport = [0, 0, 10, 10]\ndisplay_rank = 1\n[[tile]]\nid = 1\nviewport = [10, 0, 10, 10]\ndisplay_rank = 1\n");
    assert!(
        e.message.contains("display rank 1 would display two tiles"),
        "{e}"
    );
    assert_eq!(e.line, Some(5));
    let e = err("[grid]\ncolumns = 2\nrows = 1\ndisplay_ranks = [3, 3]\n");
    assert!(e.message.contains("two tiles"), "{e}");
}

#[test]
fn host_monitor_counts() {
    let e = err("[[tile]]\nid = 0\nviewport = [0, 0, 10, 10]\nhost = \"a\"\n[[tile]]\nid = 1\nviewport = [10, 0, 10, 10]\nhost = \"a\"\n[[host]]\nname = \"a\"\nmonitors = 1\n");
    assert!(
        e.message.contains("host a has 2 tiles but only 1 monitors"),
        "{e}"
    );
    assert_eq!(e.line, Some(11));
    let e = err("[[tile]]\nid = 0\nviewport = [0, 0, 10, 10]\nhost = \"a\"\nmonitor = 2\n[[host]]\nname = \"a\"\nmonitors = 2\n");
    assert!(e.message.contains("monitor 2"), "{e}");
}

#[test]
fn grid_and_tiles_exclusive_and_required() {
    let e = err("[grid]\ncolumns = 1\nrows = 1\n[[tile]]\nid = 0\nviewport = [0, 0, 1, 1]\n");
    assert!(e.message.contains("not both"), "{e}");
    let e = err("[wall]\ntile_size = [4, 4]\n");
    assert!(e.message.contains("no tiles"), "{e}");
    let e = err("[grid]\ncolumns = 2\nrows = 2\nhosts = [\"a\", \"b\", \"c\"]\n");
    assert!(e.message.contains("grid.hosts has 3 names"), "{e}");
    assert_eq!(e.line, Some(4));
    let e = err("[grid]\ncolumns = 2\nrows = 1\ncontroller = 5\n");
    assert!(e.message.contains("controller 5"), "{e}");
    let e = err("[[tile]]\nid = 0\nviewport = [0, 0, 1, 1]\ncontroller = true\n[[tile]]\nid = 1\nviewport = [1, 0, 1, 1]\ncontroller = true\n");
    assert!(e.message.contains("more than one tile"), "{e}");
    let e = err(
        "[[tile]]\nid = 0\nviewport = [0, 0, 1, 1]\n[[tile]]\nid = 0\nviewport = [1, 0, 1, 1]\n",
    );
    assert!(e.message.contains("tile id 0 is given twice"), "{e}");
    assert_eq!(e.line, Some(5));
}

#[test]
fn bad_toml_syntax_has_a_line() {
    let e = err("[wall]\ntile_size = [1, \n");
    assert!(e.line.is_some(), "{e}");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, rng_algorithm: proptest::test_runner::RngAlgorithm::ChaCha, ..ProptestConfig::default() })]
    #[test]
    fn grids_tile_the_viewport(cols in 1i64..7, rows in 1i64..7, tw in 1i64..300, th in 1i64..300, mx in 0i64..40, my in 0i64..40) {
        let text = format!("[wall]\ntile_size = [{tw}, {th}]\nmullion = [{mx}, {my}]\n[grid]\ncolumns = {cols}\nrows = {rows}\n");
        let w = parse(&text, Path::new("p.toml")).unwrap();
        prop_assert_eq!(w.tiles.len() as i64, cols * rows);
        prop_assert_eq!(w.viewport, Rect::new(0, 0, cols * tw + (cols - 1) * mx, rows * th + (rows - 1) * my));
        let tiled: i64 = w.tiles.iter().map(|t| t.viewport.area()).sum();
        // Mullion strips: vertical ones full height, horizontal ones full width, counted once.
        let gaps = (cols - 1) * mx * w.viewport.h + (rows - 1) * my * w.viewport.w - (cols - 1) * (rows - 1) * mx * my;
        prop_assert_eq!(tiled + gaps, w.viewport.area());
        for (i, a) in w.tiles.iter().enumerate() {
            prop_assert!(w.viewport.contains_rect(&a.viewport));
            prop_assert_eq!(a.id, i);
            for b in &w.tiles[i + 1..] {
                prop_assert!(a.viewport.intersect(&b.viewport).is_none());
            }
        }
    }
}
