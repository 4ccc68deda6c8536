//! The steady stepping loop allocates nothing (issue 12): a counting global allocator counts
//! the heap allocations of a whole lab-rig run of N and of 2N load periods with exact Bingham
//! stick-slip (events every period), for the FEM and the modal structure, ideal drive and
//! machines in the loop. Setup, warm-up (the first factor of each ring pattern, the event
//! scratch factor) and the result are the same in both runs, so the difference is what N more
//! steady periods of stepping, event location and recording allocate: it must be zero.
//! The same for a closed-loop run (the sampled-data loop with the on-off strategy, its ring
//! observer, noise, anti-alias filters and a delay).
//! (Its own test binary: the global allocator would count every other test's work too.)

mod common;
mod loop_rig;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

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

thread_local! {
    /// Count only this thread's allocations while set (the harness has threads of its own,
    /// and runs the tests of this binary in parallel: each counts its own).
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn count_one() {
    if COUNTING.with(Cell::get) {
        ALLOCATIONS.with(|a| a.set(a.get() + 1));
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count_one();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count_one();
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
    ALLOCATIONS.with(|a| a.set(0));
    COUNTING.with(|c| c.set(true));
    let history = simulate(model, s, &excitations, &drives, &options);
    COUNTING.with(|c| c.set(false));
    let count = ALLOCATIONS.with(Cell::get);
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

/// Heap allocations of a controlled on-off run of `periods` load periods at 54.4 Hz.
fn controlled_allocations(
    model: &Model,
    s: &dyn LinearStructure,
    machines: bool,
    periods: usize,
) -> (usize, usize) {
    use tordyn_core::control::{LoopSettings, Measurement, OnOff, OnOffSettings};
    let sensors = ["torque-meter-II", "speed-damper-1", "speed-damper-2"];
    let settings = LoopSettings {
        sensors: sensors.iter().map(|s| s.to_string()).collect(),
        measurement: vec![
            Measurement {
                noise_std: 0.01,
                quantization_step: 0.001,
                anti_alias_time_constant_s: 2e-4
            };
            3
        ],
        delay_s: 2e-3,
        ..LoopSettings::default()
    };
    let mut strategy = OnOff::new(
        model,
        &settings,
        OnOffSettings {
            speed_sensors: vec!["speed-damper-1".into(), "speed-damper-2".into()],
            ..OnOffSettings::default()
        },
    )
    .unwrap();
    let (e, drives, start) = loop_rig::case(model, s, machines, 2.5, loop_rig::F1_HZ);
    let options = loop_rig::options(1e-4, periods as f64 / loop_rig::F1_HZ, start);
    ALLOCATIONS.with(|a| a.set(0));
    COUNTING.with(|c| c.set(true));
    let run = tordyn_core::integration::simulate_controlled(
        model,
        s,
        &e,
        &drives,
        &options,
        &settings,
        &mut strategy,
    );
    COUNTING.with(|c| c.set(false));
    let count = ALLOCATIONS.with(Cell::get);
    let run = run.unwrap();
    (count, run.switches.iter().sum())
}

#[test]
fn controlled_steps_allocate_nothing() {
    let rig = loop_rig::rig_with_speeds();
    let fem = FemStructure::new(&rig, &rig.mesh);
    let modal = ModalStructure::new(ModalModel::for_band(&rig, 150.0, 1.5, 12).unwrap());
    let structures: [(&str, &dyn LinearStructure); 2] = [("fem", &fem), ("modal", &modal)];
    for (name, s) in structures {
        for machines in [false, true] {
            controlled_allocations(&rig, s, machines, 2);
            // (Whole runs of 8 and 16 periods: 10 ms of steps per sample period.)
            let (short, switches_short) = controlled_allocations(&rig, s, machines, 8);
            let (long, switches_long) = controlled_allocations(&rig, s, machines, 16);
            eprintln!(
                "controlled {name}, machines {machines}: {short} allocations in 8 periods ({switches_short} switchings), {long} in 16 ({switches_long})"
            );
            assert!(
                switches_long > switches_short,
                "{name}: the strategy did not switch"
            );
            assert_eq!(
                long, short,
                "{name}, machines {machines}: the 8 extra controlled periods allocated"
            );
        }
    }
}
