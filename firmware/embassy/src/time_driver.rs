//! embassy-time's driver on SysTick, the one timer every Cortex-M has: an interrupt every
//! millisecond (embassy-time's `tick-hz-1_000`) counts the time and wakes the timers that
//! are due. A board support crate would use a hardware timer instead; the MPS2 AN386 as
//! QEMU emulates it has no embassy HAL.

use core::cell::RefCell;
use core::sync::atomic::{AtomicU32, Ordering};
use core::task::Waker;

use cortex_m::peripheral::SYST;
use cortex_m::peripheral::syst::SystClkSource;
use cortex_m_rt::exception;
use critical_section::Mutex;
use embassy_time_driver::Driver;
use embassy_time_queue_utils::Queue;

/// The core clock of the MPS2 AN386 (QEMU's model of it), Hz.
pub const CORE_HZ: u32 = 25_000_000;

struct SysTickDriver {
    /// Milliseconds since `init` (wraps after 49 days).
    ticks: AtomicU32,
    queue: Mutex<RefCell<Queue>>,
}

impl Driver for SysTickDriver {
    fn now(&self) -> u64 {
        u64::from(self.ticks.load(Ordering::Relaxed))
    }

    fn schedule_wake(&self, at: u64, waker: &Waker) {
        critical_section::with(|cs| {
            let mut queue = self.queue.borrow_ref_mut(cs);
            queue.schedule_wake(at, waker);
            // Already due: wake it now rather than a tick late.
            queue.next_expiration(self.now());
        });
    }
}

embassy_time_driver::time_driver_impl!(static DRIVER: SysTickDriver = SysTickDriver {
    ticks: AtomicU32::new(0),
    queue: Mutex::new(RefCell::new(Queue::new())),
});

/// Starts the millisecond interrupt.
pub fn init(mut syst: SYST) {
    syst.set_clock_source(SystClkSource::Core);
    syst.set_reload(CORE_HZ / 1000 - 1);
    syst.clear_current();
    syst.enable_interrupt();
    syst.enable_counter();
}

#[exception]
fn SysTick() {
    let now = DRIVER.ticks.fetch_add(1, Ordering::Relaxed) + 1;
    critical_section::with(|cs| {
        DRIVER.queue.borrow_ref_mut(cs).next_expiration(u64::from(now));
    });
}
