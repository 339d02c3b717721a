//! A counting global allocator shows that a generated controller's `step` (and its switches)
//! never touches the heap, on every shipped subsystem and in every mode, including adaptation and
//! an active limiter. The count is per thread, so the test harness's own threads do not disturb
//! it; the allocator is checked to count at all (a `Vec` allocation is seen).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

// SAFETY: defers to the system allocator; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> usize {
    ALLOCS.with(|c| c.get())
}

mod pendulum {
    hac_macros::controller!("../../specs/pendulum.spec");
}
mod b747 {
    hac_macros::controller!("../../specs/b747.spec");
}
mod ghv {
    hac_macros::controller!("../../specs/ghv.spec");
}

/// Steps a controller 2000 times with a moving measurement and command; returns the
/// allocations counted meanwhile and a checksum of u (so the work is not optimised away).
macro_rules! count_steps {
    ($m:path, $lim:expr) => {{
        use $m as g;
        let mut c = g::Controller::new();
        let before = allocations();
        let mut sum = 0.0;
        for (pass, closed) in [(0, true), (1, false)] {
            c.reset();
            c.set_outer_loop(closed);
            c.set_limiter($lim);
            c.set_adaptation(false);
            for k in 0..1000 {
                if k == 500 {
                    c.set_adaptation(true);
                }
                let s = (k as f64 * 0.01 + pass as f64).sin();
                let out = c
                    .step(
                        &[0.01 * s; g::L],
                        &[0.01 * s; g::NE],
                        &[0.1 * s; g::PG],
                        &[0.1; g::NC],
                    )
                    .expect("finite");
                sum += out.u.iter().sum::<f64>() + out.gamma;
            }
        }
        // Rejected steps do not allocate either (the error is a plain value).
        let bad = c.step(
            &[f64::NAN; g::L],
            &[0.0; g::NE],
            &[0.0; g::PG],
            &[0.0; g::NC],
        );
        assert!(bad.is_err() || g::L == 0);
        (allocations() - before, sum)
    }};
}

#[test]
fn step_does_not_allocate() {
    let v: Vec<u8> = Vec::with_capacity(16);
    let seen = allocations();
    drop(v);
    assert!(seen > 0, "the counting allocator does not count");
    let runs = [
        (
            "pendulum/cart",
            count_steps!(pendulum::cart, Some(pendulum::cart::Limiter::Default)),
        ),
        (
            "b747/longitudinal",
            count_steps!(
                b747::longitudinal,
                Some(b747::longitudinal::Limiter::Default)
            ),
        ),
        ("ghv/velocity", count_steps!(ghv::velocity, None)),
        ("ghv/longitudinal", count_steps!(ghv::longitudinal, None)),
        (
            "ghv/lateral",
            count_steps!(ghv::lateral, Some(ghv::lateral::Limiter::Beta)),
        ),
    ];
    for (name, (n, sum)) in runs {
        assert!(sum.is_finite(), "{name}: checksum {sum}");
        assert_eq!(n, 0, "{name}: {n} allocations in step");
    }
}
