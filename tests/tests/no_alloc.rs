//! The hot path does not allocate: a counting global allocator sees zero allocations while the executor ticks every
//! shipped flight diagram (standalone, Arch 1, Arch 2, Arch 1+2) and two examples (one with an `Expr` block)
//! against the simulated Bebop where there is one (recording off, metrics on), and while a recorded log replays
//! into a controller (`--io replay:DIR`, velocity differenced from the logged pose).

// A counting global allocator is unsafe to implement.
#![allow(unsafe_code)]

use ctrlgraph::record::metrics::Metrics;
use ctrlgraph::world::{Adapter, SimBebop};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;

struct Counting;

static ALLOCS: AtomicUsize = AtomicUsize::new(0);
static ARMED: AtomicBool = AtomicBool::new(false);

thread_local! {
    /// Counting is for the test's own thread: the harness allocates on its thread whenever a test starts or ends,
    /// which may fall inside another test's armed window.
    static COUNTED: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Arms (or disarms) the counter for allocations made on this thread.
fn arm(on: bool) {
    COUNTED.with(|c| c.set(on));
    ARMED.store(on, Ordering::Relaxed);
}

fn counted() -> bool {
    ARMED.load(Ordering::Relaxed) && COUNTED.with(|c| c.get())
}

// SAFETY: every call is forwarded unchanged to the system allocator, which upholds GlobalAlloc's contract.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if counted() {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: the caller's layout and pointer are passed through as GlobalAlloc received them.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: the caller's layout and pointer are passed through as GlobalAlloc received them.
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        if counted() {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: the caller's layout and pointer are passed through as GlobalAlloc received them.
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static A: Counting = Counting;

/// The counter is global: one test counts at a time.
static SERIAL: Mutex<()> = Mutex::new(());

#[test]
fn ticking_allocates_nothing() {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    // Every shipped flight diagram: the standalone controllers and all three architectures (the DNN diagrams run
    // their networks on the Onnx block's dense path, which allocates nothing either).
    let mut files: Vec<_> = ["standalone", "arch1", "arch2", "arch12"]
        .iter()
        .flat_map(|d| std::fs::read_dir(root.join("graphs").join(d)).unwrap())
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "ron"))
        .collect();
    files.push(root.join("graphs/examples/mass_spring_pid.ron"));
    // The `Expr` block runs its compiled expressions on a stack sized at load.
    files.push(root.join("graphs/examples/expr_pd.ron"));
    // The `Fmu` block (co-simulation, and model exchange with events): nothing on the Rust side (what the FMU's C
    // code allocates with malloc is not counted).
    ctrlgraph_tests::ensure_test_fmus();
    files.extend(
        ["msd_pid_cs", "bouncing_ball_me", "van_der_pol_me"]
            .map(|n| root.join(format!("graphs/fmi/{n}.ron"))),
    );
    files.sort();
    for f in files {
        let loaded = ctrlgraph::load::load(&f, &[], 3).unwrap();
        let mut plan = loaded.plan;
        let sc = ctrlgraph::scenario::load("gusts_turbulence", &f).unwrap();
        let mut sim = SimBebop::bind(&plan, &sc, 3).unwrap();
        let ticks = 3000;
        let mut m = Metrics::new(&loaded.flat.metrics, &plan, ticks).unwrap();
        ALLOCS.store(0, Ordering::Relaxed);
        arm(true);
        for _ in 0..ticks {
            if let Some(s) = sim.as_mut() {
                s.sense(&mut plan);
            }
            plan.output_phase();
            let ok = plan.check_finite().is_ok();
            m.record(&plan);
            if let Some(s) = sim.as_mut() {
                s.act(&plan);
            }
            plan.update_phase();
            assert!(ok);
        }
        arm(false);
        assert_eq!(
            ALLOCS.load(Ordering::Relaxed),
            0,
            "{} allocated on the hot path",
            f.display()
        );
    }
}

#[test]
fn replaying_a_log_allocates_nothing() {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let f = root.join("graphs/standalone/pid.ron");
    let mut plan = ctrlgraph::load::load(&f, &[], 3).unwrap().plan;
    // A pose-only log (as a tracker records it), so the feed also differences the velocity each tick.
    let ticks = 3000;
    let dir = std::env::temp_dir().join(format!("cg-noalloc-replay-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let log = dir.join("log.csv");
    let mut text = String::from("t,drone.pose[0],drone.pose[1],drone.pose[2],drone.pose[3]\n");
    for k in 0..ticks {
        let t = k as f64 * plan.period();
        text.push_str(&format!(
            "{t},{},{},1,{}\n",
            0.3 * (0.5 * t).cos(),
            0.3 * (0.5 * t).sin(),
            0.5 * t
        ));
    }
    std::fs::write(&log, text).unwrap();
    let (mut feed, _) = ctrlgraph::world::replay::LogFeed::bind(&plan, &log).unwrap();
    ALLOCS.store(0, Ordering::Relaxed);
    arm(true);
    for _ in 0..ticks {
        feed.sense(&mut plan);
        plan.output_phase();
        let ok = plan.check_finite().is_ok();
        feed.act(&plan);
        plan.update_phase();
        assert!(ok);
    }
    arm(false);
    std::fs::remove_dir_all(&dir).ok();
    assert_eq!(
        ALLOCS.load(Ordering::Relaxed),
        0,
        "replay allocated on the hot path"
    );
}

/// A diagram with continuous blocks, run under both solvers with events located: `Integrator` (reaching its
/// limit), `StateSpace`, `Expr` evaluated at every solver stage and a `Step` edge inside a tick; and the
/// continuous-plant peer loops of graphs/bench. The solver's state, stage and surface vectors are sized at plan
/// time, so no tick allocates.
#[test]
fn continuous_solvers_allocate_nothing() {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let blocks = r#""s": Step(time: 0.0137, before: 0.0, after: 1.0),
        "sys": StateSpace(a: [[0.0, 1.0], [-4.0, -0.4]], b: [[0.0], [1.0]], c: [[1.0, 0.0]]),
        "f": Expr(inputs: {"y": 1, "u": 1}, outputs: {"d": "u - 0.5*sin(y)"}),
        "i": Integrator(upper: 0.05)"#;
    let wires = r#"("s.y", "f.u"), ("sys.y", "f.y"), ("f.d", "i.u"), ("i.y", "sys.u")"#;
    let mut plans = Vec::new();
    for solver in ["Rk4(step: 0.001)", "Dopri5(rtol: 1e-8, atol: 1e-10)"] {
        let text = format!(
            "Diagram(name: \"c\", period: 0.01, blocks: {{ {blocks} }}, wires: [{wires}], solver: {solver})"
        );
        let p = ctrlgraph_core::load_plan_str(
            std::path::Path::new("no-alloc-continuous.ron"),
            &text,
            &ctrlgraph_blocks::registry(),
            &ctrlgraph_core::Overrides::default(),
            0,
        )
        .unwrap_or_else(|d| panic!("{}", d.render(false)));
        plans.push((solver.to_string(), p, true));
    }
    for f in [
        "graphs/bench/lqr_cont.ron",
        "graphs/bench/lqr_cont_dopri.ron",
    ] {
        let p = ctrlgraph::load::load(&root.join(f), &[], 3).unwrap().plan;
        plans.push((f.to_string(), p, false));
    }
    for (name, mut plan, has_events) in plans {
        let ticks = 3000;
        ALLOCS.store(0, Ordering::Relaxed);
        arm(true);
        for _ in 0..ticks {
            plan.output_phase();
            let ok = plan.check_finite().is_ok();
            plan.update_phase();
            assert!(ok);
        }
        arm(false);
        let stats = plan.solver_stats().expect("a continuous plan");
        assert_eq!(
            ALLOCS.load(Ordering::Relaxed),
            0,
            "{name} allocated on the hot path ({stats:?})"
        );
        // The step edge and the integrator's limit were located, so the event path ran too.
        if has_events {
            assert!(stats.events >= 2, "{name}: {stats:?}");
        }
        assert!(stats.steps >= ticks, "{name}: {stats:?}");
    }
}
