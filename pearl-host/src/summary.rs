//! `pearl summary`: merge the shard directories of one experiment and summarise them.

use crate::cli::SummaryArgs;
use crate::error::HostError;
use crate::output::{self, Experiment, Summary};

/// Run `pearl summary`: print the merged summary, and write it as JSON to `--out` if given.
///
/// # Errors
/// See [`Experiment::open`]; writing `--out` fails.
pub fn run(args: &SummaryArgs) -> Result<Summary, HostError> {
    let exp = Experiment::open(&args.dirs)?;
    let summary = exp.summary(output::command_line());
    println!("{}", summary.text());
    for (dir, k) in &exp.unfinished {
        eprintln!(
            "note: trial {k} in {} is unfinished (no {}); `pearl train --resume --out {}` reruns it",
            dir.display(),
            output::DONE_FILE,
            dir.display()
        );
    }
    if let Some(out) = &args.out {
        output::write_atomic(out, &output::json_bytes(&summary))?;
        println!("wrote {}", out.display());
    }
    Ok(summary)
}
