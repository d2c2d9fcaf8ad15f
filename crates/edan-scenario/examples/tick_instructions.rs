//! The cost of one tick in instructions, which a noisy shared machine does not change: after
//! 2 s of whole-body motion on the simulator (as `benches/loop.rs` warms up), N ticks of the
//! controller (`ctl`; `ctl-off` without the protection) or of the executor on a fixed frame
//! (`exe`). Under callgrind the
//! difference of N = 3000 and N = 0 over 3000 is the instructions per tick:
//!
//! ```sh
//! cargo build --release -p edan-scenario --example tick_instructions
//! for n in 0 3000; do valgrind --tool=callgrind --callgrind-out-file=/dev/null \
//!   target/release/examples/tick_instructions $n ctl 2>&1 | grep Collected; done
//! ```
use edan_hw::{CommandFrame, InputFrame, SensorFrame};
use edan_runtime::backend::{Backend, BackendError};
use edan_runtime::executor::Executor;
use edan_runtime::*;
use edan_scenario::{LoadedScenario, SimBackend};
struct Fixed(SensorFrame, InputFrame);
impl Backend for Fixed {
    fn read(&mut self, s: &mut SensorFrame, i: &mut InputFrame) -> std::result::Result<(), BackendError> {
        self.0.stamp.tick += 1;
        *s = self.0;
        *i = InputFrame { stamp: s.stamp, ..self.1 };
        Ok(())
    }
    fn write(&mut self, _: &CommandFrame) -> std::result::Result<(), BackendError> {
        Ok(())
    }
}
fn main() {
    let n: u64 = std::env::args().nth(1).and_then(|a| a.parse().ok()).expect("usage: tick_instructions N ctl|ctl-off|exe");
    let which = std::env::args().nth(2).unwrap_or_else(|| "ctl".into());
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenarios/whole_body_reach.toml");
    let mut sc = LoadedScenario::load(p).unwrap();
    // `ctl-off`: the controller without the body model and its barrier (the paper's check).
    sc.config.control.protection.enabled = which != "ctl-off";
    let mut be = SimBackend::new(sc.scene.clone(), 1).unwrap();
    let mut ctl = sc.controller().unwrap();
    let (mut s, mut i) = (SensorFrame::default(), InputFrame::default());
    be.robot.set_input([1.0, 0.0, 0.0]);
    for k in 0..2000 {
        be.read(&mut s, &mut i).unwrap();
        let mut ev = EventFrame::default();
        if k == 1 {
            ev.push(Event::new(EventKind::SetMode, Mode::WholeBody as u8));
        }
        let cmd = *ctl.tick(&s, &i, &ev);
        be.write(&cmd).unwrap();
        be.step();
    }
    if which.starts_with("ctl") {
        let ev = EventFrame::default();
        let mut s2 = s;
        for _ in 0..n {
            s2.stamp.tick += 1;
            let mut i2 = i;
            i2.stamp = s2.stamp;
            std::hint::black_box(ctl.tick(std::hint::black_box(&s2), &i2, &ev));
        }
    } else {
        let mut ex = Executor::new(ctl, Fixed(s, i), None);
        for _ in 0..n {
            let mut e = EventFrame::default();
            std::hint::black_box(ex.tick(&mut e, None));
        }
    }
}
