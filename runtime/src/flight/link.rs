//! What the flight loop needs of a vehicle: the [`Link`] trait (pose in; command, takeoff and land out; health),
//! implemented by the ROS 1 adapter, the simulated flight and the tests' stand-ins, and [`Latest`], the lock-free
//! slot through which a receiving thread hands the latest sample to the control thread.

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// A single-writer, many-reader latest value of `N` floats plus its receive time, without locks: the writer bumps
/// a sequence number to odd, stores, bumps it to even; a reader retries while the number is odd or changed.
pub struct Latest<const N: usize> {
    seq: AtomicU64,
    vals: [AtomicU64; N],
    /// Nanoseconds since `epoch` of the last write, 0 before the first.
    stamp: AtomicU64,
    epoch: Instant,
}

impl<const N: usize> Latest<N> {
    /// An empty slot; times are measured from `epoch`.
    pub fn new(epoch: Instant) -> Self {
        Latest {
            seq: AtomicU64::new(0),
            vals: std::array::from_fn(|_| AtomicU64::new(0)),
            stamp: AtomicU64::new(0),
            epoch,
        }
    }

    /// Stores a new value, received now. Only one thread may write.
    pub fn write(&self, v: [f64; N]) {
        let s = self.seq.load(Ordering::Relaxed);
        self.seq.store(s + 1, Ordering::Release);
        std::sync::atomic::fence(Ordering::Release);
        for (a, x) in self.vals.iter().zip(v) {
            a.store(x.to_bits(), Ordering::Relaxed);
        }
        let ns = self.epoch.elapsed().as_nanos().max(1) as u64;
        self.stamp.store(ns, Ordering::Relaxed);
        self.seq.store(s + 2, Ordering::Release);
    }

    /// The latest value and when it was received, or `None` before the first write.
    pub fn read(&self) -> Option<([f64; N], Instant)> {
        loop {
            let s0 = self.seq.load(Ordering::Acquire);
            if s0 % 2 == 1 {
                std::hint::spin_loop();
                continue;
            }
            let v: [f64; N] =
                std::array::from_fn(|i| f64::from_bits(self.vals[i].load(Ordering::Relaxed)));
            let ns = self.stamp.load(Ordering::Relaxed);
            std::sync::atomic::fence(Ordering::Acquire);
            if self.seq.load(Ordering::Relaxed) == s0 {
                return (ns > 0).then(|| (v, self.epoch + Duration::from_nanos(ns)));
            }
        }
    }
}

/// What a vehicle link offers the real-time loop.
pub trait Link {
    /// The latest pose [x, y, z, ψ] and its receive time.
    fn pose(&self) -> Option<([f64; 4], Instant)>;
    /// The latest velocity, when the link measures one (otherwise it is estimated from the pose).
    fn velocity(&self) -> Option<[f64; 4]> {
        None
    }
    /// Sends a velocity command ν (already saturated to [−1, 1]).
    fn send_cmd(&mut self, nu: [f64; 4]);
    /// Asks the vehicle to take off.
    fn takeoff(&mut self);
    /// Asks the vehicle to land.
    fn land(&mut self);
    /// `Err(why)` once the link is lost (e.g. the ROS master died).
    fn health(&self) -> Result<(), String>;
    /// Messages to the vehicle (commands, takeoff, land) the link failed to send so far: in the log and the
    /// summary, as the vehicle may have missed them.
    fn send_errors(&self) -> u64 {
        0
    }
    /// One line for the summary.
    fn describe(&self) -> String;
    /// The link's own counts for summary.json under its key (e.g. `ros2`: samples received, malformed ones
    /// dropped), read once the flight is over.
    fn summary(&self) -> Option<(&'static str, serde_json::Value)> {
        None
    }
}
