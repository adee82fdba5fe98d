//! Where a flight's time comes from: the monotonic wall clock for a real flight, or a virtual clock that jumps to
//! each deadline, so that a simulated flight runs the very same loop deterministically and as fast as the CPU
//! allows.

use std::cell::Cell;
use std::rc::Rc;
use std::time::{Duration, Instant};

/// Where the flight loop's time comes from.
#[derive(Clone, Debug)]
pub enum Clock {
    /// The monotonic wall clock: the loop sleeps until each deadline (a real flight, or a simulated one paced in
    /// real time).
    Wall,
    /// A virtual clock shared with a simulated link: waiting for a deadline sets the time to it at once.
    Virtual(Rc<Cell<Instant>>),
}

impl Clock {
    /// A virtual clock starting now.
    pub fn new_virtual() -> Clock {
        Clock::Virtual(Rc::new(Cell::new(Instant::now())))
    }

    /// The current time.
    pub fn now(&self) -> Instant {
        match self {
            Clock::Wall => Instant::now(),
            Clock::Virtual(c) => c.get(),
        }
    }

    /// Returns at `deadline` (at once if it has passed).
    pub fn wait_until(&self, deadline: Instant) {
        match self {
            Clock::Wall => {
                let now = Instant::now();
                if deadline > now {
                    let d = deadline - now;
                    // Sleep most of the wait, spin the last 200 µs: the kernel's wake-up is late by tens of µs.
                    if d > Duration::from_micros(300) {
                        std::thread::sleep(d - Duration::from_micros(200));
                    }
                    while Instant::now() < deadline {
                        std::hint::spin_loop();
                    }
                }
            }
            Clock::Virtual(c) => {
                if deadline > c.get() {
                    c.set(deadline);
                }
            }
        }
    }
}
