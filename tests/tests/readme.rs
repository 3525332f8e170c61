//! The root README's command table lists every flag of every `pearl` subcommand (read from
//! the command-line definition, so a new flag without a README row fails here).

use std::fs;
use std::path::Path;

#[test]
fn the_readme_command_table_lists_every_flag() {
    use clap::CommandFactory;
    let readme = fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../README.md"))
        .expect("README.md");
    let mut missing = Vec::new();
    for sub in pearl_host::cli::Cli::command().get_subcommands() {
        let name = sub.get_name();
        let prefix = format!("| `pearl {name} ");
        let Some(row) = readme.lines().find(|l| l.starts_with(&prefix)) else {
            missing.push(format!("pearl {name}: no row"));
            continue;
        };
        for arg in sub.get_arguments() {
            let Some(long) = arg.get_long() else { continue };
            if ["help", "version"].contains(&long) {
                continue;
            }
            let flag = format!("--{long}");
            let with_short = arg.get_short().map(|c| format!("-{c}"));
            let listed = row
                .split(|c: char| !(c.is_alphanumeric() || c == '-' || c == '_'))
                .any(|w| w == flag || Some(w.to_string()) == with_short);
            if !listed {
                missing.push(format!("pearl {name}: {flag}"));
            }
        }
    }
    assert!(
        missing.is_empty(),
        "README.md's command table misses: {missing:?}"
    );
}
