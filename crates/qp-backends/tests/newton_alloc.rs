//! `solve()` of both Newton backends allocates nothing after setup: a
//! counting global allocator over repeated update → solve cycles, on the
//! dense and on the sparse KKT path. One test in this file, since the
//! allocator is global.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

use qp_backends::backends::newton::{
    KktMethod, NewtonBackend, NewtonPdBackend, NewtonPdSettings, NewtonSettings,
};
use qp_backends::io::qp_from_json_str;
use qp_backends::{QpSolver, Status};

struct Counting;

static ALLOCS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    /// Counting is per thread: the test harness's own threads may allocate
    /// at any time.
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

fn counting() -> bool {
    COUNTING.try_with(|c| c.get()).unwrap_or(false)
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if counting() {
            ALLOCS.fetch_add(1, Ordering::SeqCst);
        }
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if counting() {
            ALLOCS.fetch_add(1, Ordering::SeqCst);
        }
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn counted<T>(f: impl FnOnce() -> T) -> (T, usize) {
    ALLOCS.store(0, Ordering::SeqCst);
    COUNTING.with(|c| c.set(true));
    let out = f();
    COUNTING.with(|c| c.set(false));
    (out, ALLOCS.load(Ordering::SeqCst))
}

#[test]
fn solve_allocates_nothing_after_setup() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/maros");
    for name in ["HS118", "CVXQP1_S", "DUALC1"] {
        let text = std::fs::read_to_string(dir.join(format!("{name}.json"))).expect("read");
        let qp = qp_from_json_str(&text).expect("qp");
        let mut solvers: Vec<(String, Box<dyn QpSolver>)> = Vec::new();
        for kkt in [KktMethod::Dense, KktMethod::Sparse] {
            let pd = NewtonPdBackend::setup(
                &qp,
                NewtonPdSettings {
                    kkt: Some(kkt),
                    ..Default::default()
                },
            )
            .expect("setup");
            let b = NewtonBackend::setup(
                &qp,
                NewtonSettings {
                    kkt: Some(kkt),
                    ..Default::default()
                },
            )
            .expect("setup");
            solvers.push((format!("{name} newton-pd {kkt:?}"), Box::new(pd)));
            solvers.push((format!("{name} newton {kkt:?}"), Box::new(b)));
        }
        let mut q = qp.q().to_vec();
        for (label, s) in solvers.iter_mut() {
            for step in 0..3 {
                q[0] = qp.q()[0] + 0.01 * step as f64;
                let (r, allocs) = counted(|| {
                    s.update_q(&q).expect("update");
                    s.update_bounds(qp.l(), qp.u()).expect("bounds");
                    s.solve().expect("solve")
                });
                assert_eq!(r.status, Status::Solved, "{label}");
                assert_eq!(allocs, 0, "{label}: step {step} allocated {allocs} times");
            }
        }
    }
}
