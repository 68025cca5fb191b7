//! Clocks and the real-time thread: the monotonic clock, absolute-deadline sleeps with
//! `clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)`, SCHED_FIFO and `mlockall` when permitted.

use nix::sys::time::TimeSpec;
use nix::time::{ClockId, ClockNanosleepFlags, clock_gettime, clock_nanosleep};
use std::time::Duration;

/// The monotonic clock (ns since an arbitrary origin).
pub fn monotonic_ns() -> u64 {
    clock_gettime(ClockId::CLOCK_MONOTONIC)
        .map(|t| t.tv_sec() as u64 * 1_000_000_000 + t.tv_nsec() as u64)
        .unwrap_or(0)
}

/// Sleeps until `deadline_ns` on the monotonic clock (absolute; returns at once when it has
/// passed; a signal does not cut it short).
pub fn sleep_until_ns(deadline_ns: u64) {
    let ts = TimeSpec::new(
        (deadline_ns / 1_000_000_000) as i64,
        (deadline_ns % 1_000_000_000) as i64,
    );
    while let Err(nix::errno::Errno::EINTR) = clock_nanosleep(
        ClockId::CLOCK_MONOTONIC,
        ClockNanosleepFlags::TIMER_ABSTIME,
        &ts,
    ) {}
}

/// What entering real time achieved: each is `Ok` or the OS's reason it was refused.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RealtimeStatus {
    /// SCHED_FIFO at the asked priority.
    pub fifo: Result<(), String>,
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)`.
    pub memory_locked: Result<(), String>,
}

impl RealtimeStatus {
    /// Warnings for what was refused (empty when both worked).
    pub fn warnings(&self) -> Vec<String> {
        let mut w = Vec::new();
        if let Err(e) = &self.fifo {
            w.push(format!("warning: the control thread runs without SCHED_FIFO ({e}); timing will be less regular (run as root or grant CAP_SYS_NICE / rtprio)"));
        }
        if let Err(e) = &self.memory_locked {
            w.push(format!("warning: memory is not locked ({e}); page faults may delay periods (raise RLIMIT_MEMLOCK)"));
        }
        w
    }
}

/// Makes the calling thread a real-time thread: SCHED_FIFO at `priority` (1-99) and all
/// memory locked. Never fails: what the OS refused is reported.
pub fn enter_realtime(priority: u8) -> RealtimeStatus {
    use thread_priority::{
        RealtimeThreadSchedulePolicy, ThreadPriority, ThreadPriorityValue, ThreadSchedulePolicy,
        set_thread_priority_and_policy, thread_native_id,
    };
    let fifo = ThreadPriorityValue::try_from(priority.clamp(1, 99))
        .map_err(|e| e.to_string())
        .and_then(|value| {
            set_thread_priority_and_policy(
                thread_native_id(),
                ThreadPriority::Crossplatform(value),
                ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
            )
            .map_err(|e| format!("{e:?}"))
        });
    let memory_locked = nix::sys::mman::mlockall(
        nix::sys::mman::MlockAllFlags::MCL_CURRENT | nix::sys::mman::MlockAllFlags::MCL_FUTURE,
    )
    .map_err(|e| e.desc().to_string());
    RealtimeStatus {
        fifo,
        memory_locked,
    }
}

/// Periods on the monotonic clock with absolute deadlines: a late period does not shift the
/// next ones.
#[derive(Clone, Debug)]
pub struct PeriodicClock {
    next_ns: u64,
    period_ns: u64,
}

impl PeriodicClock {
    /// Ticks every `period` starting one period from now.
    pub fn new(period: Duration) -> Self {
        let period_ns = period.as_nanos().max(1) as u64;
        Self {
            next_ns: monotonic_ns() + period_ns,
            period_ns,
        }
    }

    /// Sleeps until the next deadline; returns how late the thread woke (ns) and the
    /// deadline. A deadline already past returns at once (and counts as late).
    pub fn wait(&mut self) -> (u64, u64) {
        let deadline = self.next_ns;
        sleep_until_ns(deadline);
        let now = monotonic_ns();
        self.next_ns += self.period_ns;
        // more than a whole period behind: skip the missed deadlines rather than burst
        if now > self.next_ns {
            let behind = (now - self.next_ns) / self.period_ns + 1;
            self.next_ns += behind * self.period_ns;
        }
        (now.saturating_sub(deadline), deadline)
    }
}
