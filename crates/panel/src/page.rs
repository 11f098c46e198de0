//! The page: plain HTML, CSS and JavaScript compiled into the binary (no build step), served as
//! one document with the style, the script and the WebSocket's port inlined.

const HTML: &str = include_str!("../page/index.html");
const CSS: &str = include_str!("../page/style.css");
const JS: &str = include_str!("../page/app.js");

/// The page as served: `ws_port` is where its WebSocket connects.
pub fn document(ws_port: u16) -> String {
    HTML.replace("/*STYLE*/", CSS)
        .replace(
            "/*CONFIG*/",
            &format!("window.TESSERA_WS_PORT = {ws_port};"),
        )
        .replace("/*SCRIPT*/", JS)
}

#[cfg(test)]
mod tests {
    #[test]
    fn document_inlines_everything() {
        let d = super::document(4321);
        assert!(d.contains("window.TESSERA_WS_PORT = 4321;"));
        assert!(!d.contains("/*STYLE*/") && !d.contains("/*SCRIPT*/"));
        assert!(d.contains("id=\"opacity\""));
    }
}
