//! The hot path does not allocate: a counting global allocator sees zero allocations while the executor ticks every
//! shipped flight diagram (standalone, Arch 1, Arch 2, Arch 1+2) and two examples (one with an `Expr` block)
//! against the simulated Bebop where there is one (recording off, metrics on), and while a recorded log replays
//! into a controller (`--io replay:DIR`, velocity differenced from the logged pose).

use ctrlgraph::record::metrics::Metrics;
use ctrlgraph::world::{Adapter, SimBebop};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;

struct Counting;

static ALLOCS: AtomicUsize = AtomicUsize::new(0);
static ARMED: AtomicBool = AtomicBool::new(false);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if ARMED.load(Ordering::Relaxed) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        if ARMED.load(Ordering::Relaxed) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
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
    files.sort();
    for f in files {
        let loaded = ctrlgraph::load::load(&f, &[], 3).unwrap();
        let mut plan = loaded.plan;
        let sc = ctrlgraph::scenario::load("gusts_turbulence", &f).unwrap();
        let mut sim = SimBebop::bind(&plan, &sc, 3).unwrap();
        let ticks = 3000;
        let mut m = Metrics::new(&loaded.flat.metrics, &plan, ticks).unwrap();
        ALLOCS.store(0, Ordering::Relaxed);
        ARMED.store(true, Ordering::Relaxed);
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
        ARMED.store(false, Ordering::Relaxed);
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
    ARMED.store(true, Ordering::Relaxed);
    for _ in 0..ticks {
        feed.sense(&mut plan);
        plan.output_phase();
        let ok = plan.check_finite().is_ok();
        feed.act(&plan);
        plan.update_phase();
        assert!(ok);
    }
    ARMED.store(false, Ordering::Relaxed);
    std::fs::remove_dir_all(&dir).ok();
    assert_eq!(
        ALLOCS.load(Ordering::Relaxed),
        0,
        "replay allocated on the hot path"
    );
}
