//! `Plant::step` and `Plant::sample` allocate nothing: a counting global
//! allocator watches a run with contact, friction, noise and disturbances.
//!
//! Only allocations made by the thread under test while it is being watched
//! are counted, so the test harness's own threads cannot disturb the count.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

use nalgebra::Vector2;
use plant_sim::Plant;

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    // Const-initialised: reading it never allocates.
    static WATCHED: Cell<bool> = const { Cell::new(false) };
}

fn count() {
    if WATCHED.with(Cell::get) {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System.alloc` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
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
    // Sanity: the counter does see an allocation on this thread.
    WATCHED.with(|w| w.set(true));
    let probe = std::hint::black_box(vec![1u8; 16]);
    WATCHED.with(|w| w.set(false));
    drop(probe);
    assert_eq!(ALLOCATIONS.swap(0, Ordering::SeqCst), 1);

    WATCHED.with(|w| w.set(true));
    let mut contact_ticks = 0u32;
    for _ in 0..1000 {
        let smp = plant.sample();
        contact_ticks += u32::from(smp.penetration > 0.0);
        let q = smp.q;
        plant.step(arm.gravity(&q) + arm.jacobian(&q).transpose() * Vector2::new(0.5, -8.0));
    }
    WATCHED.with(|w| w.set(false));
    let during = ALLOCATIONS.load(Ordering::SeqCst);
    assert_eq!(during, 0, "{during} allocations in 1000 steps");
    assert!(contact_ticks > 900);
}
