//! `Plant::step` and `Plant::sample` allocate nothing: a counting global
//! allocator watches a run with contact, friction, noise and disturbances.
//!
//! One test only in this binary, so no other test thread allocates meanwhile.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use nalgebra::Vector2;
use plant_sim::Plant;

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System.alloc` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn step_and_sample_allocate_nothing() {
    let surface = "normal = [0.0, 1.0]\noffset = -0.5\nstiffness = 1e5\ndamping = 20.0\nfriction_coulomb = 0.3\nfriction_viscous = 1.0";
    let extra = "[sensor]\nnoise_std = 0.05\n\n[[disturbance]]\nkind = \"ee-force\"\nvalue = [1.0, -0.5]\nstart_s = 0.1\n\n[[disturbance]]\nkind = \"joint-torque\"\nvalue = [0.1, 0.0]\nstart_s = 0.2\nend_s = 0.3";
    let s = common::scenario(common::on_surface(), surface, extra);
    let mut plant = Plant::new(&s);
    let arm = plant.dynamics().arm;
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    let mut contact_ticks = 0u32;
    for _ in 0..1000 {
        let smp = plant.sample();
        contact_ticks += u32::from(smp.penetration > 0.0);
        let q = smp.q;
        plant.step(arm.gravity(&q) + arm.jacobian(&q).transpose() * Vector2::new(0.5, -8.0));
    }
    let during = ALLOCATIONS.load(Ordering::SeqCst) - before;
    assert_eq!(during, 0, "{during} allocations in 1000 steps");
    assert!(contact_ticks > 900);
}
