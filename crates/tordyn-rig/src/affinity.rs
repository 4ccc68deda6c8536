//! Pinning a thread to one processor (`tordyn serve --cpu`, `tordyn bench serve
//! --server-cpu/--client-cpu`; docs/protocol.md "Latency"): a spinning controller and a
//! spinning client on different cores do not take turns on one, and a pinned thread keeps its
//! caches warm instead of migrating.

/// Pin the calling thread to processor `cpu` (0-based, as the kernel numbers them). An error
/// says why (no such processor in this process's set, or a platform without affinity).
pub fn pin_current_thread(cpu: usize) -> Result<(), String> {
    pin(cpu)
}

/// The processors the calling thread may run on, in increasing order, as the kernel reports
/// them (a cpuset or `taskset` may leave gaps: `{2, 3}` on a four-core machine).
pub fn allowed_processors() -> Result<Vec<usize>, String> {
    allowed()
}

/// Let the calling thread run on `cpus` again (e.g. what [`allowed_processors`] gave before a
/// [`pin_current_thread`]): threads it starts afterwards inherit that set, not the pin.
pub fn set_current_thread(cpus: &[usize]) -> Result<(), String> {
    set(cpus)
}

#[cfg(target_os = "linux")]
fn allowed() -> Result<Vec<usize>, String> {
    // SAFETY: `set` is a plain bit set; sched_getaffinity fills `size_of::<cpu_set_t>()` bytes
    // of it for pid 0, the calling thread.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) != 0 {
            return Err(format!(
                "cannot read this thread's processors: {}",
                std::io::Error::last_os_error()
            ));
        }
        Ok((0..libc::CPU_SETSIZE as usize)
            .filter(|c| libc::CPU_ISSET(*c, &set))
            .collect())
    }
}

#[cfg(target_os = "linux")]
fn set(cpus: &[usize]) -> Result<(), String> {
    // SAFETY: as in `allowed`; only indices below CPU_SETSIZE are set.
    let rc = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        for &c in cpus.iter().filter(|&&c| c < libc::CPU_SETSIZE as usize) {
            libc::CPU_SET(c, &mut set);
        }
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
    };
    if rc == 0 {
        Ok(())
    } else {
        Err(format!(
            "cannot set this thread's processors to {cpus:?}: {}",
            std::io::Error::last_os_error()
        ))
    }
}

#[cfg(not(target_os = "linux"))]
fn allowed() -> Result<Vec<usize>, String> {
    Err("thread affinity is supported on Linux only".into())
}

#[cfg(not(target_os = "linux"))]
fn set(_cpus: &[usize]) -> Result<(), String> {
    Err("thread affinity is supported on Linux only".into())
}

#[cfg(target_os = "linux")]
fn pin(cpu: usize) -> Result<(), String> {
    // CPU_SETSIZE processors fit the set; a larger index could not be named at all.
    if cpu >= libc::CPU_SETSIZE as usize {
        return Err(format!(
            "processor {cpu} is beyond the {} a CPU set can name",
            libc::CPU_SETSIZE
        ));
    }
    // SAFETY: `set` is a plain bit set the libc macros fill; sched_setaffinity reads
    // `size_of::<cpu_set_t>()` bytes of it, and pid 0 is the calling thread.
    let rc = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
    };
    if rc == 0 {
        Ok(())
    } else {
        let available = std::thread::available_parallelism().map_or(1, |n| n.get());
        Err(format!(
            "cannot pin to processor {cpu}: {} (this process may use {available} processors, \
             numbered from 0)",
            std::io::Error::last_os_error()
        ))
    }
}

#[cfg(not(target_os = "linux"))]
fn pin(cpu: usize) -> Result<(), String> {
    Err(format!(
        "cannot pin to processor {cpu}: thread affinity is supported on Linux only"
    ))
}

#[cfg(all(test, target_os = "linux"))]
mod tests {
    use super::*;

    #[test]
    fn a_pinned_thread_runs_on_that_processor_only() {
        let all = allowed_processors().unwrap();
        let first = all[0];
        let (pinned, child, restored) = std::thread::spawn(move || {
            pin_current_thread(first).unwrap();
            let pinned = allowed_processors().unwrap();
            // A thread started while pinned inherits the pin; one started after the set is
            // given back does not.
            let child = std::thread::spawn(|| allowed_processors().unwrap())
                .join()
                .unwrap();
            set_current_thread(&all).unwrap();
            let restored = std::thread::spawn(|| allowed_processors().unwrap())
                .join()
                .unwrap();
            (pinned, child, restored)
        })
        .join()
        .unwrap();
        assert_eq!(pinned, vec![first]);
        assert_eq!(child, vec![first]);
        assert_eq!(restored, allowed_processors().unwrap());
        let e = pin_current_thread(libc::CPU_SETSIZE as usize).unwrap_err();
        assert!(e.contains("beyond"), "{e}");
    }
}
