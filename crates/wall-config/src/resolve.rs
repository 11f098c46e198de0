//! Validation and resolution of a [`WallFile`] into plain tile data.

use crate::schema::{Tile, WallFile};
use geom::Rect;
use std::collections::{BTreeMap, HashMap};
use toml::Spanned;

/// A validation error: byte offset of the offending key (if known) and the message.
type Fail = (Option<usize>, String);

/// One tile of a resolved wall.
#[derive(Debug, Clone, PartialEq)]
pub struct ResolvedTile {
    pub id: usize,
    /// Where the tile sits in the wall viewport (pixels, origin top left, y down).
    pub viewport: Rect,
    pub display_rank: usize,
    pub host: Option<String>,
    pub monitor: Option<usize>,
    pub fullscreen: bool,
    /// Window position and size on its monitor when not fullscreen.
    pub window: Option<Rect>,
    pub controller: bool,
}

/// A resolved wall: the global viewport and its tiles, ordered by id.
#[derive(Debug, Clone, PartialEq)]
pub struct Wall {
    /// The whole wall in pixels, mullions included; always at the origin.
    pub viewport: Rect,
    pub tiles: Vec<ResolvedTile>,
    pub background: [f64; 3],
    /// The grid's mullions [horizontal, vertical] (zero for explicit walls).
    pub mullion: [i64; 2],
}

impl Wall {
    /// The tile this rank displays, if any.
    pub fn tile_of_rank(&self, rank: usize) -> Option<&ResolvedTile> {
        self.tiles.iter().find(|t| t.display_rank == rank)
    }
    /// The tile that takes user input.
    pub fn controller(&self) -> &ResolvedTile {
        self.tiles
            .iter()
            .find(|t| t.controller)
            .unwrap_or(&self.tiles[0])
    }
    /// Tile ids per host ("" for tiles without a host), in host-name order.
    pub fn tiles_per_host(&self) -> BTreeMap<String, Vec<usize>> {
        let mut m: BTreeMap<String, Vec<usize>> = BTreeMap::new();
        for t in &self.tiles {
            m.entry(t.host.clone().unwrap_or_default())
                .or_default()
                .push(t.id);
        }
        m
    }
    /// The highest display rank plus one: the fewest MPI ranks this wall needs.
    pub fn ranks_needed(&self) -> usize {
        self.tiles
            .iter()
            .map(|t| t.display_rank + 1)
            .max()
            .unwrap_or(1)
    }
    /// The run-time check: every display rank must exist in a world of `world` ranks.
    pub fn check_world(&self, world: usize) -> Result<(), String> {
        match self.tiles.iter().find(|t| t.display_rank >= world) {
            Some(t) => Err(format!(
                "tile {} has display_rank {} but the job has only {world} MPI rank{} (run with mpirun -np {} or more)",
                t.id,
                t.display_rank,
                if world == 1 { "" } else { "s" },
                self.ranks_needed()
            )),
            None => Ok(()),
        }
    }
}

fn at<T>(s: &Spanned<T>) -> Option<usize> {
    let r = s.span();
    (r.end > 0).then_some(r.start)
}

fn nonneg(v: &Spanned<i64>, key: &str) -> Result<usize, Fail> {
    usize::try_from(*v.get_ref()).map_err(|_| {
        (
            at(v),
            format!("{key} must be 0 or more, not {}", v.get_ref()),
        )
    })
}

/// Validate and resolve a parsed wall file.
pub fn resolve(f: &WallFile) -> Result<Wall, Fail> {
    let [tw, th] = *f.wall.tile_size.get_ref();
    if tw <= 0 || th <= 0 {
        return Err((
            at(&f.wall.tile_size),
            format!("wall.tile_size must be positive, not [{tw}, {th}]"),
        ));
    }
    let mullion = *f.wall.mullion.get_ref();
    if mullion[0] < 0 || mullion[1] < 0 {
        return Err((at(&f.wall.mullion), "wall.mullion must be 0 or more".into()));
    }
    let bg = *f.wall.background.get_ref();
    if bg.iter().any(|c| !(0.0..=1.0).contains(c)) {
        return Err((
            at(&f.wall.background),
            "wall.background components must lie in 0..1".into(),
        ));
    }
    let mut tiles = match (&f.grid, f.tile.is_empty()) {
        (Some(_), false) => {
            return Err((
                at(&f.tile[0]),
                "give either [grid] or [[tile]] entries, not both".into(),
            ))
        }
        (None, true) => {
            return Err((
                None,
                "the wall has no tiles: add a [grid] or [[tile]] entries".into(),
            ))
        }
        (Some(g), true) => grid_tiles(g, tw, th, mullion)?,
        (None, false) => explicit_tiles(&f.tile)?,
    };
    tiles.sort_by_key(|(t, _)| t.id);
    check_overlaps(&tiles)?;
    check_ranks(&tiles)?;
    check_hosts(f, &tiles)?;
    let controllers = tiles.iter().filter(|(t, _)| t.controller).count();
    if controllers > 1 {
        let second = tiles
            .iter()
            .filter(|(t, _)| t.controller)
            .nth(1)
            .and_then(|(_, o)| *o);
        return Err((second, "more than one tile has controller = true".into()));
    }
    let mut tiles: Vec<ResolvedTile> = tiles.into_iter().map(|(t, _)| t).collect();
    if controllers == 0 {
        tiles[0].controller = true;
    }
    let w = tiles.iter().map(|t| t.viewport.right()).max().unwrap_or(0);
    let h = tiles.iter().map(|t| t.viewport.bottom()).max().unwrap_or(0);
    let mullion = if f.grid.is_some() { mullion } else { [0, 0] };
    Ok(Wall {
        viewport: Rect::new(0, 0, w, h),
        tiles,
        background: bg,
        mullion,
    })
}

fn grid_tiles(
    g: &Spanned<crate::schema::Grid>,
    tw: i64,
    th: i64,
    m: [i64; 2],
) -> Result<Vec<(ResolvedTile, Option<usize>)>, Fail> {
    let gr = g.get_ref();
    let (cols, rows) = (*gr.columns.get_ref(), *gr.rows.get_ref());
    if cols <= 0 {
        return Err((
            at(&gr.columns),
            format!("grid.columns must be positive, not {cols}"),
        ));
    }
    if rows <= 0 {
        return Err((
            at(&gr.rows),
            format!("grid.rows must be positive, not {rows}"),
        ));
    }
    let n = cols.checked_mul(rows).filter(|&n| n <= 65_536).ok_or((
        at(&gr.columns),
        "grid has more than 65536 tiles".to_string(),
    ))? as usize;
    if let Some(h) = &gr.hosts {
        let len = h.get_ref().len();
        if len != n && len != rows as usize && len != 1 {
            return Err((at(h), format!("grid.hosts has {len} names: give one per tile ({n}), one per row ({rows}) or one")));
        }
    }
    if let Some(r) = &gr.display_ranks {
        if r.get_ref().len() != n {
            return Err((
                at(r),
                format!(
                    "grid.display_ranks has {} entries for {n} tiles",
                    r.get_ref().len()
                ),
            ));
        }
        if let Some(bad) = r.get_ref().iter().find(|&&v| v < 0) {
            return Err((at(r), format!("grid.display_ranks: {bad} is negative")));
        }
    }
    let controller = match &gr.controller {
        Some(c) => Some(nonneg(c, "grid.controller").and_then(|v| {
            if v < n {
                Ok(v)
            } else {
                Err((at(c), format!("grid.controller {v} is not a tile (0..{n})")))
            }
        })?),
        None => None,
    };
    let mut out = Vec::with_capacity(n);
    for id in 0..n {
        let (c, r) = ((id as i64) % cols, (id as i64) / cols);
        let host = gr.hosts.as_ref().map(|h| {
            let h = h.get_ref();
            match h.len() {
                1 => h[0].clone(),
                l if l == n => h[id].clone(),
                _ => h[r as usize].clone(),
            }
        });
        let display_rank = gr
            .display_ranks
            .as_ref()
            .map(|v| v.get_ref()[id] as usize)
            .unwrap_or(id);
        let viewport = Rect::new(c * (tw + m[0]), r * (th + m[1]), tw, th);
        let tile = ResolvedTile {
            id,
            viewport,
            display_rank,
            host,
            monitor: None,
            fullscreen: true,
            window: None,
            controller: controller == Some(id),
        };
        out.push((tile, at(g)));
    }
    Ok(out)
}

fn explicit_tiles(tiles: &[Spanned<Tile>]) -> Result<Vec<(ResolvedTile, Option<usize>)>, Fail> {
    let mut ids: HashMap<usize, Option<usize>> = HashMap::new();
    let mut out = Vec::with_capacity(tiles.len());
    for (i, st) in tiles.iter().enumerate() {
        let t = st.get_ref();
        let id = nonneg(&t.id, "tile.id")?;
        if ids.insert(id, at(&t.id)).is_some() {
            return Err((at(&t.id), format!("tile id {id} is given twice")));
        }
        let [x, y, w, h] = *t.viewport.get_ref();
        if w <= 0 || h <= 0 {
            return Err((
                at(&t.viewport),
                format!("tile {id}: viewport width and height must be positive, not {w}x{h}"),
            ));
        }
        if x < 0 || y < 0 {
            return Err((
                at(&t.viewport),
                format!("tile {id}: viewport origin must not be negative"),
            ));
        }
        let window = match &t.window {
            Some(wv) => {
                let [wx, wy, ww, wh] = *wv.get_ref();
                if ww <= 0 || wh <= 0 {
                    return Err((
                        at(wv),
                        format!("tile {id}: window width and height must be positive"),
                    ));
                }
                Some(Rect::new(wx, wy, ww, wh))
            }
            None => None,
        };
        let display_rank = match &t.display_rank {
            Some(r) => nonneg(r, "tile.display_rank")?,
            None => i,
        };
        let monitor = t
            .monitor
            .as_ref()
            .map(|m| nonneg(m, "tile.monitor"))
            .transpose()?;
        let tile = ResolvedTile {
            id,
            viewport: Rect::new(x, y, w, h),
            display_rank,
            host: t.host.clone(),
            monitor,
            fullscreen: t.fullscreen || t.window.is_none(),
            window,
            controller: *t.controller.get_ref(),
        };
        out.push((tile, at(st)));
    }
    Ok(out)
}

fn check_overlaps(tiles: &[(ResolvedTile, Option<usize>)]) -> Result<(), Fail> {
    for (i, (a, _)) in tiles.iter().enumerate() {
        for (b, ob) in &tiles[i + 1..] {
            if a.viewport.intersect(&b.viewport).is_some() {
                return Err((*ob, format!("tiles {} and {} overlap", a.id, b.id)));
            }
        }
    }
    Ok(())
}

fn check_ranks(tiles: &[(ResolvedTile, Option<usize>)]) -> Result<(), Fail> {
    let mut seen: HashMap<usize, usize> = HashMap::new();
    for (t, o) in tiles {
        if let Some(other) = seen.insert(t.display_rank, t.id) {
            return Err((
                *o,
                format!(
                    "display rank {} would display two tiles ({other} and {})",
                    t.display_rank, t.id
                ),
            ));
        }
    }
    Ok(())
}

fn check_hosts(f: &WallFile, tiles: &[(ResolvedTile, Option<usize>)]) -> Result<(), Fail> {
    for sh in &f.host {
        let h = sh.get_ref();
        let monitors = nonneg(&h.monitors, "host.monitors")?;
        let on_host: Vec<&ResolvedTile> = tiles
            .iter()
            .map(|(t, _)| t)
            .filter(|t| t.host.as_deref() == Some(&h.name))
            .collect();
        if on_host.len() > monitors {
            return Err((
                at(&h.monitors),
                format!(
                    "host {} has {} tiles but only {monitors} monitors",
                    h.name,
                    on_host.len()
                ),
            ));
        }
        if let Some(t) = on_host
            .iter()
            .find(|t| t.monitor.is_some_and(|m| m >= monitors))
        {
            return Err((
                at(&h.monitors),
                format!(
                    "tile {} uses monitor {} but host {} has {monitors}",
                    t.id,
                    t.monitor.unwrap_or(0),
                    h.name
                ),
            ));
        }
    }
    Ok(())
}
