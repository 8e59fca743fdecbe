//! The measurements file (interface.md): a header row, then one row per
//! sample, `t,x,y,cps` (s, m, m, cps), with optional extra columns
//! (`heading` is used when present; others are ignored). Rows must be in
//! time order. Every error names the file, the line and the problem.

use radloc_core::files::write_atomic;
use radloc_core::math::Real;
use radloc_core::measurement::Measurement;
use std::io::Write;
use std::path::Path;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum CsvError {
    #[error("{file}: cannot read: {error}")]
    Io { file: String, error: std::io::Error },
    #[error("{file}:{line}: {message}")]
    Row {
        file: String,
        line: u64,
        message: String,
    },
    #[error("{file}: {message}")]
    File { file: String, message: String },
}

/// Reads a measurements CSV.
pub fn read_measurements(path: &Path) -> Result<Vec<Measurement>, CsvError> {
    let mut out = Vec::new();
    each_measurement_row(path, |_, z| out.push(z))?;
    Ok(out)
}

/// Parses measurements CSV text; `file` names it in errors.
pub fn parse_measurements(text: &str, file: &str) -> Result<Vec<Measurement>, CsvError> {
    Ok(parse_measurement_rows(text, file)?
        .into_iter()
        .map(|(_, z)| z)
        .collect())
}

/// Reads a measurements CSV, each row with its line number (from 1, the
/// header's line included).
pub fn read_measurement_rows(path: &Path) -> Result<Vec<(u64, Measurement)>, CsvError> {
    let mut out = Vec::new();
    each_measurement_row(path, |line, z| out.push((line, z)))?;
    Ok(out)
}

/// Reads a measurements CSV as a stream (the file's text is not held),
/// passing each row and its line number to `each`, in order; the number
/// of rows. On an error the rows before it have been passed.
pub fn each_measurement_row(
    path: &Path,
    each: impl FnMut(u64, Measurement),
) -> Result<usize, CsvError> {
    let file = path.display().to_string();
    let f = std::fs::File::open(path).map_err(|source| CsvError::Io {
        file: file.clone(),
        error: source,
    })?;
    parse_rows(std::io::BufReader::new(f), &file, each)
}

/// [`parse_measurements`], each row with its line number.
pub fn parse_measurement_rows(text: &str, file: &str) -> Result<Vec<(u64, Measurement)>, CsvError> {
    let mut out = Vec::new();
    parse_rows(text.as_bytes(), file, |line, z| out.push((line, z)))?;
    Ok(out)
}

/// The rows of measurements CSV read from `reader`, each passed to `each`.
fn parse_rows(
    reader: impl std::io::Read,
    file: &str,
    mut each: impl FnMut(u64, Measurement),
) -> Result<usize, CsvError> {
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .flexible(false)
        .from_reader(reader);
    let headers = rdr
        .headers()
        .map_err(|e| CsvError::File {
            file: file.into(),
            message: format!("cannot read the header row: {e}"),
        })?
        .clone();
    let col = |name: &str| headers.iter().position(|h| h.eq_ignore_ascii_case(name));
    let mut idx = [0usize; 4];
    for (k, name) in ["t", "x", "y", "cps"].iter().enumerate() {
        idx[k] = col(name).ok_or_else(|| CsvError::File {
            file: file.into(),
            message: format!(
                "missing column `{name}` (the header must name t, x, y, cps; found: {})",
                headers.iter().collect::<Vec<_>>().join(", ")
            ),
        })?;
    }
    let heading = col("heading");
    let mut prev_t: Option<Real> = None;
    let mut rows = 0;
    for rec in rdr.records() {
        let rec = rec.map_err(|e| {
            let line = e.position().map(|p| p.line()).unwrap_or(0);
            CsvError::Row {
                file: file.into(),
                line,
                message: e.to_string(),
            }
        })?;
        let line = rec.position().map(|p| p.line()).unwrap_or(0);
        let err = |message: String| CsvError::Row {
            file: file.into(),
            line,
            message,
        };
        let num = |k: usize, name: &str| -> Result<Real, CsvError> {
            let s = rec.get(k).unwrap_or("");
            let v: Real = s
                .parse()
                .map_err(|_| err(format!("`{name}` is not a number: {s:?}")))?;
            if !v.is_finite() {
                return Err(err(format!("`{name}` is not finite: {s:?}")));
            }
            Ok(v)
        };
        let t = num(idx[0], "t")?;
        let x = num(idx[1], "x")?;
        let y = num(idx[2], "y")?;
        let cps = num(idx[3], "cps")?;
        if cps < 0.0 {
            return Err(err(format!("`cps` must not be negative: {cps}")));
        }
        let heading = match heading {
            Some(k) if !rec.get(k).unwrap_or("").is_empty() => Some(num(k, "heading")?),
            _ => None,
        };
        if let Some(prev) = prev_t
            && t <= prev
        {
            return Err(err(format!(
                "rows out of time order: t = {t} is not after the previous row's t = {prev}"
            )));
        }
        prev_t = Some(t);
        rows += 1;
        each(
            line,
            Measurement {
                t,
                x,
                y,
                heading,
                cps,
            },
        );
    }
    if rows == 0 {
        return Err(CsvError::File {
            file: file.into(),
            message: "no measurements".into(),
        });
    }
    Ok(rows)
}

/// Writes measurements as CSV (`t,x,y,heading,cps`); numbers round-trip
/// exactly. The file is replaced whole ([`write_atomic`]).
pub fn write_measurements(path: &Path, ms: &[Measurement]) -> std::io::Result<()> {
    let mut w = Vec::with_capacity(48 * ms.len() + 32);
    writeln!(w, "t,x,y,heading,cps")?;
    for m in ms {
        match m.heading {
            Some(h) => writeln!(w, "{},{},{},{},{}", m.t, m.x, m.y, h, m.cps)?,
            None => writeln!(w, "{},{},{},,{}", m.t, m.x, m.y, m.cps)?,
        }
    }
    write_atomic(path, &w)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(text: &str) -> String {
        parse_measurements(text, "m.csv").unwrap_err().to_string()
    }

    #[test]
    fn reads_with_extra_columns_in_any_order() {
        let ms = parse_measurements(
            "x,y,t,cps,lat\n1,2,0,500,49.1\n1.5,2,1,510.5,49.1\n",
            "m.csv",
        )
        .unwrap();
        assert_eq!(ms.len(), 2);
        assert_eq!(ms[1].cps, 510.5);
        assert_eq!(ms[1].t, 1.0);
        assert_eq!(ms[0].heading, None);
    }

    #[test]
    fn missing_column() {
        let e = err("t,x,cps\n0,1,500\n");
        assert!(
            e.starts_with("m.csv:") && e.contains("missing column `y`"),
            "{e}"
        );
    }

    #[test]
    fn non_numeric_nan_negative() {
        let e = err("t,x,y,cps\n0,1,2,500\n1,1,2,abc\n");
        assert!(
            e.starts_with("m.csv:3:") && e.contains("not a number"),
            "{e}"
        );
        let e = err("t,x,y,cps\n0,1,2,NaN\n");
        assert!(e.starts_with("m.csv:2:") && e.contains("not finite"), "{e}");
        let e = err("t,x,y,cps\n0,1,2,-3\n");
        assert!(e.starts_with("m.csv:2:") && e.contains("negative"), "{e}");
    }

    #[test]
    fn out_of_time_order() {
        let e = err("t,x,y,cps\n0,1,2,500\n2,1,2,500\n1,1,2,500\n");
        assert!(e.starts_with("m.csv:4:") && e.contains("time order"), "{e}");
    }

    #[test]
    fn round_trip() {
        let ms = vec![Measurement {
            t: 0.1,
            x: 1.0 / 3.0,
            y: 2.7,
            heading: Some(0.3),
            cps: 612.25,
        }];
        let dir = std::env::temp_dir().join(format!("radloc-csv-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("m.csv");
        write_measurements(&p, &ms).unwrap();
        assert_eq!(read_measurements(&p).unwrap(), ms);
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_file_is_read_as_a_stream_and_a_row_not_utf8_names_its_line() {
        let dir = std::env::temp_dir().join(format!("radloc-csv-utf8-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("m.csv");
        std::fs::write(&p, b"t,x,y,cps\n0,1,2,500\n1,1,2.5,510\n").unwrap();
        let mut seen = Vec::new();
        let n = each_measurement_row(&p, |line, z| seen.push((line, z.t, z.cps))).unwrap();
        assert_eq!(n, 2);
        assert_eq!(seen, [(2, 0.0, 500.0), (3, 1.0, 510.0)]);
        assert_eq!(read_measurement_rows(&p).unwrap().len(), 2);
        std::fs::write(&p, b"t,x,y,cps\n0,1,2,500\n1,1,2.5,\xff\xfe\n").unwrap();
        let e = read_measurements(&p).unwrap_err().to_string();
        assert!(e.contains("m.csv:3:") && e.contains("invalid utf-8"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
