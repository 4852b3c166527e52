//! The vectorised step, auto-resets included, allocates nothing: counted by a global allocator.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use pigoal_envs::{EnvConfig, GoalPool, TabularEnv, VecEnv};

struct CountingAllocator;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn stepping_and_auto_resetting_allocate_nothing() {
    let world = EnvConfig::preset("object-manipulation", "tiny").unwrap().build().unwrap();
    let envs = (0..8).map(|_| TabularEnv::new(world.clone(), GoalPool::Train).unwrap()).collect();
    let mut vec_env = VecEnv::new(envs, 0).unwrap();
    let mut actions = [0usize; 8];
    let mut episodes = 0;
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    for step in 0..2_000 {
        for (i, action) in actions.iter_mut().enumerate() {
            *action = (step * 5 + i * 3) % 6;
        }
        let batch = vec_env.step(&actions);
        episodes += (0..8).filter(|&i| batch.done(i)).count();
    }
    let allocations = ALLOCATIONS.load(Ordering::Relaxed) - before;
    assert!(episodes > 100, "only {episodes} episodes ended, so few resets were exercised");
    assert_eq!(allocations, 0);
}
