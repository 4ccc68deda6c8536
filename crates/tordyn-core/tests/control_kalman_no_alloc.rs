//! The Kalman filter's step allocates nothing (the loop calls it at up to 20 kHz): a counting
//! global allocator over 10 000 steps of the lab-rig filter. (Its own test binary: the global
//! allocator would count every other test's work too.)

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

use common::lab_rig;
use tordyn_core::control::kalman::{design, friction_intensity, KalmanFilter, NoiseModel};
use tordyn_core::control::state_space::StateSpace;
use tordyn_core::modal::reduced::ModalModel;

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
fn kalman_step_allocates_nothing() {
    let rig = lab_rig();
    let modal = ModalModel::with_modes(&rig, 6)
        .unwrap()
        .without_static_correction();
    let full = StateSpace::from_modal(&modal, &[0.2, 0.2], &[]).unwrap();
    let sys = full.vibratory().unwrap().system;
    let inputs = sys.damper_inputs();
    let outputs = vec![
        sys.output("torque-meter-I").unwrap(),
        sys.output("torque-meter-II").unwrap(),
    ];
    let period = 5e-5;
    let noise = NoiseModel {
        process: inputs
            .iter()
            .map(|&k| (k, friction_intensity(0.2, period)))
            .collect(),
        measurement_std: vec![0.05, 0.05],
    };
    let k = design(&sys, &inputs, &outputs, &noise, period).unwrap();
    let mut filter = KalmanFilter::new(&k, &vec![0.0; sys.order()]).unwrap();
    let mut y = [0.0; 2];
    let mut u = [0.0; 2];
    let mut checksum = 0.0;
    COUNTING.with(|c| c.set(true));
    for step in 0..10_000 {
        let t = step as f64 * period;
        y[0] = (340.0 * t).sin();
        y[1] = 0.5 * (700.0 * t).cos();
        u[0] = -0.1 * y[0];
        u[1] = 0.1 * y[1];
        checksum += filter.step(&y, &u).unwrap()[0];
    }
    COUNTING.with(|c| c.set(false));
    assert!(checksum.is_finite());
    assert_eq!(ALLOCATIONS.load(Ordering::Relaxed), 0);
}
