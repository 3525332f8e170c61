//! A checkpoint's learning state through pearl-core's restore validation (`Agent::restore` via
//! `ModelDump::restore`, what `pearl resume` runs): arbitrary bytes (with a recomputed CRC-32
//! trailer) that decode as a model are given the configuration fingerprint, domain, variant,
//! spaces and arena sizes of a fixed configuration (Office uniform, paper preset), so that the
//! fuzzer reaches the arena checks; restore must return, and an agent it gives must train and
//! evaluate a few episodes without panicking. Seed the corpus with real checkpoints
//! (`pearl export --kind checkpoint`).
//!
//! ```text
//! cd fuzz && RUSTC_BOOTSTRAP=1 cargo fuzz run checkpoint_restore -- -max_total_time=300
//! ```
#![no_main]

use std::sync::OnceLock;

use libfuzzer_sys::fuzz_target;
use pearl_core::checksum::crc32;
use pearl_core::env::Env;
use pearl_host::config::{Config, Domain, Variant};
use pearl_host::learner::OwnedStorage;
use pearl_host::model::{ArenaSizes, ModelDump, config_fingerprint};
use pearl_host::presets::{self, Family};
use pearl_host::trial::{make_env, storage_sizes};

fn config() -> &'static Config {
    static C: OnceLock<Config> = OnceLock::new();
    C.get_or_init(|| {
        let mut cfg = presets::find(Family::PaperTables, Domain::Office, Variant::Uniform)
            .expect("preset")
            .resolve(&[])
            .expect("valid preset");
        cfg.episodes = 400;
        cfg.n_refine = 100;
        cfg
    })
}

fuzz_target!(|data: &[u8]| {
    let mut sealed = data.to_vec();
    sealed.extend_from_slice(&crc32(data).to_le_bytes());
    let Ok(mut m) = ModelDump::from_bytes(&sealed) else {
        return;
    };
    let cfg = config();
    let mut env = make_env(cfg).expect("env");
    let mut storage = OwnedStorage::<f32>::new(&storage_sizes(cfg));
    m.config_fingerprint = config_fingerprint(cfg);
    m.domain = cfg.domain.name().to_string();
    m.variant = cfg.variant.name().to_string();
    m.state_space = env.observation_space().clone();
    m.action_space = env.action_space().clone();
    m.arenas = ArenaSizes::of(storage.sizes());
    if let Ok((mut agent, mut streams)) = m.restore(cfg, &env, &mut storage) {
        // What is fuzzed is that a restored agent never panics; an environment fault it
        // reports is an ordinary outcome.
        for _ in 0..3 {
            let _ = agent.train_episode(&mut env, &mut streams.env);
        }
        let _ = agent.evaluate(&mut env, &mut streams.eval_env, &mut streams.eval, 2);
    }
});
