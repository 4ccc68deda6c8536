//! The scheduled strategy's run-time calls allocate nothing (the loop makes them at up to
//! 20 kHz): the frequency estimator's `update` and the map's `current_at`, under a counting
//! global allocator. (Its own test binary: the allocator would count other tests' work too.)

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

use common::lab_rig;
use tordyn_core::control::schedule::{optimum_map, MapProblem};
use tordyn_core::frequency_response::{evaluator, Path};
use tordyn_core::signal::frequency_estimator::{EstimatorSettings, FrequencyEstimator};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.with(Cell::get) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if COUNTING.with(Cell::get) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn estimator_update_and_current_at_allocate_nothing() {
    let rig = lab_rig();
    let frf = evaluator(&rig, Path::Exact, 150.0).unwrap();
    let problem = MapProblem {
        input: rig.station("brake").unwrap(),
        sensor: (
            "torque-meter-I".into(),
            rig.sensor("torque-meter-I").unwrap().kind,
        ),
        frequency_hz: (0..=60).map(|k| 40.0 + 0.5 * k as f64).collect(),
        per_damper: false,
    };
    let map = optimum_map(&rig, frf.as_ref(), &problem).unwrap();
    let mut e = FrequencyEstimator::new(EstimatorSettings::new(2e-4, (40.0, 70.0))).unwrap();
    let mut currents = [0.0; 2];
    let mut used = 0.0;
    COUNTING.with(|c| c.set(true));
    for k in 0..20_000 {
        let t = k as f64 * 2e-4;
        let f = e.update(10.0 + 2.5 * (std::f64::consts::TAU * (45.0 * t + 2.0 * t * t)).sin());
        if e.locked() {
            map.currents_at(f, &mut currents);
            used += currents[0] + map.current_at(1, f);
        }
    }
    COUNTING.with(|c| c.set(false));
    assert!(used > 0.0, "the map was never read");
    assert_eq!(ALLOCATIONS.load(Ordering::Relaxed), 0);
}
