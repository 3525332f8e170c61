//! `pearl resume`: a trial continued from a checkpoint (`pearl export --kind checkpoint`) to the
//! run's last episode, exactly as the uninterrupted trial would have run it.

/// `pearl resume`: continues a trial from a checkpoint to the run's last episode and writes the
/// resumed episodes' CSVs and the end-of-trial model and policy into `--out`.
///
/// # Errors
/// A [`crate::error::HostError`] for an unreadable or foreign checkpoint, or a failed write.
pub fn run(args: &crate::cli::ResumeArgs) -> Result<(), crate::error::HostError> {
    use crate::error::HostError;
    let cfg = crate::export::run_config(&args.run_dir)?;
    let bytes =
        std::fs::read(&args.checkpoint).map_err(|e| HostError::io("read", &args.checkpoint, e))?;
    let model = crate::model::ModelDump::from_bytes(&bytes)
        .map_err(|e| HostError::parse(&args.checkpoint, None, e))?;
    let out = crate::trial::resume_trial(&cfg, model.trial, &bytes, model.episodes, &mut |_| {})
        .map_err(|e| HostError::Usage(e.to_string()))?;
    std::fs::create_dir_all(&args.out)
        .map_err(|e| HostError::io("create directory", &args.out, e))?;
    crate::output::write_atomic(
        &args.out.join(crate::output::EPISODES_FILE),
        &crate::output::episodes_csv(&out.episodes),
    )?;
    crate::output::write_atomic(
        &args.out.join(crate::output::EVAL_FILE),
        &crate::output::eval_csv(&out.evals),
    )?;
    for (name, b) in &out.artifacts {
        crate::output::write_atomic(&args.out.join(name), b)?;
    }
    eprintln!(
        "resumed trial {} from episode {} to {}: {} abstract states at the end",
        model.trial, model.episodes, cfg.episodes, out.abstract_states
    );
    Ok(())
}
