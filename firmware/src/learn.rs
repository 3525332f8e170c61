//! The `learn` build: PEARL-uniform learns Office from scratch on the device, in `f32` (Q16.16
//! with the `fixed` feature), with
//! every arena a `static` sized by pearl-core's `StorageSizes::new` for the capacity chosen at
//! build time, the environment simulated on the device. The learning loop is `envs::learn::run`
//! (pearl-core's `Agent::run`), the same function the host twin calls
//! (`pearl_host::device_learn`, the `learn_device` example), so the printed lines are the
//! host's bit for bit. At the end the device writes the learned policy (`policy.bin`, read by
//! `pearl rollout`) and model (`model.bin`, read by `pearl tree`) into the host's working
//! directory through semihosting file I/O (OPEN / WRITE / CLOSE).
//!
//! Capacity from build-time variables (defaults `envs::learn::DEVICE_CAPACITY`):
//! `PEARL_LEARN_NODES`, `PEARL_LEARN_ACTIONS`, `PEARL_LEARN_MEMO`, `PEARL_LEARN_TRACES`,
//! `PEARL_LEARN_CANDIDATES`; one too small for the learner fails the build with a message that
//! names the arena (`envs::learn::check_capacity`, a `const` assertion).

use core::cell::Cell;
use core::mem::MaybeUninit;

use cortex_m_semihosting::hprintln;
use envs::any::Domain;
use envs::learn::{
    self, DEVICE_CAPACITY, Line, OFFICE_ACTION_BISECTIONS, OFFICE_INITIAL_SPLIT, OFFICE_OPTIONS,
    OFFICE_UNIFORM,
};
use envs::office::{Office, OfficeConfig};
use pearl_core::abstraction::Storage;
use pearl_core::agent::{
    Agent, AgentState, AgentStorage, Capacity, Event, FlexStorage, StorageSizes, Streams,
};
use pearl_core::apt::AptNode;
use pearl_core::checksum::Crc32Stream;
use pearl_core::cluster::{ClusterScratch, MergeStep};
use pearl_core::env::Env;
use pearl_core::math::Value;
use pearl_core::policy::{BlobHeader, write_policy};
use pearl_core::refine::{ActionCandidate, StateCandidate};
use pearl_core::space::{ActionSpace, MAX_STATE_VARS, StateSpace};
use pearl_core::stats::{BlockRef, LeafStat, MemoSlot, Sample, StatePoint, Welford};
use pearl_core::svm::{LinearClassifier, RffClassifier, SvmScratch};
use pearl_core::td::TraceEntry;
use pearl_core::tree::{Node, NodeId};
use serde::Serialize;

use crate::parse_u32;

/// The learner's value type: `f32` on the Cortex-M4F; Q16.16 with the `fixed` feature or on
/// the soft-float Cortex-M0 (whose RAM does not hold the learner: firmware/README.md).
#[cfg(not(any(feature = "fixed", not(target_abi = "eabihf"))))]
type V = f32;
/// The learner's value type: Q16.16.
#[cfg(any(feature = "fixed", not(target_abi = "eabihf")))]
type V = pearl_core::math::Fix;
/// The name of [`V`] in the first line.
const VALUE_NAME: &str = if cfg!(any(feature = "fixed", not(target_abi = "eabihf"))) {
    "fixed"
} else {
    "f32"
};

/// Training episodes (`PEARL_EPISODES`, default 1 000) and the seed (`PEARL_SEED`, default 1).
const EPISODES: u32 = parse_u32(option_env!("PEARL_EPISODES"), 1_000);
const SEED: u64 = parse_u32(option_env!("PEARL_SEED"), 1) as u64;

/// The capacity of this build.
pub const CAPACITY: Capacity = Capacity {
    nodes: parse_u32(
        option_env!("PEARL_LEARN_NODES"),
        DEVICE_CAPACITY.nodes as u32,
    ) as usize,
    actions: parse_u32(
        option_env!("PEARL_LEARN_ACTIONS"),
        DEVICE_CAPACITY.actions as u32,
    ) as usize,
    memo: parse_u32(option_env!("PEARL_LEARN_MEMO"), DEVICE_CAPACITY.memo as u32) as usize,
    traces: parse_u32(
        option_env!("PEARL_LEARN_TRACES"),
        DEVICE_CAPACITY.traces as u32,
    ) as usize,
    candidates: parse_u32(
        option_env!("PEARL_LEARN_CANDIDATES"),
        DEVICE_CAPACITY.candidates as u32,
    ) as usize,
    ..DEVICE_CAPACITY
};

// A capacity that cannot hold the initial abstraction fails the build, naming the arena.
const _: () = match learn::check_capacity(&CAPACITY) {
    Ok(()) => (),
    Err(s) => panic!("{}", s.message()),
};

/// Every arena's length.
const Z: StorageSizes = StorageSizes::new(&OFFICE_UNIFORM, &CAPACITY);

/// Bytes of RAM the arenas take (every `static` of this module).
pub const ARENA_BYTES: usize = {
    use core::mem::size_of;
    Z.nodes * size_of::<Node>()
        + Z.classifiers * size_of::<LinearClassifier>()
        + Z.actions * size_of::<AptNode>()
        + (Z.q + Z.snapshot) * size_of::<V>()
        + Z.traces * size_of::<TraceEntry<V>>()
        + Z.pair_stats * size_of::<Welford>()
        + Z.leaf_stats * size_of::<LeafStat>()
        + Z.samples * size_of::<Sample>()
        + Z.sample_refs * size_of::<BlockRef>()
        + (Z.memo + Z.memo_frozen) * size_of::<MemoSlot>()
        + Z.interval_states * size_of::<StatePoint>()
        + Z.state_candidates * size_of::<StateCandidate>()
        + Z.action_candidates * size_of::<ActionCandidate>()
        + Z.flex_rows * size_of::<[f32; MAX_STATE_VARS]>()
        + (Z.flex_values + Z.flex_features) * size_of::<f32>()
        + Z.flex_labels * size_of::<u32>()
        + Z.flex_cluster * size_of::<ClusterScratch<1>>()
        + Z.flex_steps * size_of::<MergeStep>()
        + Z.flex_svm * size_of::<SvmScratch>()
        + Z.rff * size_of::<RffClassifier>()
        + Z.nodes * size_of::<NodeId>()
};

/// A `static` arena of `$n` values of `$t` in `.uninit` (no flash image, not zeroed by the
/// start-up code), filled with `$empty`, as a `&'static mut [$t]`. Each expansion has its own
/// `static`; `take` runs each at most once.
macro_rules! arena {
    ($t:ty, $n:expr, $empty:expr) => {{
        #[unsafe(link_section = ".uninit.pearl")]
        static mut A: MaybeUninit<[$t; $n]> = MaybeUninit::uninit();
        let p = core::ptr::addr_of_mut!(A).cast::<MaybeUninit<$t>>();
        // SAFETY: the `$n` elements of the static array, each a `MaybeUninit`; `take` runs
        // once, so this is the only reference to the static for the rest of the program.
        let slots = unsafe { core::slice::from_raw_parts_mut(p, $n) };
        for slot in slots.iter_mut() {
            slot.write($empty);
        }
        // SAFETY: every element was just initialised.
        unsafe { &mut *(core::ptr::from_mut(slots) as *mut [$t]) }
    }};
}

/// Every arena, lent to the agent, and the scratch of the policy writer. Runs once (guarded
/// by `cortex_m::singleton!`); `None` on a second call.
fn take() -> Option<(AgentStorage<'static, V>, &'static mut [NodeId])> {
    cortex_m::singleton!(: bool = false)?;
    let storage = AgentStorage {
        abstraction: Storage {
            nodes: arena!(Node, Z.nodes, Node::EMPTY),
            classifiers: arena!(LinearClassifier, Z.classifiers, LinearClassifier::EMPTY),
            actions: arena!(AptNode, Z.actions, AptNode::EMPTY),
            q: arena!(V, Z.q, V::ZERO),
            rff: arena!(RffClassifier, Z.rff, RffClassifier::EMPTY),
        },
        snapshot: arena!(V, Z.snapshot, V::ZERO),
        traces: arena!(TraceEntry<V>, Z.traces, TraceEntry::EMPTY),
        pair_stats: arena!(Welford, Z.pair_stats, Welford::EMPTY),
        leaf_stats: arena!(LeafStat, Z.leaf_stats, LeafStat::EMPTY),
        samples: arena!(Sample, Z.samples, Sample::EMPTY),
        sample_refs: arena!(BlockRef, Z.sample_refs, BlockRef::EMPTY),
        samples_per_state: Z.samples_per_state,
        memo: arena!(MemoSlot, Z.memo, MemoSlot::EMPTY),
        memo_frozen: arena!(MemoSlot, Z.memo_frozen, MemoSlot::EMPTY),
        interval_states: arena!(StatePoint, Z.interval_states, StatePoint::EMPTY),
        state_candidates: arena!(StateCandidate, Z.state_candidates, StateCandidate::EMPTY),
        action_candidates: arena!(ActionCandidate, Z.action_candidates, ActionCandidate::EMPTY),
        flex: FlexStorage {
            rows: arena!([f32; MAX_STATE_VARS], Z.flex_rows, [0.0; MAX_STATE_VARS]),
            values: arena!(f32, Z.flex_values, 0.0),
            labels: arena!(u32, Z.flex_labels, 0),
            cluster: arena!(ClusterScratch<1>, Z.flex_cluster, ClusterScratch::EMPTY),
            steps: arena!(MergeStep, Z.flex_steps, MergeStep::EMPTY),
            svm: arena!(SvmScratch, Z.flex_svm, SvmScratch::EMPTY),
            features: arena!(f32, Z.flex_features, 0.0),
        },
        visits: arena!(u32, Z.visits, 0),
        q_average: arena!(V, Z.q_average, V::ZERO),
        q_guard: arena!(V, Z.q_guard, V::ZERO),
    };
    Some((storage, arena!(NodeId, Z.nodes, NodeId::NONE)))
}

// ------------------------------------------------------------------------ semihosting files

/// A file on the host opened for writing through semihosting, written through a small buffer,
/// with the CRC-32 and length of everything written.
struct HostFile {
    fd: usize,
    buf: [u8; 256],
    n: usize,
    crc: Crc32Stream,
    len: usize,
    tail: [u8; 4],
    failed: bool,
}

impl HostFile {
    /// Opens (creates or truncates) `name`, a NUL-terminated path relative to QEMU's working
    /// directory, in binary write mode.
    fn create(name: &str) -> Option<HostFile> {
        let b = name.as_bytes();
        // SAFETY: SYS_OPEN reads `len` bytes of the NUL-terminated name.
        let fd = unsafe {
            cortex_m_semihosting::syscall!(
                OPEN,
                b.as_ptr(),
                cortex_m_semihosting::nr::open::W_TRUNC_BINARY,
                b.len() - 1
            )
        } as isize;
        (fd >= 0).then_some(HostFile {
            fd: fd as usize,
            buf: [0; 256],
            n: 0,
            crc: Crc32Stream::new(),
            len: 0,
            tail: [0; 4],
            failed: false,
        })
    }

    fn flush(&mut self) {
        let mut rest = &self.buf[..self.n];
        while !rest.is_empty() && !self.failed {
            // SAFETY: SYS_WRITE reads `rest.len()` bytes of `rest`; it returns how many it did
            // not write (0: all of them).
            let left = unsafe {
                cortex_m_semihosting::syscall!(WRITE, self.fd, rest.as_ptr(), rest.len())
            };
            if left >= rest.len() {
                // Nothing written, or an error: give up rather than loop.
                self.failed = true;
            } else {
                rest = &rest[rest.len() - left..];
            }
        }
        self.n = 0;
    }

    fn write(&mut self, mut bytes: &[u8]) {
        self.crc.update(bytes);
        for &b in bytes.iter().rev().take(4).rev() {
            self.tail = [self.tail[1], self.tail[2], self.tail[3], b];
        }
        self.len += bytes.len();
        while !bytes.is_empty() {
            let k = (self.buf.len() - self.n).min(bytes.len());
            self.buf[self.n..self.n + k].copy_from_slice(&bytes[..k]);
            self.n += k;
            bytes = &bytes[k..];
            if self.n == self.buf.len() {
                self.flush();
            }
        }
    }

    /// Flushes and closes; the file's length and its last four bytes as a little-endian
    /// `u32` (the CRC-32 trailer of a blob), or `None` if a write failed.
    fn close(mut self) -> Option<(usize, u32)> {
        self.flush();
        // SAFETY: closes the descriptor SYS_OPEN returned.
        let r = unsafe { cortex_m_semihosting::syscall!(CLOSE, self.fd) };
        (!self.failed && r == 0).then_some((self.len, u32::from_le_bytes(self.tail)))
    }
}

impl postcard::ser_flavors::Flavor for HostFile {
    type Output = HostFile;

    fn try_push(&mut self, data: u8) -> postcard::Result<()> {
        self.write(&[data]);
        Ok(())
    }

    fn try_extend(&mut self, data: &[u8]) -> postcard::Result<()> {
        self.write(data);
        Ok(())
    }

    fn finalize(self) -> postcard::Result<HostFile> {
        Ok(self)
    }
}

// ------------------------------------------------------------------------ the model file

/// pearl-host's `model::ArenaSizes`, field for field.
#[derive(Serialize)]
struct ArenaSizes {
    nodes: u64,
    classifiers: u64,
    actions: u64,
    memo: u64,
}

/// pearl-host's `model::ModelDump` (model format version 4) with borrowed slices in place of
/// its `Vec`s and `String`s, which postcard encodes the same way; its RFF section and CRC-32
/// trailer follow it in the file. `scripts/firmware.sh` checks the file is the host twin's
/// byte for byte, and `pearl tree` reads it.
#[derive(Serialize)]
struct ModelWire<'a> {
    magic: [u8; 4],
    version: u16,
    domain: &'a str,
    variant: &'a str,
    trial: u64,
    episodes: u32,
    state_space: &'a StateSpace,
    action_space: &'a ActionSpace,
    nodes: &'a [Node],
    classifiers: &'a [LinearClassifier],
    apt: &'a [AptNode],
    q: QValues<'a>,
    config_fingerprint: u64,
    arenas: ArenaSizes,
    agent: AgentState,
    streams: &'a Streams,
    memo: &'a [(u64, MemoSlot)],
}

/// The Q values as the model file holds them, `f32` (Q16.16 values through `Value::to_f32`, as
/// the host twin converts them): a sequence, as postcard encodes a `Vec<f32>`.
struct QValues<'a>(&'a [V]);

impl Serialize for QValues<'_> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeSeq;
        let mut seq = s.serialize_seq(Some(self.0.len()))?;
        for v in self.0 {
            seq.serialize_element(&v.to_f32())?;
        }
        seq.end()
    }
}

/// pearl-host's `model::MODEL_MAGIC` and `MODEL_VERSION`, and its `device_learn::DEVICE_FINGERPRINT`.
const MODEL_MAGIC: [u8; 4] = *b"PRLM";
const MODEL_VERSION: u16 = 4;
const DEVICE_FINGERPRINT: u64 = 0;

fn write_model(agent: &Agent<'_, V>, streams: &Streams, env: &Office) -> Option<(usize, u32)> {
    let abs = agent.abstraction();
    let wire = ModelWire {
        magic: MODEL_MAGIC,
        version: MODEL_VERSION,
        domain: Domain::Office.name(),
        variant: OFFICE_UNIFORM.variant.name(),
        trial: SEED,
        episodes: agent.episodes(),
        state_space: env.observation_space(),
        action_space: env.action_space(),
        nodes: abs.tree().nodes(),
        classifiers: abs.tree().classifiers(),
        apt: abs.apts().nodes(),
        q: QValues(abs.q_values()),
        config_fingerprint: DEVICE_FINGERPRINT,
        arenas: ArenaSizes {
            nodes: Z.nodes as u64,
            classifiers: Z.classifiers as u64,
            actions: Z.actions.min(Z.q) as u64,
            memo: Z.memo as u64,
        },
        agent: agent.state(),
        streams,
        memo: &[],
    };
    let file = HostFile::create("model.bin\0")?;
    let file = postcard::serialize_with_flavor(&wire, file).ok()?;
    let mut file = postcard::serialize_with_flavor(abs.tree().rff_classifiers(), file).ok()?;
    let crc = file.crc.clone().finish();
    file.write(&crc.to_le_bytes());
    file.close()
}

fn write_policy_file(
    agent: &Agent<'_, V>,
    env: &Office,
    order: &mut [NodeId],
) -> Result<(usize, u32), &'static str> {
    let mut file = HostFile::create("policy.bin\0").ok_or("cannot create policy.bin")?;
    let settings = OFFICE_OPTIONS.settings_bytes();
    let cfg = agent.config();
    let header = BlobHeader {
        domain: Domain::Office.tag(),
        settings: &settings,
        horizon: cfg.horizon,
        sampling: cfg.sampling,
    };
    write_policy(
        agent.abstraction(),
        env.observation_space(),
        env.action_space(),
        &header,
        order,
        &mut |b| file.write(b),
    )
    .map_err(|_| "policy.bin: the learned tree cannot be written")?;
    file.close().ok_or("policy.bin: a semihosting write failed")
}

// ------------------------------------------------------------------------ timing

/// Instruction-count timing of the phases (`bench` feature; run QEMU with `-icount shift=0`).
#[cfg(feature = "bench")]
mod clock {
    use core::sync::atomic::{AtomicU32, Ordering};

    use cortex_m::peripheral::syst::SystClkSource;
    use cortex_m_rt::exception;

    static WRAPS: AtomicU32 = AtomicU32::new(0);
    const RELOAD: u32 = 0x00ff_ffff;

    #[exception]
    fn SysTick() {
        WRAPS.fetch_add(1, Ordering::Relaxed);
    }

    /// Starts SysTick at the core clock, counting down from 2²⁴ − 1 with a wrap interrupt.
    pub fn start() {
        if let Some(p) = cortex_m::Peripherals::take() {
            let mut syst = p.SYST;
            syst.set_clock_source(SystClkSource::Core);
            syst.set_reload(RELOAD);
            syst.clear_current();
            syst.enable_interrupt();
            syst.enable_counter();
        }
    }

    /// SysTick ticks since [`start`].
    pub fn now() -> u64 {
        loop {
            let w = WRAPS.load(Ordering::Relaxed);
            let cur = cortex_m::peripheral::SYST::get_current();
            if WRAPS.load(Ordering::Relaxed) == w {
                return u64::from(w) * (u64::from(RELOAD) + 1) + u64::from(RELOAD - cur);
            }
        }
    }
}

#[cfg(not(feature = "bench"))]
mod clock {
    pub fn start() {}
    pub fn now() -> u64 {
        0
    }
}

/// Ticks and counts per phase.
#[derive(Default, Clone, Copy)]
struct Phases {
    train_ticks: u64,
    train_steps: u64,
    train_decisions: u64,
    eval_ticks: u64,
    evals: u64,
    refine_ticks: u64,
    refines: u64,
}

// ------------------------------------------------------------------------ the run

/// Learns, prints the lines, writes the two files.
pub fn run() -> Result<(), &'static str> {
    hprintln!(
        "pearl-firmware learn: office uniform {}, seed {}, {} episodes, capacity nodes={} \
         actions={} memo={} traces={} candidates={}, arenas {} bytes, agent {} bytes",
        VALUE_NAME,
        SEED,
        EPISODES,
        CAPACITY.nodes,
        CAPACITY.actions,
        CAPACITY.memo,
        CAPACITY.traces,
        CAPACITY.candidates,
        ARENA_BYTES,
        core::mem::size_of::<Agent<'static, V>>()
    );
    let (storage, order) = take().ok_or("the arenas were taken twice")?;
    let mut env = Office::new(OfficeConfig::default());
    let (mut agent, mut streams) = match Agent::new_trial(
        OFFICE_UNIFORM,
        &env,
        storage,
        OFFICE_INITIAL_SPLIT,
        OFFICE_ACTION_BISECTIONS,
        SEED,
    ) {
        Ok(x) => x,
        Err(e) => {
            hprintln!("error: device learner: {}", e);
            return Err("the agent could not be built");
        }
    };
    clock::start();
    let last = Cell::new(clock::now());
    let phases = Cell::new(Phases::default());
    let summary = learn::run(
        &mut agent,
        &mut env,
        &mut streams,
        EPISODES,
        &mut |l: Line| {
            hprintln!("{}", l);
            // Printing is no phase's work.
            last.set(clock::now());
        },
        &mut |ev: &Event| {
            let now = clock::now();
            let dt = now.saturating_sub(last.get());
            last.set(now);
            let mut p = phases.get();
            match ev {
                Event::Episode(_, s) => {
                    p.train_ticks += dt;
                    p.train_steps += u64::from(s.steps);
                    p.train_decisions += u64::from(s.decisions);
                }
                Event::Eval(..) => {
                    p.eval_ticks += dt;
                    p.evals += 1;
                }
                Event::Refine(..) => {
                    p.refine_ticks += dt;
                    p.refines += 1;
                }
            }
            phases.set(p);
        },
    )
    .map_err(|_| "the environment returned a non-finite value")?;
    let _ = summary;
    let (policy_len, policy_crc) = write_policy_file(&agent, &env, order)?;
    let (model_len, model_crc) =
        write_model(&agent, &streams, &env).ok_or("model.bin: a semihosting write failed")?;
    hprintln!(
        "dump policy.bin bytes={} crc32={:08x} model.bin bytes={} crc32={:08x}",
        policy_len,
        policy_crc,
        model_len,
        model_crc
    );
    if cfg!(feature = "bench") {
        let p = phases.get();
        hprintln!(
            "bench: training {} ticks for {} steps ({} decisions); evaluation {} ticks for {} \
             evaluations; refinement {} ticks for {} refinements",
            p.train_ticks,
            p.train_steps,
            p.train_decisions,
            p.eval_ticks,
            p.evals,
            p.refine_ticks,
            p.refines
        );
    }
    Ok(())
}
