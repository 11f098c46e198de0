//! Scripted input: a text file of timed events that drive the controller as a user would.
//!
//! One event per line, `#` starts a comment, blank lines are ignored; times are seconds since
//! the first frame and must not decrease:
//!
//! ```text
//! at 0.4 press left          # a button goes down: left|right|middle
//! at 0.5 drag left 10 0      # drag with left|right|middle by dx dy pixels (y down)
//! at 0.5 release left        # the button goes up: the interaction ends here
//! at 0.6 scroll 1            # wheel notches, positive = away from the user (dolly in)
//! at 1.0 key r               # a key: one character, or esc|enter|space
//! at 1.5 resize 640 480
//! at 2.0 key q               # or: at 2.0 close
//! ```
//!
//! `press` and `release` bracket a drag as a mouse does: reduced detail from the press, full
//! quality from the first frame after the release. A `drag` without a `press` before it (the
//! format before `press`/`release` existed) still orbits or pans; like a scroll, it counts as
//! interacting for [`crate::controller::INTERACTION_HOLD_S`] after it.

use crate::input::{InputEvent, Key, MouseButton};
use std::path::{Path, PathBuf};

/// A script file that could not be read or parsed.
#[derive(Debug, thiserror::Error)]
pub enum ScriptError {
    #[error("cannot read script {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}:{line}: {msg}")]
    Parse {
        path: PathBuf,
        line: usize,
        msg: String,
    },
}

/// Parsed events with their times, in order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Script {
    pub events: Vec<(f64, InputEvent)>,
}

impl Script {
    /// Reads and parses `path`.
    pub fn load(path: &Path) -> Result<Script, ScriptError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScriptError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Script::parse(&text, path)
    }

    /// Parses script text; `path` only names the source in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Script, ScriptError> {
        let mut events = Vec::new();
        let mut last = 0.0f64;
        for (i, raw) in text.lines().enumerate() {
            let line = raw.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            let err = |msg: String| ScriptError::Parse {
                path: path.to_path_buf(),
                line: i + 1,
                msg,
            };
            let (t, ev) = parse_line(line).map_err(err)?;
            if t < last {
                return Err(err(format!(
                    "time {t} is before the previous event's {last}"
                )));
            }
            last = t;
            events.push((t, ev));
        }
        Ok(Script { events })
    }
}

fn num(tok: Option<&str>, what: &str) -> Result<f64, String> {
    let tok = tok.ok_or_else(|| format!("missing {what}"))?;
    let v: f64 = tok
        .parse()
        .map_err(|_| format!("{what} `{tok}` is not a number"))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("{what} `{tok}` is not finite"))
    }
}

fn size(tok: Option<&str>, what: &str) -> Result<u32, String> {
    let tok = tok.ok_or_else(|| format!("missing {what}"))?;
    match tok.parse::<u32>() {
        Ok(v) if v > 0 => Ok(v),
        _ => Err(format!("{what} `{tok}` is not a positive integer")),
    }
}

fn button(tok: Option<&str>, what: &str) -> Result<MouseButton, String> {
    match tok {
        Some("left") => Ok(MouseButton::Left),
        Some("right") => Ok(MouseButton::Right),
        Some("middle") => Ok(MouseButton::Middle),
        other => Err(format!(
            "{what} button {other:?}: expected left|right|middle"
        )),
    }
}

fn parse_line(line: &str) -> Result<(f64, InputEvent), String> {
    let mut toks = line.split_whitespace();
    if toks.next() != Some("at") {
        return Err("expected `at SECONDS EVENT`".into());
    }
    let t = num(toks.next(), "time")?;
    if t < 0.0 {
        return Err(format!("time {t} is negative"));
    }
    let ev = match toks.next() {
        Some(what @ ("press" | "release")) => InputEvent::Button {
            button: button(toks.next(), what)?,
            pressed: what == "press",
        },
        Some("drag") => {
            let button = button(toks.next(), "drag")?;
            let dx = num(toks.next(), "dx")?;
            let dy = num(toks.next(), "dy")?;
            InputEvent::MouseDrag { button, dx, dy }
        }
        Some("scroll") => InputEvent::Scroll {
            dy: num(toks.next(), "notches")?,
        },
        Some("key") => InputEvent::Key(match toks.next() {
            Some("esc" | "escape") => Key::Escape,
            Some("enter") => Key::Enter,
            Some("space") => Key::Space,
            Some(k) if k.chars().count() == 1 => {
                Key::Char(k.chars().next().unwrap_or(' ').to_ascii_lowercase())
            }
            other => {
                return Err(format!(
                    "key {other:?}: expected one character or esc|enter|space"
                ))
            }
        }),
        Some("resize") => InputEvent::Resize {
            w: size(toks.next(), "width")?,
            h: size(toks.next(), "height")?,
        },
        Some("close") => InputEvent::Close,
        other => {
            return Err(format!(
                "event {other:?}: expected press|release|drag|scroll|key|resize|close"
            ))
        }
    };
    if let Some(extra) = toks.next() {
        return Err(format!("unexpected `{extra}` after the event"));
    }
    Ok((t, ev))
}

/// Yields a script's events as their times pass.
#[derive(Clone, Debug)]
pub struct ScriptPlayer {
    script: Script,
    next: usize,
}

impl ScriptPlayer {
    pub fn new(script: Script) -> ScriptPlayer {
        ScriptPlayer { script, next: 0 }
    }

    /// Every not-yet-yielded event whose time is ≤ `elapsed` seconds, in order.
    pub fn due(&mut self, elapsed: f64) -> Vec<InputEvent> {
        let rest = &self.script.events[self.next..];
        let n = rest.iter().take_while(|(t, _)| *t <= elapsed).count();
        self.next += n;
        rest[..n].iter().map(|(_, e)| *e).collect()
    }

    /// True once every event has been yielded.
    pub fn finished(&self) -> bool {
        self.next >= self.script.events.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(t: &str) -> Result<Script, ScriptError> {
        Script::parse(t, Path::new("s.txt"))
    }

    #[test]
    fn parses_every_event_kind() {
        let s = parse(
            "# demo\n\nat 0.5 drag left 10 -2.5\nat 0.5 drag right 1 2 # pan\nat 0.6 scroll -1\n\
             at 1 key R\nat 1 key esc\nat 1.5 resize 640 480\nat 2 close\n\
             at 2 press middle\nat 2.5 release middle\n",
        )
        .unwrap();
        assert_eq!(
            s.events,
            vec![
                (
                    0.5,
                    InputEvent::MouseDrag {
                        button: MouseButton::Left,
                        dx: 10.0,
                        dy: -2.5
                    }
                ),
                (
                    0.5,
                    InputEvent::MouseDrag {
                        button: MouseButton::Right,
                        dx: 1.0,
                        dy: 2.0
                    }
                ),
                (0.6, InputEvent::Scroll { dy: -1.0 }),
                (1.0, InputEvent::Key(Key::Char('r'))),
                (1.0, InputEvent::Key(Key::Escape)),
                (1.5, InputEvent::Resize { w: 640, h: 480 }),
                (2.0, InputEvent::Close),
                (
                    2.0,
                    InputEvent::Button {
                        button: MouseButton::Middle,
                        pressed: true
                    }
                ),
                (
                    2.5,
                    InputEvent::Button {
                        button: MouseButton::Middle,
                        pressed: false
                    }
                ),
            ]
        );
    }

    #[test]
    fn errors_name_the_line() {
        let cases = [
            (
                "at 1 key q\nat x key q\n",
                "s.txt:2: time `x` is not a number",
            ),
            ("\n\nat 1 drag up 1 1", "s.txt:3: drag button Some(\"up\")"),
            ("at 2 key q\nat 1 key r", "s.txt:2: time 1 is before"),
            ("at 1 key qq", "s.txt:1: key Some(\"qq\")"),
            ("at 1 scroll", "s.txt:1: missing notches"),
            ("at 1 close now", "s.txt:1: unexpected `now`"),
            ("key q", "s.txt:1: expected `at"),
            ("at -1 close", "s.txt:1: time -1 is negative"),
            ("at 1 resize 0 5", "s.txt:1: width `0`"),
            ("at 1 press", "s.txt:1: press button None"),
            ("at 1 release up", "s.txt:1: release button Some(\"up\")"),
            ("at 1 release left now", "s.txt:1: unexpected `now`"),
            (
                "at 1 hover",
                "s.txt:1: event Some(\"hover\"): expected press|release",
            ),
        ];
        for (text, want) in cases {
            let e = parse(text).unwrap_err().to_string();
            assert!(e.starts_with(want), "{text:?}: got {e}");
        }
    }

    #[test]
    fn player_yields_by_elapsed_time() {
        let s = parse("at 0.1 key a\nat 0.1 key b\nat 0.3 key c\n").unwrap();
        let mut p = ScriptPlayer::new(s);
        assert!(p.due(0.05).is_empty());
        assert_eq!(
            p.due(0.2),
            vec![
                InputEvent::Key(Key::Char('a')),
                InputEvent::Key(Key::Char('b'))
            ]
        );
        assert!(p.due(0.25).is_empty());
        assert!(!p.finished());
        assert_eq!(p.due(5.0), vec![InputEvent::Key(Key::Char('c'))]);
        assert!(p.finished());
        assert!(p.due(6.0).is_empty());
    }
}
