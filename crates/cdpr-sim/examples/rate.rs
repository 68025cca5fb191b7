//! max tension rate
use cdpr_sim::{
    RunOptions, Scenario, run,
    run::{Observer, SampleView},
};
struct R {
    prev: Vec<f64>,
    max: f64,
    at: f64,
    minmargin: f64,
}
impl Observer for R {
    fn sample(&mut self, s: &SampleView<'_>) -> Result<(), cdpr_sim::SimError> {
        if !self.prev.is_empty() {
            for i in 0..4 {
                let d = (s.tensions[i] - self.prev[i]).abs();
                if d > self.max {
                    self.max = d;
                    self.at = s.t;
                }
            }
        }
        self.prev = s.tensions.to_vec();
        let r = cdpr_core::robot::CableRobot::paper();
        let k = r.kinematics(&s.state.pose).unwrap();
        let m = cdpr_core::tension::wrench_closure_margin(&k).unwrap();
        self.minmargin = self.minmargin.min(m);
        Ok(())
    }
}
fn main() {
    for name in ["sim1", "sim2", "sim3"] {
        let mut s = Scenario::builtin(name).unwrap();
        s.supervisor.enabled = false;
        let mut o = R {
            prev: vec![],
            max: 0.0,
            at: 0.0,
            minmargin: 1.0,
        };
        let r = run(&s, &RunOptions::default(), &mut o).unwrap();
        println!(
            "{name} max dtau {:.3} N at {:.3}  min margin {:.4} last eff {:.4}",
            o.max,
            o.at,
            o.minmargin,
            r.cycles.last().unwrap().effort_integral
        );
    }
}
