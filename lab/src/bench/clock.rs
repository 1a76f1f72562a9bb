//! The two clocks of the benchmarks: wall time, and the CPU time of the calling thread
//! (`clock_gettime(CLOCK_THREAD_CPUTIME_ID)`), which is the fairer figure on a shared, noisy
//! machine because it leaves out the time the thread spent waiting for a core.

use std::time::{Duration, Instant};

use crate::cpu_time::thread_cpu_time;

/// Wall and thread CPU time elapsed since [`Stopwatch::start`].
#[derive(Debug, Clone, Copy)]
pub struct Stopwatch {
    wall_start: Instant,
    cpu_start: Option<Duration>,
}

impl Stopwatch {
    /// Starts both clocks.
    pub fn start() -> Self {
        Self {
            cpu_start: thread_cpu_time(),
            wall_start: Instant::now(),
        }
    }

    /// Wall time since the start.
    pub fn wall(&self) -> Duration {
        self.wall_start.elapsed()
    }

    /// Thread CPU time since the start (`None` if the clock is unavailable).
    pub fn cpu(&self) -> Option<Duration> {
        Some(thread_cpu_time()?.saturating_sub(self.cpu_start?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thread_cpu_time_advances_with_work_but_not_with_sleep() {
        // Busy until the thread has run 5 ms, however loaded the machine is (a fixed wall-clock
        // loop got < 5 ms of CPU at a load average of 14); a clock that never advances fails
        // after 20 s of wall time.
        let stopwatch = Stopwatch::start();
        let mut accumulator = 0u64;
        let busy = loop {
            for _ in 0..10_000 {
                accumulator = accumulator
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1);
            }
            let busy = stopwatch.cpu().expect("Linux has CLOCK_THREAD_CPUTIME_ID");
            if busy >= Duration::from_millis(5) || stopwatch.wall() > Duration::from_secs(20) {
                break busy;
            }
        };
        std::hint::black_box(accumulator);
        assert!(busy >= Duration::from_millis(5), "{busy:?}");

        let sleeping = Stopwatch::start();
        std::thread::sleep(Duration::from_millis(30));
        let slept = sleeping.cpu().unwrap();
        assert!(slept < Duration::from_millis(10), "{slept:?}");
        assert!(sleeping.wall() >= Duration::from_millis(30));
    }
}
