//! Shared pieces of radloc's fuzz targets: a small site that keeps every
//! execution fast, and a scratch directory for inputs that the library
//! reads from files (GeoJSON regions, online records).

use radloc_core::Scenario;
use std::path::PathBuf;
use std::sync::OnceLock;

/// A 12 x 9 m site with one obstacle and one source, 16 particles: 12
/// free cells, so a session steps in well under a millisecond.
pub const SITE_TOML: &str = r#"
name = "fuzz-site"
[region]
boundary = [[0.0, 0.0], [12.0, 0.0], [12.0, 9.0], [0.0, 9.0]]
obstacles = [[[5.0, 4.0], [7.0, 4.0], [7.0, 5.0], [5.0, 5.0]]]
[[sources]]
position = [9.0, 6.0]
intensity = 5000.0
[filter]
particles = 16
[survey]
cell_size = 3.0
"#;

/// Seed of the fuzzed sessions.
pub const SEED: u64 = 7;

/// The site of [`SITE_TOML`], validated once.
pub fn site() -> &'static Scenario {
    static SITE: OnceLock<Scenario> = OnceLock::new();
    SITE.get_or_init(|| {
        Scenario::from_toml_str(SITE_TOML, "fuzz-site.toml", None, &[])
            .expect("the fuzz site is valid")
    })
}

/// A directory of this process for files the targets write.
pub fn scratch_dir() -> &'static PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let d = std::env::temp_dir().join(format!("radloc-fuzz-{}", std::process::id()));
        std::fs::create_dir_all(&d).expect("a scratch directory");
        d
    })
}
