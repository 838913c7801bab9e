//! Simulated time for the shell, simulators and tests.

use std::sync::{Arc, Condvar, Mutex, MutexGuard};

use super::{Clock, Duration, Instant};

/// A clock that moves only when told to ([`SimClock::advance`], [`SimClock::set`]).
///
/// Clones share one timeline, so a driver thread can hold one clone and the code under
/// test another. Sleepers block on a condition variable and wake when time passes their
/// deadline, so a simulated `sleep` costs no CPU while it waits. This is for the shell and
/// tests: it locks, so it is not a clock for the RT thread.
#[derive(Clone, Debug, Default)]
pub struct SimClock {
    inner: Arc<Inner>,
}

#[derive(Debug, Default)]
struct Inner {
    state: Mutex<State>,
    /// Signalled when time moves: sleepers re-check their deadline.
    moved: Condvar,
    /// Signalled when a sleeper arrives: a lockstep driver waiting for it re-checks.
    parked: Condvar,
}

#[derive(Debug, Default)]
struct State {
    now: Instant,
    /// Deadlines of the threads sleeping now, one entry per sleeper.
    sleepers: Vec<Instant>,
}

impl SimClock {
    /// A timeline starting at [`Instant::ZERO`].
    pub fn new() -> Self {
        Self::default()
    }

    pub fn starting_at(t: Instant) -> Self {
        let c = Self::default();
        c.lock().now = t;
        c
    }

    /// Move time forward by `d` and wake every sleeper whose deadline has come.
    pub fn advance(&self, d: Duration) {
        let s = self.lock();
        let t = s.now + d;
        self.move_to(s, t);
    }

    /// Move time to `t`. Earlier than now is ignored: the clock is monotonic, and code that
    /// reads it relies on that as it would on CLOCK_MONOTONIC.
    pub fn set(&self, t: Instant) {
        let s = self.lock();
        if t > s.now {
            self.move_to(s, t);
        }
    }

    fn move_to(&self, mut s: MutexGuard<'_, State>, t: Instant) {
        s.now = t;
        // Struck off here, under the same lock that moves time, rather than by each sleeper
        // when it gets to run: once `advance` returns, `sleepers` no longer counts a thread
        // that is due, so a lockstep driver cannot mistake it for one still waiting.
        s.sleepers.retain(|&d| d > t);
        drop(s);
        self.inner.moved.notify_all();
    }

    /// How many threads are blocked in [`Clock::sleep_until`] on this timeline with their
    /// deadline still ahead. A thread is no longer counted from the moment time reaches its
    /// deadline, even if it has not been scheduled to run yet.
    pub fn sleepers(&self) -> usize {
        self.lock().sleepers.len()
    }

    /// The earliest deadline anyone is sleeping towards: where a lockstep driver can jump
    /// to next without skipping over anybody's wake-up.
    pub fn next_wake(&self) -> Option<Instant> {
        self.lock().sleepers.iter().copied().min()
    }

    /// Block (in real time, up to `timeout`) until at least `n` threads sleep on this
    /// clock. A lockstep driver calls it before advancing, so it never moves time while a
    /// worker is still computing the step before. Returns whether `n` was reached.
    pub fn wait_for_sleepers(&self, n: usize, timeout: std::time::Duration) -> bool {
        let s = self.lock();
        let (s, _) = self
            .inner
            .parked
            .wait_timeout_while(s, timeout, |s| s.sleepers.len() < n)
            .unwrap_or_else(|e| e.into_inner());
        s.sleepers.len() >= n
    }

    fn lock(&self) -> MutexGuard<'_, State> {
        // The state is two plain fields updated in single statements, so a panic in
        // another holder cannot leave it half-written: carry on instead of cascading.
        self.inner.state.lock().unwrap_or_else(|e| e.into_inner())
    }
}

impl Clock for SimClock {
    fn now(&self) -> Instant {
        self.lock().now
    }

    fn sleep_until(&self, t: Instant) {
        let mut s = self.lock();
        if s.now >= t {
            return;
        }
        s.sleepers.push(t);
        self.inner.parked.notify_all();
        drop(
            self.inner
                .moved
                .wait_while(s, |s| s.now < t)
                .unwrap_or_else(|e| e.into_inner()),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration as StdDuration;

    const PATIENCE: StdDuration = StdDuration::from_secs(10);

    #[test]
    fn time_moves_only_when_driven() {
        let c = SimClock::starting_at(Instant::from_millis(5));
        assert_eq!(c.now(), Instant::from_millis(5));
        std::thread::sleep(StdDuration::from_millis(2));
        assert_eq!(c.now(), Instant::from_millis(5));
        c.advance(Duration::from_millis(3));
        assert_eq!(c.clone().now(), Instant::from_millis(8));
    }

    #[test]
    fn set_backwards_does_not_move_time_back() {
        let c = SimClock::new();
        c.set(Instant::from_millis(10));
        c.set(Instant::from_millis(4));
        assert_eq!(c.now(), Instant::from_millis(10));
    }

    #[test]
    fn sleep_until_the_past_returns_at_once() {
        let c = SimClock::starting_at(Instant::from_millis(10));
        c.sleep_until(Instant::from_millis(3));
        c.sleep_until(Instant::from_millis(10));
        c.sleep(Duration::ZERO);
        assert_eq!(c.sleepers(), 0);
    }

    #[test]
    fn advance_wakes_a_sleeper_only_once_its_deadline_passes() {
        let c = SimClock::new();
        let worker = {
            let c = c.clone();
            std::thread::spawn(move || {
                c.sleep_until(Instant::from_millis(10));
                c.now()
            })
        };
        assert!(c.wait_for_sleepers(1, PATIENCE));
        assert_eq!(c.next_wake(), Some(Instant::from_millis(10)));
        c.advance(Duration::from_millis(6));
        // Woken by the advance, found its deadline still ahead, and went back to sleep.
        std::thread::sleep(StdDuration::from_millis(20));
        assert!(!worker.is_finished());
        assert_eq!(c.sleepers(), 1);
        c.advance(Duration::from_millis(6));
        assert_eq!(
            c.sleepers(),
            0,
            "due, so no longer counted, even before it runs"
        );
        assert_eq!(worker.join().unwrap(), Instant::from_millis(12));
    }

    #[test]
    fn a_lockstep_driver_serves_every_sleeper_in_deadline_order() {
        let c = SimClock::new();
        let (done_tx, done_rx) = std::sync::mpsc::channel();
        let workers: Vec<_> = [30u64, 10, 20]
            .into_iter()
            .map(|ms| {
                let (c, done) = (c.clone(), done_tx.clone());
                std::thread::spawn(move || {
                    c.sleep_until(Instant::from_millis(ms));
                    done.send((ms, c.now())).unwrap();
                })
            })
            .collect();
        assert!(c.wait_for_sleepers(3, PATIENCE));
        let mut served = Vec::new();
        while let Some(t) = c.next_wake() {
            c.set(t);
            // Lockstep: time stays put until the woken worker has finished its step, so it
            // observes exactly its own deadline.
            let (ms, woke) = done_rx.recv_timeout(PATIENCE).unwrap();
            assert_eq!(woke, Instant::from_millis(ms));
            served.push(woke);
        }
        for w in workers {
            w.join().unwrap();
        }
        assert_eq!(served, [10, 20, 30].map(Instant::from_millis).to_vec());
    }

    #[test]
    fn works_as_a_shared_clock() {
        let c = SimClock::new();
        let shared: crate::time::SharedClock = Arc::new(c.clone());
        c.advance(Duration::from_micros(7));
        assert_eq!(shared.now(), Instant::from_micros(7));
        assert_eq!(shared.since(Instant::ZERO), Duration::from_micros(7));
    }
}
