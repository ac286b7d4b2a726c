//! Rota's navigation controller for the KUKA youBot: from laser scans and poses to wheel
//! velocities, in fixed memory.
//!
//! Layers, bottom up (parsing apart from state machines apart from I/O):
//! - [`time`], [`geometry`]: time passed in by the caller; points, poses, the sensor mount.
//! - [`drivers`]: sans-IO state machines for the URG, the GP9 and the youBot base; bytes come and go
//!   through `embedded-hal-nb` serial traits and the [`drivers::base::BaseLink`] trait.
//! - [`estimate`]: pose estimation, fusing GP9 position and heading with wheel odometry.
//! - [`map`]: the occupancy grid and the derived clearance grid, kept incrementally.
//! - [`plan`]: the planners behind one trait (`thesis` and the default `clearway`).
//! - [`nav`]: the navigation state machine and velocity control.
//! - [`controller`]: `Controller::poll(now, ...)`, one call per cycle tying it all together.
//!
//! With default features off the crate is `#![no_std]` and uses no heap: every size is a constant
//! or a const generic.
#![cfg_attr(not(any(test, feature = "std")), no_std)]
#![deny(missing_docs)]
#![deny(unsafe_code)]

pub mod controller;
pub mod drivers;
pub mod estimate;
pub mod geometry;
pub mod map;
pub mod nav;
pub mod plan;
pub mod time;

/// Test-only helpers: allocation of the large fixed-size maps (13 MB and more, too big for a
/// test thread's stack, where `Box::new(T::new(..))` builds them first) and seeded noise.
#[cfg(test)]
pub(crate) mod test_support {
    use std::boxed::Box;

    /// A boxed all-zero value of `T`.
    ///
    /// Only for types documented as valid when all-zero (the grids and the planners, whose fields
    /// are integers, floats, bools and arrays of them).
    #[allow(unsafe_code)]
    pub(crate) fn boxed_zeroed<T>() -> Box<T> {
        let layout = std::alloc::Layout::new::<T>();
        assert!(layout.size() > 0);
        // SAFETY: non-zero-sized layout of T; callers only use types whose all-zero bit pattern
        // is a valid value, so the zeroed allocation is a valid T the Box may own.
        unsafe {
            let ptr = std::alloc::alloc_zeroed(layout).cast::<T>();
            if ptr.is_null() {
                std::alloc::handle_alloc_error(layout);
            }
            Box::from_raw(ptr)
        }
    }

    /// A deterministic Gaussian (sum of 12 uniforms of a xorshift generator), σ = 1.
    pub(crate) struct Gauss(pub(crate) u64);

    impl Gauss {
        /// The next draw.
        pub(crate) fn next(&mut self) -> f32 {
            let mut sum = 0.0;
            for _ in 0..12 {
                self.0 ^= self.0 << 13;
                self.0 ^= self.0 >> 7;
                self.0 ^= self.0 << 17;
                sum += (self.0 >> 40) as f32 / (1u64 << 24) as f32;
            }
            sum - 6.0
        }

        /// A URG range error for a true range of `range_m` metres: the datasheet's bound as 3σ
        /// (docs/devices.md), cut there.
        pub(crate) fn range_error_m(&mut self, range_m: f32) -> f32 {
            let sigma = crate::drivers::urg::range_sigma_m(range_m);
            (self.next() * sigma).clamp(-3.0 * sigma, 3.0 * sigma)
        }
    }
}
