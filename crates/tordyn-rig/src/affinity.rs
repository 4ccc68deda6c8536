//! Pinning a thread to one processor (`tordyn serve --cpu`, `tordyn bench serve
//! --server-cpu/--client-cpu`; docs/protocol.md "Latency"): a spinning controller and a
//! spinning client on different cores do not take turns on one, and a pinned thread keeps its
//! caches warm instead of migrating.

/// Pin the calling thread to processor `cpu` (0-based, as the kernel numbers them). An error
/// says why (no such processor in this process's set, or a platform without affinity).
pub fn pin_current_thread(cpu: usize) -> Result<(), String> {
    pin(cpu)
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

    /// The processors the calling thread may run on, as the kernel reports them.
    fn allowed() -> Vec<usize> {
        // SAFETY: as in `pin`; sched_getaffinity fills the set.
        unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            assert_eq!(
                libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set),
                0
            );
            (0..libc::CPU_SETSIZE as usize)
                .filter(|c| libc::CPU_ISSET(*c, &set))
                .collect()
        }
    }

    #[test]
    fn a_pinned_thread_runs_on_that_processor_only() {
        let first = allowed()[0];
        let got = std::thread::spawn(move || {
            pin_current_thread(first).unwrap();
            allowed()
        })
        .join()
        .unwrap();
        assert_eq!(got, vec![first]);
        let e = pin_current_thread(libc::CPU_SETSIZE as usize).unwrap_err();
        assert!(e.contains("beyond"), "{e}");
    }
}
