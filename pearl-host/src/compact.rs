//! `pearl compact`: a compact copy of finished run directories, everything `pearl report` needs
//! and nothing more, small enough to commit (the whole sweep in a few MB).
//!
//! ```text
//! OUT/<setting>/config.toml            the run's resolved configuration (copied)
//! OUT/<setting>/summary.json           the summary over the finished trials (shards merged)
//! OUT/<setting>/compact.txt            what this is and which run directories it came from
//! OUT/<setting>/trial_<k>/done.json    copied byte for byte
//! OUT/<setting>/trial_<k>/eval.csv     copied byte for byte
//! OUT/<setting>/trial_<k>/curve.csv    episodes.csv in blocks of BLOCK = 100 episodes
//! OUT/<setting>/trial_<k>/unfinished.txt   instead of the three above, for an unfinished trial
//! ```
//!
//! `<setting>` is the name of the experiment's first directory; the shard directories of one
//! experiment (equal `config.toml`) become one setting. The downsampling rule of `curve.csv`:
//! the rows of `episodes.csv`, in file order, are cut into consecutive blocks of [`BLOCK`]
//! episodes (the last block may be shorter); a block's row holds the episode number of its last
//! episode, its number of episodes, the mean return (the sum in file order divided by the count),
//! the number of successes, the total primitive steps, and the abstract states and actions after
//! its last episode. Numbers are written in Rust's shortest round-trip form, so a value read back
//! is the value computed.
//!
//! Every reader of curves ([`read_trial_curve`]: `pearl report` and `pearl plot`) computes the
//! blocks from `episodes.csv` when a trial has one and reads `curve.csv` otherwise, so a report
//! made from the compact copy is byte-identical to the one made from the run directories.

use std::fs;
use std::path::{Path, PathBuf};

use crate::cli::CompactArgs;
use crate::error::HostError;
use crate::output::{self, Experiment};
use crate::trial::EpisodeRecord;

/// Episodes per block of `curve.csv` (equal to the evaluation period of every preset).
pub const BLOCK: usize = 100;
/// The block curve's file name in a compact trial directory.
pub const CURVE_FILE: &str = "curve.csv";
/// The marker of an unfinished trial in a compact copy.
pub const UNFINISHED_FILE: &str = "unfinished.txt";
/// The marker file of a compact setting directory.
pub const MARKER_FILE: &str = "compact.txt";

/// The columns of `curve.csv`.
pub const CURVE_HEADER: [&str; 7] = [
    "episode",
    "episodes",
    "return_mean",
    "successes",
    "steps",
    "abstract_states",
    "abstract_actions",
];

/// One block of [`BLOCK`] consecutive training episodes.
#[derive(Clone, Debug, PartialEq)]
pub struct Block {
    /// The episode number of the block's last episode.
    pub episode: u32,
    /// Episodes in the block (`BLOCK`, fewer for a last partial block).
    pub episodes: u32,
    /// Mean training return over the block.
    pub return_mean: f64,
    /// Successful episodes in the block.
    pub successes: u32,
    /// Primitive steps of the block's episodes, summed.
    pub steps: u64,
    /// Abstract states after the block's last episode.
    pub abstract_states: u32,
    /// Abstract actions after the block's last episode.
    pub abstract_actions: u32,
}

/// The blocks of `eps` (see the module text for the rule).
pub fn blocks(eps: &[EpisodeRecord]) -> Vec<Block> {
    eps.chunks(BLOCK)
        .filter_map(|c| {
            let last = c.last()?;
            let sum: f64 = c.iter().map(|e| e.ret).sum();
            Some(Block {
                episode: last.episode,
                episodes: u32::try_from(c.len()).unwrap_or(u32::MAX),
                return_mean: sum / c.len() as f64,
                successes: u32::try_from(c.iter().filter(|e| e.success).count())
                    .unwrap_or(u32::MAX),
                steps: c.iter().map(|e| u64::from(e.steps)).sum(),
                abstract_states: last.abstract_states,
                abstract_actions: last.abstract_actions,
            })
        })
        .collect()
}

/// `curve.csv` for `blocks`.
pub fn curve_csv(blocks: &[Block]) -> Vec<u8> {
    let mut w = csv::Writer::from_writer(Vec::new());
    // Writing to memory cannot fail.
    let _ = w.write_record(CURVE_HEADER);
    for b in blocks {
        let _ = w.write_record([
            b.episode.to_string(),
            b.episodes.to_string(),
            b.return_mean.to_string(),
            b.successes.to_string(),
            b.steps.to_string(),
            b.abstract_states.to_string(),
            b.abstract_actions.to_string(),
        ]);
    }
    w.into_inner().unwrap_or_default()
}

/// Read a `curve.csv`, checking every row: counts are whole numbers, `1 ≤ episodes ≤ BLOCK`,
/// `successes ≤ episodes`, the mean return is finite, and episode numbers increase.
///
/// # Errors
/// The file cannot be read, its header differs, or a row breaks a rule (the error names the
/// line and the column).
pub fn read_curve_csv(path: &Path) -> Result<Vec<Block>, HostError> {
    let h = &CURVE_HEADER;
    let mut out: Vec<Block> = Vec::new();
    for (line, rec) in output::read_csv(path, h)? {
        let b = Block {
            episode: output::field(path, line, &rec, h, 0)?,
            episodes: output::field(path, line, &rec, h, 1)?,
            return_mean: output::field(path, line, &rec, h, 2)?,
            successes: output::field(path, line, &rec, h, 3)?,
            steps: output::field(path, line, &rec, h, 4)?,
            abstract_states: output::field(path, line, &rec, h, 5)?,
            abstract_actions: output::field(path, line, &rec, h, 6)?,
        };
        let bad = |m: String| Err(HostError::parse(path, Some(line), m));
        if b.episodes == 0 || b.episodes as usize > BLOCK {
            return bad(format!(
                "column `episodes`: {} episodes in a block; a block has 1 to {BLOCK}",
                b.episodes
            ));
        }
        if b.successes > b.episodes {
            return bad(format!(
                "column `successes`: {} successes in a block of {} episodes",
                b.successes, b.episodes
            ));
        }
        if !b.return_mean.is_finite() {
            return bad(format!(
                "column `return_mean`: `{}` is not a finite number",
                b.return_mean
            ));
        }
        if let Some(prev) = out.last()
            && b.episode <= prev.episode
        {
            return bad(format!(
                "column `episode`: {} does not follow {} (episode numbers must increase)",
                b.episode, prev.episode
            ));
        }
        out.push(b);
    }
    Ok(out)
}

/// The block curve of the trial in `tdir`: computed from `episodes.csv` when the trial has one
/// (a run directory), else read from `curve.csv` (a compact copy).
///
/// # Errors
/// Neither file exists (the error names the directory), or the file is malformed.
pub fn read_trial_curve(tdir: &Path) -> Result<Vec<Block>, HostError> {
    let eps = tdir.join(output::EPISODES_FILE);
    if eps.is_file() {
        return Ok(blocks(&output::read_episodes(&eps)?));
    }
    let curve = tdir.join(CURVE_FILE);
    if curve.is_file() {
        return read_curve_csv(&curve);
    }
    Err(HostError::Usage(format!(
        "{} has neither {} (a run directory's trial) nor {CURVE_FILE} (a compact copy's); \
         the trial's files are incomplete",
        tdir.display(),
        output::EPISODES_FILE
    )))
}

fn read_bytes(path: &Path) -> Result<Vec<u8>, HostError> {
    fs::read(path).map_err(|e| HostError::io("read", path, e))
}

fn write_new(path: &Path, bytes: &[u8]) -> Result<(), HostError> {
    fs::write(path, bytes).map_err(|e| HostError::io("write", path, e))
}

/// Write the compact copy of `exp` into the new directory `dir`.
fn write_setting(exp: &Experiment, dir: &Path) -> Result<(), HostError> {
    fs::create_dir_all(dir).map_err(|e| HostError::io("create directory", dir, e))?;
    let first = exp
        .dirs
        .first()
        .ok_or_else(|| HostError::Usage("no run directory given".into()))?;
    write_new(
        &dir.join(output::CONFIG_FILE),
        &read_bytes(&first.join(output::CONFIG_FILE))?,
    )?;
    // The summary: the shards' commits and commands, dirty when any shard was.
    let mut commits: Vec<String> = Vec::new();
    let mut commands: Vec<String> = Vec::new();
    let mut dirty = Some(false);
    for d in &exp.dirs {
        let s = fs::read_to_string(d.join(output::SUMMARY_FILE))
            .ok()
            .and_then(|t| serde_json::from_str::<output::Summary>(&t).ok());
        match s {
            Some(s) => {
                for c in s.git_commit.split(',') {
                    if !commits.iter().any(|x| x == c) {
                        commits.push(c.to_string());
                    }
                }
                commands.push(s.command);
                dirty = match (dirty, s.git_dirty) {
                    (Some(true), _) | (_, Some(true)) => Some(true),
                    (Some(false), Some(false)) => Some(false),
                    _ => None,
                };
            }
            None => {
                if dirty == Some(false) {
                    dirty = None;
                }
            }
        }
    }
    let commit = if commits.is_empty() {
        "unknown".to_string()
    } else {
        commits.join(",")
    };
    let summary = output::Summary::new(
        &exp.config,
        exp.trials.iter().map(|(r, _)| r.clone()).collect(),
        (commit, dirty),
        commands.join(" ; "),
    );
    write_new(
        &dir.join(output::SUMMARY_FILE),
        &output::json_bytes(&summary),
    )?;
    let sources: Vec<String> = exp
        .dirs
        .iter()
        .map(|d| format!("  {}\n", d.display()))
        .collect();
    let marker = format!(
        "Compact copy written by `pearl compact` of the run directories\n{}\
         Per finished trial: done.json and eval.csv as in the run; curve.csv: episodes.csv cut \
         into blocks of {BLOCK} episodes (mean return, successes, steps, abstract states and \
         actions at the block's end). `pearl report` reads this directory like a run directory.\n",
        sources.concat()
    );
    write_new(&dir.join(MARKER_FILE), marker.as_bytes())?;
    for (rec, tdir) in &exp.trials {
        let to = output::trial_dir(dir, rec.trial);
        fs::create_dir_all(&to).map_err(|e| HostError::io("create directory", &to, e))?;
        for f in [output::DONE_FILE, output::EVAL_FILE] {
            let from = tdir.join(f);
            // Check what is copied: a malformed eval.csv is an error here, not in the report.
            if f == output::EVAL_FILE {
                output::read_evals(&from)?;
            }
            write_new(&to.join(f), &read_bytes(&from)?)?;
        }
        // From episodes.csv, or from curve.csv when compacting a compact copy again.
        write_new(&to.join(CURVE_FILE), &curve_csv(&read_trial_curve(tdir)?))?;
    }
    for (_, k) in &exp.unfinished {
        let to = output::trial_dir(dir, *k);
        fs::create_dir_all(&to).map_err(|e| HostError::io("create directory", &to, e))?;
        write_new(
            &to.join(UNFINISHED_FILE),
            b"This trial had no done.json in the run directory: it did not finish.\n",
        )?;
    }
    Ok(())
}

/// Write a compact copy of every experiment in `dirs` (grouped by their full configuration,
/// shards merged) into `out/<name of its first directory>/`. An existing setting directory is
/// replaced only when it is itself a compact copy (it holds [`MARKER_FILE`]).
///
/// # Errors
/// A directory is not a finished run directory or its files are malformed; two experiments
/// have the same name; a target exists and is not a compact copy; writing fails.
pub fn compact(dirs: &[PathBuf], out: &Path) -> Result<Vec<PathBuf>, HostError> {
    let groups = crate::report::group_by_config(dirs)?;
    let mut names: Vec<(String, PathBuf)> = Vec::new();
    let mut plan = Vec::new();
    for (_, gdirs) in &groups {
        let exp = Experiment::open(gdirs)?;
        let name = exp
            .dirs
            .first()
            .and_then(|d| fs::canonicalize(d).ok())
            .and_then(|d| d.file_name().map(|n| n.to_string_lossy().into_owned()))
            .ok_or_else(|| HostError::Usage("a run directory has no name".into()))?;
        if let Some((_, other)) = names.iter().find(|(n, _)| *n == name) {
            return Err(HostError::Usage(format!(
                "{} and {} are different experiments with the same directory name `{name}`; \
                 compact them into different --out directories",
                other.display(),
                gdirs
                    .first()
                    .map_or_else(String::new, |d| d.display().to_string())
            )));
        }
        names.push((name.clone(), gdirs.first().cloned().unwrap_or_default()));
        let target = out.join(&name);
        if target.exists() && !target.join(MARKER_FILE).is_file() {
            return Err(HostError::Usage(format!(
                "{} exists and is not a compact copy (it has no {MARKER_FILE}); choose another \
                 --out, or remove it",
                target.display()
            )));
        }
        plan.push((exp, name, target));
    }
    fs::create_dir_all(out).map_err(|e| HostError::io("create directory", out, e))?;
    let mut written = Vec::new();
    for (exp, name, target) in plan {
        // Write beside the target, then swap it in: a failure leaves the old copy untouched.
        let tmp = out.join(format!(".{name}.tmp-{}", std::process::id()));
        let _ = fs::remove_dir_all(&tmp);
        if let Err(e) = write_setting(&exp, &tmp) {
            let _ = fs::remove_dir_all(&tmp);
            return Err(e);
        }
        if target.exists() {
            fs::remove_dir_all(&target).map_err(|e| HostError::io("replace", &target, e))?;
        }
        fs::rename(&tmp, &target).map_err(|e| HostError::io("rename into place", &target, e))?;
        written.push(target);
    }
    Ok(written)
}

/// Run `pearl compact`.
///
/// # Errors
/// See [`compact`].
pub fn run(args: &CompactArgs) -> Result<Vec<PathBuf>, HostError> {
    let written = compact(&args.runs, &args.out)?;
    for d in &written {
        println!("wrote {}", d.display());
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ep(episode: u32, ret: f64, success: bool, states: u32) -> EpisodeRecord {
        EpisodeRecord {
            episode,
            ret,
            success,
            steps: 3,
            abstract_states: states,
            abstract_actions: 2 * states,
            epsilon: 0.5,
        }
    }

    #[test]
    fn blocks_follow_the_rule() {
        let eps: Vec<EpisodeRecord> = (1..=250)
            .map(|i| ep(i, f64::from(i), i % 4 == 0, i / 10))
            .collect();
        let b = blocks(&eps);
        assert_eq!(b.len(), 3);
        assert_eq!((b[0].episode, b[0].episodes), (100, 100));
        assert_eq!(b[0].return_mean, 50.5);
        assert_eq!(b[0].successes, 25);
        assert_eq!(b[0].steps, 300);
        assert_eq!((b[0].abstract_states, b[0].abstract_actions), (10, 20));
        assert_eq!((b[2].episode, b[2].episodes), (250, 50));
        assert_eq!(b[2].return_mean, 225.5);
        assert_eq!(b[2].abstract_states, 25);
    }

    #[test]
    fn curve_round_trips_and_refuses_bad_rows() {
        let dir = std::env::temp_dir().join(format!("pearl-compact-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let p = dir.join(CURVE_FILE);
        let eps: Vec<EpisodeRecord> = (1..=130)
            .map(|i| ep(i, 1.0 / f64::from(i), i % 3 == 0, i))
            .collect();
        let b = blocks(&eps);
        fs::write(&p, curve_csv(&b)).unwrap();
        assert_eq!(read_curve_csv(&p).unwrap(), b);
        let header = CURVE_HEADER.join(",");
        for (row, want) in [
            ("100,0,1.5,0,0,1,1", "episodes"),
            ("100,10,1.5,11,0,1,1", "successes"),
            ("100,10,NaN,1,0,1,1", "return_mean"),
            ("100,10,1.5,x,0,1,1", "successes"),
        ] {
            fs::write(&p, format!("{header}\n{row}\n")).unwrap();
            let e = read_curve_csv(&p).unwrap_err().to_string();
            assert!(e.contains(want) && e.contains("line 2"), "{row}: {e}");
        }
        fs::write(
            &p,
            format!("{header}\n100,10,1,1,0,1,1\n100,10,1,1,0,1,1\n"),
        )
        .unwrap();
        let e = read_curve_csv(&p).unwrap_err().to_string();
        assert!(e.contains("must increase") && e.contains("line 3"), "{e}");
        let e = read_trial_curve(&dir.join("nothing"))
            .unwrap_err()
            .to_string();
        assert!(e.contains(CURVE_FILE) && e.contains("episodes.csv"), "{e}");
        let _ = fs::remove_dir_all(&dir);
    }
}
