//! A private Xvfb server for tests and demos: started with `-displayfd`, so the server picks a
//! free display number; killed on drop. Also a root-window screenshot through ImageMagick.

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

/// A running Xvfb server.
#[derive(Debug)]
pub struct Xvfb {
    child: Child,
    /// The display name, e.g. `:99`, for the `DISPLAY` environment variable.
    pub display: String,
    pub width: u32,
    pub height: u32,
}

/// Errors starting Xvfb or taking a screenshot.
#[derive(Debug, thiserror::Error)]
pub enum XvfbError {
    #[error("cannot run {prog}: {source} (apt-get install xvfb imagemagick)")]
    Spawn {
        prog: &'static str,
        source: std::io::Error,
    },
    #[error("Xvfb did not report a display number: {0}")]
    NoDisplay(String),
    #[error("screenshot failed: {0}")]
    Screenshot(String),
}

impl Xvfb {
    /// Starts `Xvfb -displayfd 1 -screen 0 WxHx24 -br -nolisten tcp -noreset` and waits for its
    /// display number (Xvfb writes it once it accepts connections). `-noreset`: without it the
    /// server resets whenever its last client leaves (a screenshot, say), and a client that
    /// connects during the reset is refused.
    pub fn start(width: u32, height: u32) -> Result<Xvfb, XvfbError> {
        let mut child = Command::new("Xvfb")
            .args([
                "-displayfd",
                "1",
                "-screen",
                "0",
                &format!("{width}x{height}x24"),
                "-br",
                "-nolisten",
                "tcp",
                "-noreset",
            ])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .map_err(|source| XvfbError::Spawn {
                prog: "Xvfb",
                source,
            })?;
        let mut line = String::new();
        let read = child
            .stdout
            .take()
            .map(|out| BufReader::new(out).read_line(&mut line));
        let n = line.trim();
        match read {
            Some(Ok(_)) if !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()) => Ok(Xvfb {
                display: format!(":{n}"),
                child,
                width,
                height,
            }),
            other => {
                let _ = child.kill();
                let _ = child.wait();
                Err(XvfbError::NoDisplay(format!("{other:?} {line:?}")))
            }
        }
    }

    /// The whole screen as RGB8 rows, top first (`import -window root`).
    pub fn screenshot(&self) -> Result<Vec<u8>, XvfbError> {
        let out = Command::new("import")
            .args([
                "-display",
                &self.display,
                "-window",
                "root",
                "-depth",
                "8",
                "rgb:-",
            ])
            .stdin(Stdio::null())
            .output()
            .map_err(|source| XvfbError::Spawn {
                prog: "import",
                source,
            })?;
        let need = (self.width * self.height * 3) as usize;
        if !out.status.success() || out.stdout.len() != need {
            return Err(XvfbError::Screenshot(format!(
                "{} bytes (want {need}), {}: {}",
                out.stdout.len(),
                out.status,
                String::from_utf8_lossy(&out.stderr)
            )));
        }
        Ok(out.stdout)
    }

    /// Pauses briefly so that a presented frame reaches the screen.
    pub fn settle() {
        std::thread::sleep(Duration::from_millis(150));
    }
}

impl Drop for Xvfb {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
