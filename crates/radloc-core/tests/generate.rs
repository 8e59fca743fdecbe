//! The random-site generator: 1000 seeds, every site valid, within its
//! stated ranges, and its free cells connected.

use radloc_core::scenario::generate::{MAX_OBSTACLES, MAX_SOURCES, generate, generate_toml};

#[test]
fn a_thousand_generated_sites_validate() {
    let mut obstacles = vec![0usize; MAX_OBSTACLES + 1];
    let mut sources = vec![0usize; MAX_SOURCES + 1];
    let mut cells = Vec::new();
    for seed in 0..1000 {
        let s = generate(seed, &[]).unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        let n_obs = s.region.obstacles().len();
        assert!(n_obs <= MAX_OBSTACLES, "seed {seed}");
        assert!(s.sources.len() <= MAX_SOURCES, "seed {seed}");
        for t in &s.sources {
            assert!(s.region.is_free(t.position), "seed {seed}: {}", t.label);
            assert!(t.intensity > 0.0);
        }
        let g = s.cells();
        assert!(!g.is_empty(), "seed {seed}");
        obstacles[n_obs] += 1;
        sources[s.sources.len()] += 1;
        cells.push(g.len());
    }
    // Every count of obstacles and sources occurs: the generator spans its
    // ranges rather than sticking to easy sites.
    assert!(obstacles.iter().all(|&n| n > 0), "obstacles {obstacles:?}");
    assert!(sources.iter().all(|&n| n > 0), "sources {sources:?}");
    cells.sort();
    eprintln!(
        "obstacles {obstacles:?}, sources {sources:?}, free cells min {} median {} max {}",
        cells[0],
        cells[cells.len() / 2],
        cells[cells.len() - 1]
    );
}

#[test]
fn the_text_is_the_site() {
    // The printed file parses to the same scenario as the library call.
    let text = generate_toml(3);
    let a = radloc_core::Scenario::from_toml_str(&text, "g.toml", None, &[]).unwrap();
    let b = generate(3, &[]).unwrap();
    assert_eq!(a.region.boundary(), b.region.boundary());
    assert_eq!(a.region.obstacles(), b.region.obstacles());
    assert_eq!(a.survey.cell_size, b.survey.cell_size);
    assert!(text.starts_with("# A random site: `radloc scenario generate --seed 3`"));
}

#[test]
fn overrides_apply() {
    let s = generate(5, &["filter.particles=300".into()]).unwrap();
    assert_eq!(s.filter.particles, 300);
    assert!(generate(5, &["filter.particles=0".into()]).is_err());
}
