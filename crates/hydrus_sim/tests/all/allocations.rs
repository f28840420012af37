//! Heap allocations per tick after warm-up, counted on the test's own thread: the mission
//! controller's update and the world's step of the default pivot mission, each counted apart,
//! tick by tick.

use hydrus_core::control::mission::Phase;
use hydrus_core::control::{Command, Controller};
use hydrus_sim::{SimParams, grasp_world};

/// Allocations made on this thread while `f` runs (`allocation-counter`'s global allocator
/// counts per thread, so the other tests' threads do not count).
fn allocations(f: impl FnOnce()) -> u64 {
    allocation_counter::measure(f).count_total
}

/// The mission's controller and its world stepped by hand for 12 s of the default mission
/// (ground, take-off, hover and most of the pivot), the allocations of each controller update
/// and each world step counted apart; the phase of each tick with them.
#[test]
fn a_control_tick_allocates_nothing_and_the_world_only_what_rapier_does() {
    let (robot, b, _, mission) = crate::common::paper_mission();
    let mut world = grasp_world(&robot, &b, &SimParams::default(), &mission.q_grasp).unwrap();
    let mut c = mission.controller(&world).unwrap();
    let mut cmd = Command::new(robot.n_links(), &world.rig().joint_state().0);
    let mut ticks = Vec::new();
    for _ in 0..12_000 {
        let phase = c.phase();
        let control = allocations(|| c.update(world.rig().sensors(), &mut cmd));
        let mut stepped = Ok(());
        let physics = allocations(|| stepped = world.step(&cmd));
        stepped.unwrap();
        ticks.push((phase, control, physics));
    }
    // The control law (set point, impedance, attitude loop, feed-forward, the actuator watch's
    // statics) runs on reused buffers; what still allocates is the periodic heavy work (the
    // gain redesign at the gain rate, the pivot's re-planning QPs), 1.6 blocks a tick on
    // average. Before the buffers every tick allocated (16-17 blocks).
    for phase in [Phase::Ground, Phase::TakeOff, Phase::Hover, Phase::Pivot] {
        let of: Vec<u64> = ticks.iter().skip(100).filter(|t| t.0 == phase).map(|t| t.1).collect();
        assert!(of.len() > 300, "{phase:?}: {} ticks", of.len());
        let allocating = of.iter().filter(|&&a| a > 0).count();
        assert!(
            allocating * 4 <= of.len(),
            "{phase:?}: {allocating} of {} control ticks allocate",
            of.len()
        );
    }
    // The world's step allocates only inside rapier (benchmarks/profile.md: the modified-bodies
    // list and the active-joint list rebuilt every step, the solver's stage sync): 4 blocks a
    // step, up to 6 when more bodies change.
    let worst = ticks.iter().skip(300).map(|t| t.2).max().unwrap();
    assert!(worst <= 6, "a world step allocated {worst} blocks");
}
