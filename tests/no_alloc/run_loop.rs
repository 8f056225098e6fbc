//! The real-time loop of `hapbrake run` allocates nothing per tick: a counting
//! `#[global_allocator]` (per thread, only while armed) around `run_loop` with the
//! simulated device (the `--backend sim` device), the real ring buffer and the timing
//! histograms — thousands of ticks on the mock clock, and a short run on the real clock
//! with its `clock_nanosleep` and busy-wait.

use std::sync::atomic::AtomicBool;

use hapbrake_config::{load, Overrides};
use hapbrake_core::Device;
use hapbrake_rt::{
    self as rt, run_loop, Clock, ExitReason, LoopParams, MockClock, MonotonicClock, Schedule,
    TimingStats,
};

use crate::counting_alloc::allocations as count;

fn loop_allocations<C: Clock>(clock: &mut C, ticks: u64) -> (ExitReason, u64, u64) {
    let cfg = load(None, &Overrides::default(), &[]).unwrap();
    let env = cfg.environment;
    let sim =
        hapbrake_sim::Simulator::for_controller(cfg.device, cfg.sim.clone(), &env, &cfg.controller)
            .unwrap();
    let mut dev = hapbrake_sim::SimDevice::new(sim);
    dev.configure().unwrap();
    dev.activate().unwrap();
    let mut ctrl = cfg.build_controller().unwrap();
    // A buffer larger than the run: the consumer is read after the loop.
    let (mut tx, mut rx, _dropped) = rt::channel(ticks as usize + 16);
    let mut stats = TimingStats::default();
    let stop = AtomicBool::new(false);
    let params = LoopParams {
        period_ns: 1_000_000,
        max_ticks: Some(ticks),
        schedule: Schedule::Absolute,
        limits: cfg.realtime("run_loop").unwrap().safety_limits(),
        guard: cfg.guard,
        ..LoopParams::default()
    };
    let (outcome, allocs) = count(|| {
        run_loop(
            &mut dev,
            &mut ctrl,
            clock,
            &params,
            &stop,
            &mut tx,
            &mut stats,
            |d: &hapbrake_sim::SimDevice| d.tick_columns(),
        )
    });
    let mut received = 0;
    while rx.pop().is_ok() {
        received += 1;
    }
    assert_eq!(received, outcome.ticks);
    (outcome.reason, outcome.ticks, allocs)
}

#[test]
fn run_loop_allocates_nothing_on_the_mock_clock() {
    // The counter works: a Vec allocates.
    assert!(count(|| std::hint::black_box(vec![1u8; 8])).1 > 0);
    let mut clock = MockClock::new(0).with_tick_cost(100);
    let (reason, ticks, allocs) = loop_allocations(&mut clock, 5000);
    assert_eq!(reason, ExitReason::Completed);
    assert_eq!(ticks, 5000);
    assert_eq!(allocs, 0, "allocations in {ticks} ticks");
}

#[test]
fn run_loop_allocates_nothing_on_the_real_clock() {
    let mut clock = MonotonicClock::new(20_000);
    let (reason, ticks, allocs) = loop_allocations(&mut clock, 200);
    // On a loaded machine a burst of missed deadlines may end the run early; either way
    // the loop must not have allocated.
    assert!(
        matches!(
            reason,
            ExitReason::Completed | ExitReason::Fault(rt::Fault::DeadlineMisses { .. })
        ),
        "{reason:?}"
    );
    assert!(ticks > 0);
    assert_eq!(allocs, 0, "allocations in {ticks} ticks");
}

/// A device of shape `S` that allocates nothing: its shafts turn slowly, a step a tick
/// (the loop's own allocations are what is counted, not a simulator's).
struct Turning<S: hapbrake_core::shape::Shape> {
    tick: u64,
    _s: std::marker::PhantomData<S>,
}

impl<S: hapbrake_core::shape::Shape> Device<S> for Turning<S> {
    type Error = core::convert::Infallible;
    fn configure(&mut self) -> Result<hapbrake_core::DeviceInfo, Self::Error> {
        unreachable!("the loop alone is run")
    }
    fn activate(&mut self) -> Result<(), Self::Error> {
        Ok(())
    }
    fn read(&mut self) -> Result<hapbrake_core::Sensors<S>, Self::Error> {
        use hapbrake_core::Vector;
        self.tick += 1;
        let q = 1e-4 * self.tick as f32;
        Ok(hapbrake_core::Sensors {
            timestamp_us: self.tick * 1000,
            // distinct shafts (PTER's links apart: not its singular straight arm)
            q: S::Joint::from_fn(|i| 0.3 + 0.5 * i as f32 + q),
            qdot: S::Joint::splat(0.1),
            hand_torque: Some(S::Joint::splat(0.01)),
            hand_force: Some(S::Task::splat(1.0)),
        })
    }
    fn write(&mut self, _: &hapbrake_core::BrakeCommand<S::Joint>) -> Result<(), Self::Error> {
        Ok(())
    }
    fn deactivate(&mut self) -> Result<(), Self::Error> {
        Ok(())
    }
}

/// `run --device`'s loop: hapbrake-rt's generic loop, its ring buffer and safety checks on
/// the knob's, PTER's and the spatial arm's controllers (their classes' environments),
/// 2000 ticks each, allocates nothing.
#[test]
fn run_loop_allocates_nothing_on_every_device_shape() {
    use hapbrake_core::kinematics::TaskOf;
    use hapbrake_core::{Environment, Kinematics, Vector};
    use hapbrake_sim::device_population::{rig, Rig, RigVisitor};

    struct Count;
    impl RigVisitor for Count {
        type Out = (ExitReason, u64, u64);
        fn visit<K, E>(self, rig: Rig<K, E>) -> Self::Out
        where
            K: Kinematics + Copy,
            E: Environment<Task = TaskOf<K>> + Copy,
        {
            let mut ctrl = hapbrake_core::Controller::new(rig.kinematics, rig.env, rig.config)
                .expect("the rig's controller");
            let mut dev = Turning::<K::Shape> {
                tick: 0,
                _s: std::marker::PhantomData,
            };
            let ticks = 2000;
            let (mut tx, mut rx, _) = rt::channel::<K::Shape>(ticks as usize + 16);
            let mut stats = TimingStats::default();
            let stop = AtomicBool::new(false);
            let params = LoopParams::<K::Shape> {
                period_ns: 1_000_000,
                max_ticks: Some(ticks),
                schedule: Schedule::Absolute,
                limits: rt::SafetyLimits {
                    workspace_min: Vector::splat(f32::NEG_INFINITY),
                    workspace_max: Vector::splat(f32::INFINITY),
                    max_q_jump_rad: 0.5,
                    max_qdot_rad_s: 500.0,
                    max_consecutive_misses: 10,
                },
                guard: Some(hapbrake_core::guard::GuardConfig::default()),
                stall: Default::default(),
                on_log_error: rt::OnLogError::Stop,
                declared: hapbrake_core::SensorSet::NONE,
                lockstep_device: true,
            };
            let mut clock = MockClock::new(0).with_tick_cost(100);
            let (outcome, allocs) = count(|| {
                run_loop(
                    &mut dev,
                    &mut ctrl,
                    &mut clock,
                    &params,
                    &stop,
                    &mut tx,
                    &mut stats,
                    rt::no_truth,
                )
            });
            let mut received = 0;
            while rx.pop().is_ok() {
                received += 1;
            }
            assert_eq!(received, outcome.ticks);
            (outcome.reason, outcome.ticks, allocs)
        }
        fn failed(self, why: &str) -> Self::Out {
            panic!("{why}")
        }
    }
    for file in ["knob.toml", "pter.toml", "spatial.toml"] {
        let path = format!("{}/configs/{file}", env!("CARGO_MANIFEST_DIR"));
        let desc = hapbrake_config::load_device(std::path::Path::new(&path)).unwrap();
        let kind = hapbrake_core::ControllerKind::Bounded;
        let (reason, ticks, allocs) = rig(&desc, kind, 100.0, f64::INFINITY, Count);
        assert_eq!(reason, ExitReason::Completed, "{file}");
        assert_eq!(ticks, 2000, "{file}");
        assert_eq!(allocs, 0, "{file}: allocations in {ticks} ticks");
    }
}
