//! The steady stepping loop allocates nothing (issue 12): a counting global allocator counts
//! the heap allocations of a whole lab-rig run of N and of 2N load periods with exact Bingham
//! stick-slip (events every period), for the FEM and the modal structure, ideal drive and
//! machines in the loop. Setup, warm-up (the first factor of each ring pattern, the event
//! scratch factor) and the result are the same in both runs, so the difference is what N more
//! steady periods of stepping, event location and recording allocate: it must be zero.
//! (Its own test binary: the global allocator would count every other test's work too.)

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

use common::lab_rig;
use tordyn_core::integration::fem::FemStructure;
use tordyn_core::integration::modal::ModalStructure;
use tordyn_core::integration::steady::damper_parameters;
use tordyn_core::integration::{
    simulate, Coupling, Drive, Excitation, LinearStructure, SimOptions, Start,
};
use tordyn_core::modal::reduced::ModalModel;
use tordyn_core::signal::excitation::TimeFunction;
use tordyn_core::Model;

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    /// Count only this thread's allocations while set (the harness has threads of its own).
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

const F_HZ: f64 = 50.0;
const PER_PERIOD: usize = 128;

/// Heap allocations of one run of `periods` load periods, and its event count.
fn allocations(
    model: &Model,
    s: &dyn LinearStructure,
    machines: bool,
    periods: usize,
) -> (usize, usize) {
    let (mf, d, _) = damper_parameters(model, 1.0).unwrap();
    let harmonic = |mean_nm: f64| TimeFunction::Harmonic {
        mean_nm,
        amplitude_nm: 2.5,
        frequency_hz: F_HZ,
        phase_rad: 0.0,
    };
    let brake = model.station("brake").unwrap();
    let (excitations, drives, start) = if machines {
        let (drives, excitations) = tordyn_core::motor::model_drives(model, &[harmonic(-10.0)]);
        let drives: Vec<Drive> = drives.into_iter().map(Drive::settled).collect();
        let op = tordyn_core::motor::operating_point_on(s, &drives, &excitations).unwrap();
        let start = Start::Operating {
            speed_rad_s: op.speed_rad_s,
            frequency_hz: Some(F_HZ),
        };
        (excitations, drives, start)
    } else {
        let e = vec![Excitation {
            station: brake,
            torque: harmonic(0.0),
        }];
        (e, Vec::new(), Start::Harmonic { frequency_hz: F_HZ })
    };
    let options = SimOptions {
        steady: None,
        dt_s: 1.0 / (F_HZ * PER_PERIOD as f64),
        duration_s: periods as f64 / F_HZ,
        record_every: 1,
        start,
        friction_nm: mf,
        viscous_nms_per_rad: d,
        coupling: Coupling::Monolithic,
    };
    ALLOCATIONS.store(0, Ordering::Relaxed);
    COUNTING.with(|c| c.set(true));
    let history = simulate(model, s, &excitations, &drives, &options);
    COUNTING.with(|c| c.set(false));
    let count = ALLOCATIONS.load(Ordering::Relaxed);
    let history = history.unwrap();
    (count, history.events.len())
}

#[test]
fn steady_steps_allocate_nothing() {
    let rig = lab_rig();
    let fem = FemStructure::new(&rig, &rig.mesh);
    let modal = ModalStructure::new(ModalModel::for_band(&rig, 150.0, 1.5, 12).unwrap());
    let structures: [(&str, &dyn LinearStructure); 2] = [("fem", &fem), ("modal", &modal)];
    for (name, s) in structures {
        for machines in [false, true] {
            // A first run initializes what a process sets up once (thread pools, caches).
            allocations(&rig, s, machines, 2);
            let (short, events_short) = allocations(&rig, s, machines, 8);
            let (long, events_long) = allocations(&rig, s, machines, 16);
            eprintln!(
                "{name}, machines {machines}: {short} allocations in 8 periods ({events_short} events), {long} in 16 ({events_long} events)"
            );
            // The extra periods must locate events too, or the check would miss their path.
            assert!(
                events_long > events_short,
                "{name}: no events in the extra periods"
            );
            assert_eq!(
                long, short,
                "{name}, machines {machines}: the 8 extra steady periods allocated"
            );
        }
    }
}
