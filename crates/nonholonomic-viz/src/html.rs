//! Self-contained HTML report pages: headings, key/value and column tables,
//! images embedded as base64 data URIs (no network), and the command that
//! reproduces the page.

use std::fmt::Write as _;
use std::path::Path;

use base64::Engine;

use crate::VizError;

/// `s` with the HTML special characters escaped.
pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// An HTML page under construction. [`Page::finish`] wraps the body in a
/// page with its style and an onload check that sets `data-images="ok"` on
/// the body when every image decoded (for tests in a headless browser).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Page {
    title: String,
    body: String,
}

impl Page {
    /// An empty page with the window title `title`.
    pub fn new(title: impl Into<String>) -> Self {
        Self {
            title: title.into(),
            body: String::new(),
        }
    }
    /// A heading of `level` (1 to 6, clamped).
    pub fn heading(&mut self, level: u8, text: &str) -> &mut Self {
        let l = level.clamp(1, 6);
        let _ = writeln!(self.body, "<h{l}>{}</h{l}>", escape(text));
        self
    }
    /// A paragraph of text.
    pub fn paragraph(&mut self, text: &str) -> &mut Self {
        let _ = writeln!(self.body, "<p>{}</p>", escape(text));
        self
    }
    /// A table of (key, value) rows.
    pub fn table<K: AsRef<str>, V: AsRef<str>>(&mut self, rows: &[(K, V)]) -> &mut Self {
        self.body.push_str("<table>");
        for (k, v) in rows {
            let _ = write!(
                self.body,
                "<tr><th>{}</th><td>{}</td></tr>",
                escape(k.as_ref()),
                escape(v.as_ref())
            );
        }
        self.body.push_str("</table>\n");
        self
    }
    /// A table with a header row of `columns` (over the row labels' empty
    /// corner) and rows of a label and one cell per column.
    pub fn column_table(
        &mut self,
        columns: &[String],
        rows: &[(String, Vec<String>)],
    ) -> &mut Self {
        self.body.push_str("<table><tr><th></th>");
        for c in columns {
            let _ = write!(self.body, "<th>{}</th>", escape(c));
        }
        self.body.push_str("</tr>");
        for (label, cells) in rows {
            let _ = write!(self.body, "<tr><th>{}</th>", escape(label));
            for c in cells {
                let _ = write!(self.body, "<td>{}</td>", escape(c));
            }
            self.body.push_str("</tr>");
        }
        self.body.push_str("</table>\n");
        self
    }
    /// An image of MIME type `mime` (e.g. "image/png") from its bytes.
    pub fn image(&mut self, id: &str, alt: &str, mime: &str, bytes: &[u8]) -> &mut Self {
        let data = base64::engine::general_purpose::STANDARD.encode(bytes);
        let _ = writeln!(
            self.body,
            "<img id=\"{}\" alt=\"{}\" src=\"data:{};base64,{data}\">",
            escape(id),
            escape(alt),
            escape(mime)
        );
        self
    }
    /// An image from the file `path` (.png, .gif or .svg).
    pub fn image_file(&mut self, id: &str, alt: &str, path: &Path) -> Result<&mut Self, VizError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        let mime = match ext.as_deref() {
            Some("png") => "image/png",
            Some("gif") => "image/gif",
            Some("svg") => "image/svg+xml",
            _ => {
                return Err(VizError::Extension {
                    path: path.to_path_buf(),
                    allowed: ".png or .gif or .svg".into(),
                });
            }
        };
        let bytes = std::fs::read(path).map_err(|source| VizError::Io {
            action: "read",
            path: path.to_path_buf(),
            source,
        })?;
        Ok(self.image(id, alt, mime, &bytes))
    }
    /// The command that reproduces the page, as code.
    pub fn command(&mut self, command: &str) -> &mut Self {
        let _ = writeln!(self.body, "<p><code>{}</code></p>", escape(command));
        self
    }
    /// The whole page.
    pub fn finish(&self) -> String {
        format!(
            r#"<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{title}</title>
<style>body{{font-family:sans-serif;max-width:1050px;margin:2em auto;color:#222}}
table{{border-collapse:collapse;margin:1em 0}}td,th{{border:1px solid #bbb;padding:4px 10px;text-align:left}}
code{{background:#f3f3f3;padding:2px 5px}}img{{max-width:100%;border:1px solid #ddd}}</style></head>
<body data-images="pending">
{body}
<script>
window.addEventListener("load", function () {{
  var imgs = Array.prototype.slice.call(document.images);
  var ok = imgs.length > 0 && imgs.every(function (i) {{ return i.complete && i.naturalWidth > 0; }});
  document.body.setAttribute("data-images", ok ? "ok" : "broken");
}});
</script>
</body></html>
"#,
            title = escape(&self.title),
            body = self.body,
        )
    }
    /// Write the page to `path`.
    pub fn write(&self, path: &Path) -> Result<(), VizError> {
        std::fs::write(path, self.finish()).map_err(|source| VizError::Io {
            action: "write",
            path: path.to_path_buf(),
            source,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_page_embeds_its_images_and_escapes_text() {
        let dir = std::env::temp_dir().join(format!("nh-viz-html-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let png = dir.join("one.png");
        // A 1×1 PNG.
        let bytes: &[u8] = &[
            0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a, 0, 0, 0, 0x0d, 0x49, 0x48, 0x44, 0x52,
            0, 0, 0, 1, 0, 0, 0, 1, 8, 6, 0, 0, 0, 0x1f, 0x15, 0xc4, 0x89, 0, 0, 0, 0x0a, 0x49,
            0x44, 0x41, 0x54, 0x78, 0x9c, 0x63, 0, 1, 0, 0, 5, 0, 1, 0x0d, 0x0a, 0x2d, 0xb4, 0, 0,
            0, 0, 0x49, 0x45, 0x4e, 0x44, 0xae, 0x42, 0x60, 0x82,
        ];
        std::fs::write(&png, bytes).expect("png");
        let mut page = Page::new("a <report>");
        page.heading(1, "Plan & result")
            .table(&[("status", "Converged"), ("error", "1e-12")])
            .column_table(
                &["a".to_string(), "b".to_string()],
                &[("row".to_string(), vec!["1".to_string(), "2".to_string()])],
            );
        page.image_file("plot", "the plot", &png).expect("image");
        page.command("nonholonomic report --task T07");
        let html = page.finish();
        let encoded = base64::engine::general_purpose::STANDARD.encode(bytes);
        assert!(html.contains(&format!("src=\"data:image/png;base64,{encoded}\"")));
        assert!(html.contains("<title>a &lt;report&gt;</title>"));
        assert!(html.contains("<h1>Plan &amp; result</h1>"));
        assert!(html.contains("<code>nonholonomic report --task T07</code>"));
        assert!(html.contains("data-images=\"pending\""));
        assert!(!html.contains("http://") && !html.contains("https://"));
        assert!(page.image_file("x", "x", &dir.join("missing.png")).is_err());
        assert!(page.image_file("x", "x", &dir.join("a.bmp")).is_err());
    }
}
