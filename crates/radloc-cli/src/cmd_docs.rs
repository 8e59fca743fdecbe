//! `radloc completions SHELL` and `radloc man`: shell completion scripts
//! and manual pages, generated from the command line's own definition.

use anyhow::{Context, Result};
use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args, Debug)]
#[command(after_help = "Install, e.g.:
  bash: radloc completions bash > ~/.local/share/bash-completion/completions/radloc
  zsh:  radloc completions zsh > ~/.zfunc/_radloc   (with fpath+=~/.zfunc before compinit)
  fish: radloc completions fish > ~/.config/fish/completions/radloc.fish")]
pub struct CompletionsArgs {
    /// The shell to complete for.
    #[arg(value_enum)]
    pub shell: clap_complete::Shell,
}

#[derive(clap::Args, Debug)]
pub struct ManArgs {
    /// Write one page per command (radloc.1, radloc-survey.1, ...) into DIR
    /// instead of printing the radloc(1) page.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

pub fn completions(a: CompletionsArgs, mut cmd: clap::Command) -> Result<ExitCode> {
    let mut buf = Vec::new();
    clap_complete::generate(a.shell, &mut cmd, "radloc", &mut buf);
    std::io::stdout().write_all(&buf)?;
    Ok(ExitCode::SUCCESS)
}

/// One page for `cmd` and for each of its subcommands, recursively (named
/// by the display name clap gives a built command: radloc-study-merge.1).
fn write_pages(
    cmd: &clap::Command,
    dir: &std::path::Path,
    pages: &mut Vec<PathBuf>,
) -> std::io::Result<()> {
    pages.push(clap_mangen::Man::new(cmd.clone()).generate_to(dir)?);
    for sub in cmd.get_subcommands().filter(|s| !s.is_hide_set()) {
        write_pages(sub, dir, pages)?;
    }
    Ok(())
}

pub fn man(a: ManArgs, cmd: clap::Command) -> Result<ExitCode> {
    match &a.out {
        None => {
            let mut buf = Vec::new();
            clap_mangen::Man::new(cmd).render(&mut buf)?;
            std::io::stdout().write_all(&buf)?;
        }
        Some(dir) => {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("cannot create {}", dir.display()))?;
            let mut cmd = cmd.disable_help_subcommand(true);
            cmd.build();
            let mut pages = Vec::new();
            write_pages(&cmd, dir, &mut pages)
                .with_context(|| format!("cannot write the pages into {}", dir.display()))?;
            for p in pages {
                outln!("{}", p.display());
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}
