//! `pearl map` and `pearl tree` on a tiny run made here (Office, uniform, 2 trials × 200
//! episodes).
//!
//! The map's region count is checked against an independent computation from `model.bin`:
//! walk the learner's SPA-CAT (not the exported policy) to get every leaf's box, and count the
//! leaves whose box holds the slice's flag values (the position plane is the whole space, so
//! every such leaf meets the slice). Beyond the count, the partition itself is compared: on the
//! same grid, two cells share a policy leaf exactly when they share a model leaf, and each
//! region's greedy label and parameter box are those of the model leaf's first-maximum Q
//! abstract action.

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};

use pearl_core::policy::{Arith, Policy};
use pearl_core::space::VarKind;
use pearl_core::tree::Node;
use pearl_host::cli::MapArgs;
use pearl_host::config::{Domain, Override, Variant};
use pearl_host::map;
use pearl_host::model::ModelDump;
use pearl_host::output;
use pearl_host::presets::{self, Family};
use pearl_host::runner::{self, Plan};
use pearl_host::tree_dot::{self, DotOptions};
use pearl_host::trial::{self, MODEL_FILE, POLICY_FILE};

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("map-{name}"));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

fn tiny_run(name: &str) -> PathBuf {
    let dir = scratch(name);
    let cfg = presets::find(Family::PaperTables, Domain::Office, Variant::Uniform)
        .expect("preset")
        .resolve(&[Override::from_set("episodes=200").expect("set")])
        .expect("valid");
    let run = dir.join("run");
    let plan = Plan {
        out: run.clone(),
        first_trial: 0,
        trials: 2,
        threads: 2,
        resume: false,
        command: "pearl train (map test)".into(),
        progress: false,
        log_every: std::time::Duration::from_secs(60),
    };
    runner::run(&cfg, &plan, trial::run_trial).unwrap_or_else(|e| panic!("{e}"));
    run
}

fn model(run: &Path, k: u64) -> ModelDump {
    let bytes = fs::read(output::trial_dir(run, k).join(MODEL_FILE)).expect("model.bin");
    ModelDump::from_bytes(&bytes).expect("model")
}

/// Per model node, its box `(lo, hi, closed)` per variable: the test's own top-down walk.
type Bx = (Vec<f32>, Vec<f32>, Vec<bool>);

fn model_boxes(m: &ModelDump) -> BTreeMap<usize, Bx> {
    let vars = m.state_space.vars();
    let root: Bx = (
        vars.iter().map(|v| v.low as f32).collect(),
        vars.iter().map(|v| v.high as f32).collect(),
        vec![true; vars.len()],
    );
    let mut out = BTreeMap::new();
    let mut todo = vec![(0usize, root)];
    while let Some((id, b)) = todo.pop() {
        match m.nodes[id] {
            Node::Axis {
                first_child,
                n_vars,
                vars,
                mids,
                ..
            } => {
                for c in 0..(1usize << n_vars) {
                    let mut cb = b.clone();
                    for i in 0..usize::from(n_vars) {
                        let v = usize::from(vars[i]);
                        if c >> i & 1 == 1 {
                            cb.0[v] = mids[i];
                        } else {
                            cb.1[v] = mids[i];
                            cb.2[v] = false;
                        }
                    }
                    todo.push((first_child.index() + c, cb));
                }
            }
            Node::Leaf { .. } => {}
            ref other => panic!("this test covers axis splits only, found {other:?}"),
        }
        out.insert(id, b);
    }
    out
}

fn holds(b: &Bx, v: usize, x: f32) -> bool {
    x >= b.0[v] && (x < b.1[v] || (b.2[v] && x <= b.1[v]))
}

/// The model leaf of `s` by the test's own walk (values rounded to f32, as the learner).
fn model_leaf(m: &ModelDump, s: &[f64]) -> usize {
    let x: Vec<f32> = s.iter().map(|&v| v as f32).collect();
    let mut id = 0;
    loop {
        match m.nodes[id] {
            Node::Axis {
                first_child,
                n_vars,
                vars,
                mids,
                ..
            } => {
                let mut c = 0;
                for i in 0..usize::from(n_vars) {
                    if x[usize::from(vars[i])] >= mids[i] {
                        c |= 1 << i;
                    }
                }
                id = first_child.index() + c;
            }
            Node::Leaf { .. } => return id,
            ref other => panic!("unexpected node {other:?}"),
        }
    }
}

fn map_args(run: &Path, k: u64, flags: &[f64], out: &Path) -> MapArgs {
    MapArgs {
        run: run.to_path_buf(),
        trial: k,
        out: out.to_path_buf(),
        flags: flags.to_vec(),
        city: 0,
        velocity: vec![0.0, 0.0],
        grid: 400,
    }
}

#[test]
fn map_regions_are_the_model_leaves_of_the_slice() {
    let run = tiny_run("regions");
    for k in 0..2u64 {
        let m = model(&run, k);
        let boxes = model_boxes(&m);
        let bytes = fs::read(output::trial_dir(&run, k).join(POLICY_FILE)).expect("policy.bin");
        let policy = Policy::from_bytes(&bytes).expect("policy");
        let leaves: Vec<usize> = (0..m.nodes.len())
            .filter(|&i| m.nodes[i].is_leaf())
            .collect();
        assert_eq!(policy.num_leaves(), leaves.len());
        for flags in [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]] {
            let out = run.join(format!("map_{k}_{}{}.png", flags[0], flags[1]));
            let r =
                map::draw_map(&map_args(&run, k, &flags, &out)).unwrap_or_else(|e| panic!("{e}"));
            // Expected: model leaves whose box holds the flag values (variables 2 and 3).
            let expected: Vec<usize> = leaves
                .iter()
                .copied()
                .filter(|l| {
                    let b = &boxes[l];
                    holds(b, 2, flags[0] as f32) && holds(b, 3, flags[1] as f32)
                })
                .collect();
            assert_eq!(
                r.regions,
                expected.len(),
                "trial {k}, flags {flags:?}: regions on the grid vs model leaves of the slice"
            );
            assert_eq!(r.total_leaves, leaves.len());
            assert!(map::is_png(&r.path), "{}", r.path.display());
            assert!(fs::metadata(&r.path).expect("png").len() > 20_000);

            // The partition, cell by cell: policy leaf ↔ model leaf is a bijection, and each
            // region's greedy action is the model leaf's first-maximum abstract action.
            let g = 100;
            let mut p2m: BTreeMap<usize, usize> = BTreeMap::new();
            let mut m2p: BTreeMap<usize, usize> = BTreeMap::new();
            for j in 0..g {
                for i in 0..g {
                    let s = [
                        (i as f64 + 0.5) / g as f64,
                        (j as f64 + 0.5) / g as f64,
                        flags[0],
                        flags[1],
                    ];
                    let p = policy.leaf_of(&s, Arith::F32);
                    let ml = model_leaf(&m, &s);
                    assert!(expected.contains(&ml));
                    assert_eq!(*p2m.entry(p).or_insert(ml), ml, "cell {i},{j}");
                    assert_eq!(*m2p.entry(ml).or_insert(p), p, "cell {i},{j}");
                }
            }
            for (&p, &ml) in &p2m {
                let la = policy.leaf_action(p).expect("a leaf");
                let a = tree_dot::greedy_action(&m, ml).expect("greedy");
                // First maximum of Q, computed here from the raw arrays.
                let acts = tree_dot::leaf_actions(&m, ml);
                let qmax = acts
                    .iter()
                    .map(|&x| m.q[x])
                    .fold(f32::NEG_INFINITY, f32::max);
                assert_eq!(acts.iter().find(|&&x| m.q[x] == qmax), Some(&a));
                assert_eq!(la.label, m.apt[a].label());
                let v = tree_dot::apt_view(&m.apt[a]).expect("view");
                assert_eq!((la.lo[0], la.hi[0]), (v.lo[0], v.hi[0]));
            }
        }
    }
    let _ = fs::remove_dir_all(run.parent().expect("dir"));
}

#[test]
fn map_refuses_bad_slices() {
    let run = tiny_run("bad");
    let out = run.join("x.png");
    let e = map::draw_map(&map_args(&run, 0, &[0.5, 0.0], &out)).expect_err("0.5 is no flag");
    assert!(e.to_string().contains("flag"), "{e}");
    let e = map::draw_map(&map_args(&run, 0, &[0.0], &out)).expect_err("two flags");
    assert!(e.to_string().contains("two flags"), "{e}");
    let _ = fs::remove_dir_all(run.parent().expect("dir"));
}

#[test]
fn tree_names_every_leaf_and_every_abstract_action() {
    let run = tiny_run("tree");
    let m = model(&run, 0);
    let dot = tree_dot::to_dot(&m, &DotOptions::default());
    assert!(dot.text.starts_with("digraph") && dot.text.trim_end().ends_with('}'));
    assert!(!dot.cut);
    let leaves: Vec<usize> = (0..m.nodes.len())
        .filter(|&i| m.nodes[i].is_leaf())
        .collect();
    assert_eq!(dot.leaves, leaves.len());
    let mut n_actions = 0usize;
    for &l in &leaves {
        assert!(
            dot.text.contains(&format!("n{l} [shape=ellipse"))
                && dot.text.contains(&format!("label=\"leaf {l}\\n")),
            "leaf {l} missing"
        );
        let Node::Leaf { data, .. } = m.nodes[l] else {
            unreachable!()
        };
        n_actions += data.actions as usize;
        // Every APT node of this leaf (the leaf's count of APT nodes) is in the graph.
        let apt_nodes = (0..m.apt.len())
            .filter(|&a| m.apt[a].is_used() && m.apt[a].owner().index() == l)
            .collect::<Vec<_>>();
        assert_eq!(apt_nodes.len(), data.apt_nodes as usize);
        for a in apt_nodes {
            assert!(
                dot.text.contains(&format!("  a{a} [")),
                "APT node {a} of leaf {l} missing"
            );
            if m.apt[a].is_leaf() {
                let line = dot
                    .text
                    .lines()
                    .find(|x| x.starts_with(&format!("  a{a} [")))
                    .expect("line");
                assert!(line.contains(&format!("Q = {:.3}", m.q[a])), "{line}");
            }
        }
    }
    assert_eq!(dot.shown_actions, n_actions);
    // One greedy abstract action highlighted per leaf.
    assert_eq!(dot.text.matches("#f4c542").count(), leaves.len());
    // Every state variable that is cut shows up with its name.
    assert!(dot.text.contains("s0 ≥") && dot.text.contains("coffee ≥"));

    // --max-leaves keeps the first leaves by id and says it cut.
    let cut = tree_dot::to_dot(
        &m,
        &DotOptions {
            max_leaves: Some(3),
            max_depth: None,
            greedy_tried: None,
        },
    );
    assert!(cut.cut && cut.text.contains("cut: 3 of"));
    assert_eq!(cut.shown_leaves, 3);
    assert_eq!(cut.text.matches("[shape=ellipse").count(), 3);
    for &l in &leaves[..3] {
        assert!(cut.text.contains(&format!("label=\"leaf {l}\\n")));
    }
    assert!(!cut.text.contains(&format!("label=\"leaf {}\\n", leaves[3])));
    let _ = fs::remove_dir_all(run.parent().expect("dir"));
}

/// Where the greedy policy plays other values than Q (averages, an incumbent), every abstract
/// action shows its greedy value beside Q, and the highlighted action is their arg-max.
#[test]
fn tree_shows_the_greedy_values_where_they_are_not_q() {
    let run = tiny_run("tree-greedy-values");
    let mut m = model(&run, 0);
    let plain = tree_dot::to_dot(&m, &DotOptions::default());
    assert!(!plain.text.contains("greedy value"));
    // Values that reverse Q's order: the highlighted action must follow them.
    m.q_average = m.q.iter().map(|q| -q).collect();
    for guard in [false, true] {
        if guard {
            m.q_guard = m.q_average.clone();
            m.q_average.clear();
            m.agent.guard_set = true;
        }
        assert!(
            m.greedy_is_not_q()
                && m.greedy_values() == &m.q.iter().map(|q| -q).collect::<Vec<_>>()[..]
        );
        let dot = tree_dot::to_dot(&m, &DotOptions::default());
        let mut differ = 0;
        for l in (0..m.nodes.len()).filter(|&i| m.nodes[i].is_leaf()) {
            let acts = tree_dot::leaf_actions(&m, l);
            let best = acts
                .iter()
                .map(|&a| -m.q[a])
                .fold(f32::NEG_INFINITY, f32::max);
            let first = acts
                .iter()
                .copied()
                .find(|&a| -m.q[a] == best)
                .expect("an action");
            let q_best = acts
                .iter()
                .map(|&a| m.q[a])
                .fold(f32::NEG_INFINITY, f32::max);
            // Leaves where Q's own first arg-max is another action than the greedy values'.
            differ += usize::from(acts.iter().copied().find(|&a| m.q[a] == q_best) != Some(first));
            for &a in &acts {
                let line = dot
                    .text
                    .lines()
                    .find(|x| x.starts_with(&format!("  a{a} [")))
                    .expect("line");
                assert!(
                    line.contains(&format!("greedy value = {:.3}", -m.q[a])),
                    "{line}"
                );
                assert_eq!(
                    line.contains("#f4c542"),
                    a == first,
                    "guard {guard}: {line}"
                );
            }
        }
        assert!(differ > 0);
    }
    let _ = fs::remove_dir_all(run.parent().expect("dir"));
}

#[test]
fn tree_highlights_the_tried_arg_max_when_the_run_skips_untried_actions() {
    let run = tiny_run("tree-tried");
    let m = model(&run, 0);
    let leaves: Vec<usize> = (0..m.nodes.len())
        .filter(|&i| m.nodes[i].is_leaf())
        .collect();
    let mut differ = 0;
    for &l in &leaves {
        let acts = tree_dot::leaf_actions(&m, l);
        let plain = tree_dot::greedy_action(&m, l).expect("a leaf has actions");
        // Every action is tried after 200 Office episodes, so the test takes the plain
        // arg-max's own Q as the "untried" value: the rule must then skip it (and its ties).
        for u in [m.q[plain], f32::NAN] {
            let tried = tree_dot::greedy_tried_action(&m, l, u);
            // The first maximum over the actions whose Q is not u, from the raw arrays; the
            // plain arg-max when there is none.
            let rest: Vec<usize> = acts.iter().copied().filter(|&a| m.q[a] != u).collect();
            let expect = if rest.is_empty() {
                Some(plain)
            } else {
                let best = rest
                    .iter()
                    .map(|&a| m.q[a])
                    .fold(f32::NEG_INFINITY, f32::max);
                rest.iter().copied().find(|&a| m.q[a] == best)
            };
            assert_eq!(tried, expect, "leaf {l}, untried {u}");
        }
        let Some(tried) = tree_dot::greedy_tried_action(&m, l, m.q[plain]) else {
            continue;
        };
        if tried == plain {
            continue; // every action of the leaf has the same Q
        }
        differ += 1;
        // The picture highlights the rule it is given, in this leaf.
        for (opt, a) in [(None, plain), (Some(m.q[plain]), tried)] {
            let dot = tree_dot::to_dot(
                &m,
                &DotOptions {
                    greedy_tried: opt,
                    ..DotOptions::default()
                },
            );
            let line = dot
                .text
                .lines()
                .find(|x| x.trim_start().starts_with(&format!("a{a} [")))
                .expect("the action's node");
            assert!(line.contains("#f4c542"), "{opt:?}: {line}");
        }
    }
    assert!(differ > 0, "no leaf with two distinct Q values");

    // `pearl tree` takes the rule from the run's config.toml: off by default, and not written.
    let cfg = fs::read_to_string(run.join("config.toml")).expect("config");
    assert!(!cfg.contains("greedy_tried"), "{cfg}");
    let _ = fs::remove_dir_all(run.parent().expect("dir"));
}

#[test]
fn variable_kinds_of_office_are_what_the_map_assumes() {
    // The map's slice puts the flags at variables 2 and 3 and the plane at 0 and 1.
    let run = tiny_run("kinds");
    let m = model(&run, 0);
    let k: Vec<VarKind> = m.state_space.vars().iter().map(|v| v.kind).collect();
    assert!(matches!(k[0], VarKind::Continuous) && matches!(k[1], VarKind::Continuous));
    assert!(!matches!(k[2], VarKind::Continuous) && !matches!(k[3], VarKind::Continuous));
    let _ = fs::remove_dir_all(run.parent().expect("dir"));
}

#[test]
fn office_and_transport_labels_arrows_and_moves_agree() {
    use envs::any::{AnyEnv, Domain as EnvDomain, DomainOptions};
    use pearl_core::env::Env;
    use pearl_core::rng::Pcg32;
    use pearl_core::space::Action;
    let opts = DomainOptions {
        noise: false,
        ..DomainOptions::default()
    };
    for domain in [EnvDomain::Office, EnvDomain::Transport] {
        for label in 0..4u8 {
            let mut env = AnyEnv::new(domain, &opts).expect("domain");
            let mut rng = Pcg32::new(1, 0);
            let spec = env.action_space().get(label).expect("move").params[0];
            // The interval's far end from zero: the direction the arrow points.
            let d = if spec.high <= 0.0 {
                spec.low
            } else {
                spec.high
            };
            let mut a = Action::new(label);
            a.params[0] = d;
            // The first start on a grid from which the move is not blocked by a wall.
            let moved = (1..10)
                .flat_map(|i| (1..10).map(move |j| [0.1 * f64::from(i), 0.1 * f64::from(j)]))
                .find_map(|[x, y]| {
                    let before = env.reset_from(&[x, y, 0.0, 0.0], &mut rng).ok()?;
                    let after = env.step(&a, &mut rng).obs;
                    let moved = (after[0] - before[0], after[1] - before[1]);
                    (moved != (0.0, 0.0)).then_some(moved)
                })
                .expect("some start lets the move through");
            // What the arrow shows: the label's axis with the interval's sign, in map
            // coordinates (s0 right, s1 down).
            let (ux, uy) = map::move_axis(domain, label).expect("a move has an axis");
            let arrow = (ux * d.signum(), uy * d.signum());
            assert!(
                moved.0 * arrow.0 > 0.0 || moved.1 * arrow.1 > 0.0,
                "{domain} label {label}: moved {moved:?}, arrow {arrow:?}"
            );
            let name = match arrow {
                (x, _) if x < 0.0 => "left",
                (x, _) if x > 0.0 => "right",
                (_, y) if y < 0.0 => "up",
                _ => "down",
            };
            assert_eq!(
                domain.map_action_name(label),
                name,
                "{domain} label {label}"
            );
            let legend = map::legend_label(domain, label);
            assert!(
                legend.starts_with(&format!("{label}: {name} (ref. \"")),
                "{domain} label {label}: {legend}"
            );
        }
    }
    // Actions without a direction keep their own name and draw no arrow.
    assert_eq!(map::legend_label(EnvDomain::Transport, 4), "4: fly");
    assert!(map::move_axis(EnvDomain::Transport, 4).is_none());
}
