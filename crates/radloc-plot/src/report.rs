//! A self-contained HTML report: title, summary table, figures inlined as
//! base64 data URIs, and a parameters block. No scripts, no network.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::PlotError;
use base64::Engine as _;
use base64::engine::general_purpose::STANDARD as BASE64;

/// The bytes of a figure, inlined into the page.
#[derive(Debug, Clone, PartialEq)]
pub enum FigureImage {
    Png(Vec<u8>),
    Gif(Vec<u8>),
    Svg(String),
}

impl FigureImage {
    fn data_uri(&self) -> String {
        match self {
            Self::Png(b) => format!("data:image/png;base64,{}", BASE64.encode(b)),
            Self::Gif(b) => format!("data:image/gif;base64,{}", BASE64.encode(b)),
            Self::Svg(s) => format!("data:image/svg+xml;base64,{}", BASE64.encode(s)),
        }
    }
}

/// A figure with its caption.
#[derive(Debug, Clone, PartialEq)]
pub struct ReportFigure {
    pub caption: String,
    pub image: FigureImage,
}

impl ReportFigure {
    /// Reads a `.png`, `.gif` or `.svg` file.
    pub fn from_file(caption: impl Into<String>, path: &Path) -> Result<Self, PlotError> {
        let read_err = |source| PlotError::Read {
            path: path.to_path_buf(),
            error: source,
        };
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .unwrap_or_default();
        let image = match ext.as_str() {
            "png" => FigureImage::Png(std::fs::read(path).map_err(read_err)?),
            "gif" => FigureImage::Gif(std::fs::read(path).map_err(read_err)?),
            "svg" => FigureImage::Svg(std::fs::read_to_string(path).map_err(read_err)?),
            _ => {
                return Err(PlotError::Data(format!(
                    "report: {} is not a .png, .gif or .svg file",
                    path.display()
                )));
            }
        };
        Ok(Self {
            caption: caption.into(),
            image,
        })
    }
}

/// A report page. Build with [`Report::new`] and the `with_*` methods, or
/// fill the fields directly.
///
/// ```
/// use radloc_plot::Report;
///
/// let html = Report::new("Survey 7")
///     .with_summary(
///         vec!["source".into(), "error (m)".into()],
///         vec![vec!["S1".into(), "0.41".into()]],
///     )
///     .with_parameters("[survey]\ncell_size = 3.0")
///     .to_html();
/// assert!(html.contains("<td class=\"num\">0.41</td>"));
/// assert!(html.contains("cell_size = 3.0"));
/// ```
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Report {
    pub title: String,
    /// A paragraph under the title.
    pub intro: Option<String>,
    /// Column headings of the summary table (may be empty).
    pub summary_header: Vec<String>,
    pub summary_rows: Vec<Vec<String>>,
    pub figures: Vec<ReportFigure>,
    /// Shown preformatted (e.g. the scenario as TOML).
    pub parameters: Option<String>,
}

/// Escapes text for HTML content and attribute values.
pub fn html_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            _ => out.push(c),
        }
    }
    out
}

fn is_numeric(s: &str) -> bool {
    let t = s.trim().trim_end_matches('%');
    !t.is_empty() && t.parse::<f64>().is_ok()
}

const CSS: &str = "\
body{font-family:'DejaVu Sans',Verdana,Arial,sans-serif;color:#1d1d1d;max-width:1100px;\
margin:2em auto;padding:0 1.2em;line-height:1.45;background:#fff}\
h1{font-size:1.7em;border-bottom:3px solid #0072b2;padding-bottom:.25em;margin-bottom:.4em}\
h2{font-size:1.25em;margin-top:2em;color:#0b3d62}\
table{border-collapse:collapse;margin:.8em 0;font-size:.95em}\
th,td{border:1px solid #c8c8c8;padding:.35em .75em;text-align:left;vertical-align:top}\
th{background:#e8f1f8}\
tbody tr:nth-child(even) td{background:#f7f7f7}\
td.num{text-align:right;font-variant-numeric:tabular-nums}\
figure{margin:1.6em 0;text-align:center}\
figure img{max-width:100%;height:auto;border:1px solid #ddd}\
figcaption{font-size:.92em;color:#444;margin-top:.45em}\
pre{background:#f6f6f6;border:1px solid #ddd;padding:1em;overflow-x:auto;font-size:.86em;line-height:1.35}\
footer{margin-top:3em;font-size:.8em;color:#777}";

impl Report {
    pub fn new(title: impl Into<String>) -> Self {
        Self {
            title: title.into(),
            ..Self::default()
        }
    }

    pub fn with_intro(mut self, text: impl Into<String>) -> Self {
        self.intro = Some(text.into());
        self
    }

    pub fn with_summary(mut self, header: Vec<String>, rows: Vec<Vec<String>>) -> Self {
        self.summary_header = header;
        self.summary_rows = rows;
        self
    }

    pub fn with_figure(mut self, figure: ReportFigure) -> Self {
        self.figures.push(figure);
        self
    }

    /// Adds the figure in `path` (see [`ReportFigure::from_file`]).
    pub fn with_figure_file(
        self,
        caption: impl Into<String>,
        path: &Path,
    ) -> Result<Self, PlotError> {
        Ok(self.with_figure(ReportFigure::from_file(caption, path)?))
    }

    pub fn with_parameters(mut self, text: impl Into<String>) -> Self {
        self.parameters = Some(text.into());
        self
    }

    /// The page as one HTML string.
    pub fn to_html(&self) -> String {
        let mut h = String::new();
        let t = html_escape(&self.title);
        let _ = write!(
            h,
            "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
             <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
             <title>{t}</title>\n<style>{CSS}</style>\n</head>\n<body>\n<h1>{t}</h1>\n"
        );
        if let Some(i) = &self.intro {
            let _ = writeln!(h, "<p>{}</p>", html_escape(i));
        }
        if !self.summary_header.is_empty() || !self.summary_rows.is_empty() {
            h.push_str("<h2>Summary</h2>\n<table>\n");
            if !self.summary_header.is_empty() {
                h.push_str("<thead><tr>");
                for c in &self.summary_header {
                    let _ = write!(h, "<th>{}</th>", html_escape(c));
                }
                h.push_str("</tr></thead>\n");
            }
            h.push_str("<tbody>\n");
            for row in &self.summary_rows {
                h.push_str("<tr>");
                for c in row {
                    if is_numeric(c) {
                        let _ = write!(h, "<td class=\"num\">{}</td>", html_escape(c));
                    } else {
                        let _ = write!(h, "<td>{}</td>", html_escape(c));
                    }
                }
                h.push_str("</tr>\n");
            }
            h.push_str("</tbody>\n</table>\n");
        }
        if !self.figures.is_empty() {
            h.push_str("<h2>Figures</h2>\n");
            for (k, f) in self.figures.iter().enumerate() {
                let cap = html_escape(&f.caption);
                let _ = write!(
                    h,
                    "<figure>\n<img src=\"{}\" alt=\"{cap}\">\n\
                     <figcaption><b>Figure {}.</b> {cap}</figcaption>\n</figure>\n",
                    f.image.data_uri(),
                    k + 1
                );
            }
        }
        if let Some(p) = &self.parameters {
            let _ = write!(h, "<h2>Parameters</h2>\n<pre>{}</pre>\n", html_escape(p));
        }
        h.push_str("<footer>Written by radloc-plot.</footer>\n</body>\n</html>\n");
        h
    }

    /// Writes the page to `path`.
    pub fn write(&self, path: &Path) -> Result<PathBuf, PlotError> {
        crate::render::write_file(path, self.to_html().as_bytes())?;
        Ok(path.to_path_buf())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_everything_it_is_given() {
        let r = Report::new("a < b & c")
            .with_intro("\"quoted\"")
            .with_summary(vec!["<th>".into()], vec![vec!["x&y".into(), "12.5".into()]])
            .with_parameters("[a]\nb = \"<c>\"");
        let h = r.to_html();
        assert!(h.contains("<h1>a &lt; b &amp; c</h1>"));
        assert!(h.contains("<p>&quot;quoted&quot;</p>"));
        assert!(h.contains("<th>&lt;th&gt;</th>"));
        assert!(h.contains("<td>x&amp;y</td><td class=\"num\">12.5</td>"));
        assert!(h.contains("b = &quot;&lt;c&gt;&quot;"));
        assert!(!h.contains("http"), "no network references");
    }

    #[test]
    fn figures_are_inlined() {
        let r = Report::new("t").with_figure(ReportFigure {
            caption: "cap".into(),
            image: FigureImage::Png(vec![1, 2, 3]),
        });
        assert!(r.to_html().contains("src=\"data:image/png;base64,AQID\""));
    }

    #[test]
    fn data_uris_are_standard_padded_base64() {
        // RFC 4648 test vectors, and bytes that use the last two symbols.
        for (plain, enc) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(
                FigureImage::Svg(plain.into()).data_uri(),
                format!("data:image/svg+xml;base64,{enc}")
            );
        }
        assert_eq!(
            FigureImage::Gif(vec![0xff, 0xfe, 0xfd, 0xfb]).data_uri(),
            "data:image/gif;base64,//79+w=="
        );
        let bytes: Vec<u8> = (0..=255u8).cycle().take(1000).collect();
        let uri = FigureImage::Png(bytes.clone()).data_uri();
        let b64 = uri.strip_prefix("data:image/png;base64,").unwrap();
        assert_eq!(BASE64.decode(b64).unwrap(), bytes);
    }
}
