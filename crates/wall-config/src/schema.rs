//! The TOML schema of a wall file, as serde types with spans for error lines.

use serde::Deserialize;
use toml::Spanned;

/// A wall file as written, before validation.
#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct WallFile {
    #[serde(default)]
    pub wall: WallDefaults,
    pub grid: Option<Spanned<Grid>>,
    #[serde(default)]
    pub tile: Vec<Spanned<Tile>>,
    #[serde(default)]
    pub host: Vec<Spanned<Host>>,
}

/// `[wall]`: defaults for the whole wall.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallDefaults {
    #[serde(default = "default_tile_size")]
    pub tile_size: Spanned<[i64; 2]>,
    #[serde(default = "unspanned")]
    pub mullion: Spanned<[i64; 2]>,
    #[serde(default = "unspanned")]
    pub background: Spanned<[f64; 3]>,
}

impl Default for WallDefaults {
    fn default() -> Self {
        WallDefaults {
            tile_size: default_tile_size(),
            mullion: Spanned::new(0..0, [0, 0]),
            background: Spanned::new(0..0, [0.0; 3]),
        }
    }
}

/// A default value with no place in the file.
fn unspanned<T: Default>() -> Spanned<T> {
    Spanned::new(0..0, T::default())
}

fn default_tile_size() -> Spanned<[i64; 2]> {
    Spanned::new(0..0, [800, 800])
}

/// `[grid]`: columns × rows of equal panels.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Grid {
    pub columns: Spanned<i64>,
    pub rows: Spanned<i64>,
    pub hosts: Option<Spanned<Vec<String>>>,
    pub display_ranks: Option<Spanned<Vec<i64>>>,
    pub controller: Option<Spanned<i64>>,
}

/// `[[tile]]`: one explicit panel.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tile {
    pub id: Spanned<i64>,
    pub viewport: Spanned<[i64; 4]>,
    pub display_rank: Option<Spanned<i64>>,
    pub host: Option<String>,
    pub monitor: Option<Spanned<i64>>,
    #[serde(default)]
    pub fullscreen: bool,
    pub window: Option<Spanned<[i64; 4]>>,
    #[serde(default = "unspanned")]
    pub controller: Spanned<bool>,
}

/// `[[host]]`: a display host and its monitor count.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Host {
    pub name: String,
    pub monitors: Spanned<i64>,
}

impl WallFile {
    /// One tile of `w × h` on rank 0.
    pub fn single(w: u32, h: u32) -> WallFile {
        WallFile {
            wall: WallDefaults {
                tile_size: Spanned::new(0..0, [w as i64, h as i64]),
                ..Default::default()
            },
            grid: Some(Spanned::new(
                0..0,
                Grid {
                    columns: Spanned::new(0..0, 1),
                    rows: Spanned::new(0..0, 1),
                    hosts: None,
                    display_ranks: None,
                    controller: None,
                },
            )),
            ..Default::default()
        }
    }
}

/// Parse TOML into a [`WallFile`]; errors carry the byte offset where known.
pub fn parse(text: &str) -> Result<WallFile, (Option<usize>, String)> {
    toml::from_str::<WallFile>(text).map_err(|e| {
        let msg = geom::toml_message(&e);
        (e.span().map(|s| s.start), msg)
    })
}
