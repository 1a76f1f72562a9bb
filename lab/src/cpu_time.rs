//! CPU clocks of this process: the calling thread's (`CLOCK_THREAD_CPUTIME_ID`, the fairer figure
//! of a benchmark on a shared, noisy machine, since it leaves out time spent waiting for a core)
//! and the whole process's, every thread summed (`CLOCK_PROCESS_CPUTIME_ID`: what `cursus
//! experiment` reports as the CPU-seconds it used, its local evaluation threads included).

use std::time::Duration;

/// CPU time the calling thread has used so far; `None` if the OS refuses the clock.
pub fn thread_cpu_time() -> Option<Duration> {
    cpu_clock(libc::CLOCK_THREAD_CPUTIME_ID)
}

/// CPU time all threads of this process have used so far; `None` if the OS refuses the clock.
pub fn process_cpu_time() -> Option<Duration> {
    cpu_clock(libc::CLOCK_PROCESS_CPUTIME_ID)
}

#[allow(unsafe_code)] // one libc call, SAFETY note inside
fn cpu_clock(clock: libc::clockid_t) -> Option<Duration> {
    let mut now = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `now` is a valid, writable timespec; the call only writes to it.
    let status = unsafe { libc::clock_gettime(clock, &mut now) };
    (status == 0).then(|| Duration::new(now.tv_sec as u64, now.tv_nsec as u32))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_process_clock_counts_every_threads_work() {
        let before = process_cpu_time().expect("Linux has CLOCK_PROCESS_CPUTIME_ID");
        let spin = || {
            let start = thread_cpu_time().expect("Linux has CLOCK_THREAD_CPUTIME_ID");
            let mut x = 0u64;
            while thread_cpu_time().unwrap() - start < Duration::from_millis(50) {
                x = x.wrapping_mul(31).wrapping_add(7);
            }
            std::hint::black_box(x);
        };
        std::thread::scope(|scope| {
            scope.spawn(spin);
            scope.spawn(spin);
        });
        let used = process_cpu_time().unwrap() - before;
        assert!(
            used >= Duration::from_millis(100),
            "two threads of 50 ms each: {used:?}"
        );
    }
}
