//! Preallocated queues between the RT thread and the rest, each with an explicit full policy:
//!
//! - [`channel`]: SPSC FIFO (heapless). Full ⇒ the *producer* drops the new item and counts
//!   it. For intents and commands: the consumer drains a bounded number per tick.
//! - [`ring`]: SPSC ring where a full ring overwrites the oldest entry and the reader
//!   learns how many it missed. For telemetry: the RT thread must never block on a slow
//!   logger, and the newest data matters most.
//!
//! All storage is allocated at creation, before the RT loop starts; push/pop never allocate.

use core::cell::UnsafeCell;
use core::sync::atomic::{fence, AtomicU64, Ordering};
use std::sync::Arc;

use heapless::spsc::{Consumer, Producer, Queue};

/// Producer side of a bounded SPSC channel (drop-newest when full).
pub struct Tx<T: 'static> {
    inner: Producer<'static, T>,
    dropped: Arc<AtomicU64>,
    pushed: u64,
}

/// Consumer side of a bounded SPSC channel.
pub struct Rx<T: 'static> {
    inner: Consumer<'static, T>,
    dropped: Arc<AtomicU64>,
}

/// A channel holding up to `N - 1` items. The queue is built on the stack before it is
/// boxed, so keep `N·size_of::<T>()` well under the creating thread's stack (≈1 MiB).
/// The queue storage lives for the rest of the
/// process (it is leaked once, at start-up), which is what lets the two ends move to
/// different threads without reference counting on every push.
pub fn channel<T: 'static, const N: usize>() -> (Tx<T>, Rx<T>) {
    let q: &'static mut Queue<T, N> = Box::leak(Box::new(Queue::new()));
    let (p, c) = q.split();
    let dropped = Arc::new(AtomicU64::new(0));
    (
        Tx {
            inner: p,
            dropped: dropped.clone(),
            pushed: 0,
        },
        Rx { inner: c, dropped },
    )
}

impl<T> Tx<T> {
    /// Push, or drop `item` and count it when the queue is full. Returns whether it was queued.
    pub fn push(&mut self, item: T) -> bool {
        match self.inner.enqueue(item) {
            Ok(()) => {
                self.pushed += 1;
                true
            }
            Err(_) => {
                self.dropped.fetch_add(1, Ordering::Relaxed);
                false
            }
        }
    }
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
    pub fn pushed(&self) -> u64 {
        self.pushed
    }
}

impl<T> Rx<T> {
    pub fn pop(&mut self) -> Option<T> {
        self.inner.dequeue()
    }
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
    pub fn len(&self) -> usize {
        self.inner.len()
    }
    pub fn is_empty(&self) -> bool {
        self.inner.len() == 0
    }
}

struct RingSlot<T> {
    /// 2·(index+1) once written with `index`; odd while being written.
    seq: AtomicU64,
    value: UnsafeCell<T>,
}

struct RingShared<T, const N: usize> {
    slots: [RingSlot<T>; N],
    head: AtomicU64,
}

// SAFETY: per-slot seqlocks; one producer (RingTx is not Clone), one consumer.
unsafe impl<T: Copy + Send, const N: usize> Sync for RingShared<T, N> {}
// SAFETY: the slots hold plain `T: Copy + Send` values; moving the ring moves only them.
unsafe impl<T: Copy + Send, const N: usize> Send for RingShared<T, N> {}

pub struct RingTx<T: Copy, const N: usize> {
    shared: Arc<RingShared<T, N>>,
    head: u64,
}

pub struct RingRx<T: Copy, const N: usize> {
    shared: Arc<RingShared<T, N>>,
    next: u64,
    missed: u64,
}

/// Drop-oldest SPSC ring of `N` entries.
pub fn ring<T: Copy + Default, const N: usize>() -> (RingTx<T, N>, RingRx<T, N>) {
    let shared = Arc::new(RingShared {
        slots: core::array::from_fn(|_| RingSlot {
            seq: AtomicU64::new(0),
            value: UnsafeCell::new(T::default()),
        }),
        head: AtomicU64::new(0),
    });
    (
        RingTx {
            shared: shared.clone(),
            head: 0,
        },
        RingRx {
            shared,
            next: 0,
            missed: 0,
        },
    )
}

impl<T: Copy, const N: usize> RingTx<T, N> {
    /// Never blocks, never fails: overwrites the oldest entry when the reader is behind.
    pub fn push(&mut self, v: T) {
        let i = self.head;
        let slot = &self.shared.slots[(i % N as u64) as usize];
        slot.seq.store(2 * i + 1, Ordering::Relaxed);
        fence(Ordering::Release);
        // SAFETY: single producer; the reader validates the slot sequence after reading.
        unsafe { core::ptr::write_volatile(slot.value.get(), v) };
        slot.seq.store(2 * (i + 1), Ordering::Release);
        self.head = i + 1;
        self.shared.head.store(self.head, Ordering::Release);
    }
}

impl<T: Copy, const N: usize> RingRx<T, N> {
    /// Next entry in order; entries overwritten before they were read are skipped and
    /// counted in [`RingRx::missed`].
    pub fn pop(&mut self) -> Option<T> {
        loop {
            let head = self.shared.head.load(Ordering::Acquire);
            if self.next >= head {
                return None;
            }
            if head - self.next > N as u64 {
                self.missed += head - self.next - N as u64;
                self.next = head - N as u64;
            }
            let slot = &self.shared.slots[(self.next % N as u64) as usize];
            let want = 2 * (self.next + 1);
            let s1 = slot.seq.load(Ordering::Acquire);
            if s1 != want {
                if s1 > want {
                    // Overwritten (or being overwritten) by a newer lap: skip ahead.
                    self.missed += 1;
                    self.next += 1;
                }
                continue;
            }
            // SAFETY: validated by re-reading the sequence below.
            let v = unsafe { core::ptr::read_volatile(slot.value.get()) };
            fence(Ordering::Acquire);
            if slot.seq.load(Ordering::Relaxed) == want {
                self.next += 1;
                return Some(v);
            }
        }
    }
    pub fn missed(&self) -> u64 {
        self.missed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn full_channel_drops_newest_and_counts() {
        let (mut tx, mut rx) = channel::<u32, 4>();
        assert!(tx.push(1) && tx.push(2) && tx.push(3));
        assert!(!tx.push(4));
        assert_eq!(tx.dropped(), 1);
        assert_eq!(rx.dropped(), 1);
        assert_eq!(
            (rx.pop(), rx.pop(), rx.pop(), rx.pop()),
            (Some(1), Some(2), Some(3), None)
        );
    }

    #[test]
    fn ring_overwrites_oldest_and_reports_missed() {
        let (mut tx, mut rx) = ring::<u64, 4>();
        for i in 0..10 {
            tx.push(i);
        }
        let got: Vec<u64> = core::iter::from_fn(|| rx.pop()).collect();
        assert_eq!(got, [6, 7, 8, 9]);
        assert_eq!(rx.missed(), 6);
        tx.push(10);
        assert_eq!(rx.pop(), Some(10));
    }

    #[test]
    fn ring_across_threads_delivers_in_order() {
        let (mut tx, mut rx) = ring::<u64, 64>();
        let t = std::thread::spawn(move || {
            for i in 1..=100_000u64 {
                tx.push(i);
            }
        });
        let mut last = 0;
        let mut seen = 0u64;
        while last < 100_000 {
            if let Some(v) = rx.pop() {
                assert!(v > last, "in order");
                last = v;
                seen += 1;
            }
        }
        t.join().unwrap();
        assert_eq!(seen + rx.missed(), 100_000);
    }
}
