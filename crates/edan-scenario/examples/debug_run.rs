use edan_scenario::scenario::{SimHost, SimLocation, run_observed};
use edan_scenario::LoadedScenario;
fn main() {
    let path = std::env::args().nth(1).unwrap();
    let every: u64 = std::env::args().nth(2).and_then(|a| a.parse().ok()).unwrap_or(500);
    let mut sc = LoadedScenario::load(&path).unwrap();
    if let Some(d) = std::env::args().nth(3).and_then(|a| a.parse().ok()) { sc.scenario.duration = d; }
    let out = run_observed(&sc, None, None, &SimLocation::InProcess, &mut |_| {}, &mut |k, ex| {
        let t = k as f64 * 1e-3;
        let win = std::env::var("WIN").ok().and_then(|w| { let v: Vec<f64> = w.split(',').filter_map(|x| x.parse().ok()).collect(); (v.len() == 2).then(|| (v[0], v[1])) });
        if let (Some((a, b)), SimHost::InProcess(be)) = (win, &ex.backend) {
            if t >= a && t <= b {
                let w = &be.robot.sim;
                let dq: Vec<String> = w.map.arm.iter().map(|&j| format!("{:.2}", w.joint(j).1)).collect();
                let gt = w.ground_truth();
                for pr in w.world.narrow_phase.contact_pairs() {
                    let (c1, c2) = (&w.world.colliders[pr.collider1], &w.world.colliders[pr.collider2]);
                    for m in pr.manifolds() { for pt in &m.points { if pt.dist < 0.0 {
                        println!("   pair tags {:x} {:x} shapes {:?} {:?} dist {:.4}", c1.user_data, c2.user_data, c1.shape().shape_type(), c2.shape().shape_type(), pt.dist);
                    }}}
                }
                println!("w {t:.3} {} tau {:?} dq [{}] contact {:.1} handdoor {:.1} hand {:.1} lever {:.3} door {:.4} fault {} src {}", ex.ctl.task().map(|t| t.state_name().to_string()).unwrap_or_default(), w.arm_tau.iter().map(|x| (x * 10.0).round() / 10.0).collect::<Vec<_>>(), dq.join(" "), gt.contact_force, gt.hand_door_contact_force, gt.hand_force, gt.handle_angle, gt.door_angle, ex.ctl.state.fault, ex.ctl.state.fault_source);
            }
        }
        if k % every == 0 {
            if let SimHost::InProcess(b) = &ex.backend {
                let w = &b.robot.sim;
                let q: Vec<String> = w.map.arm.iter().map(|&j| format!("{:.3}", w.joint(j).0)).collect();
                let ct: Vec<String> = w.map.arm.iter().map(|&j| format!("{:.1}", w.robot.dynamics.constraint_tau[j - 1])).collect();
                let gt = w.ground_truth();
                let cp = ex.ctl.state.chair_pose;
                println!("odo [{:.4} {:.4} {:.4}] truth [{:.4} {:.4} {:.4}] eta {:?} wheels slip {:?}", cp[0], cp[1], cp[2], gt.chair[0], gt.chair[1], gt.chair[2], gt.chair_eta, w.tyres.state.slip_long);
                println!("t {:.2} state {} ee [{:.3} {:.3} {:.3}] chair [{:.3} {:.3} {:.3}] q [{}] ctau [{}] tau {:?} contact {:.1} hand {:.1} grasp {:?}",
                    k as f64 * 1e-3, ex.ctl.task().map(|t| t.state_name().to_string()).unwrap_or_default(),
                    gt.ee[0], gt.ee[1], gt.ee[2], gt.chair[0], gt.chair[1], gt.chair[2], q.join(" "), ct.join(" "),
                    w.arm_tau.iter().map(|t| (t * 10.0).round() / 10.0).collect::<Vec<_>>(), gt.contact_force, gt.hand_force, w.grasp);
            }
        }
    }).unwrap();
    for c in &out.checks { println!("{} {} {}", c.metric, c.value, if c.passed { "ok" } else { "FAIL" }); }
    for p in &out.phases { println!("phase {:.2} {} {}", p.0, p.1, p.2); }
}
