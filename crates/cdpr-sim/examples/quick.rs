//! Runs sim1..3 and prints per-cycle metrics.
use cdpr_sim::{RunOptions, Scenario, run};
fn main() {
    let t0 = std::time::Instant::now();
    let s1 = Scenario::builtin("sim1").unwrap();
    let r1 = run(&s1, &RunOptions::default(), &mut ()).unwrap();
    for c in &r1.cycles {
        println!(
            "sim1 {:2} eff {:8.2} nn {:8.2} rms {:.4} max {:.4} phi {:.4} tmin {:.2} tmax {:.2} W {:.3} sat {}",
            c.cycle,
            c.effort_integral,
            c.nn_effort_integral,
            c.rms_position_error_m,
            c.max_position_error_m,
            c.max_orientation_error_rad,
            c.min_tension_n,
            c.max_tension_n,
            c.final_w_hat_norm,
            c.saturated_samples
        );
    }
    println!("{:?} {:?}", r1.error, r1.supervisor);
    for name in ["sim2", "sim3"] {
        let s = Scenario::builtin(name).unwrap();
        let r = run(
            &s,
            &RunOptions {
                cycles: None,
                initial_weights: Some(r1.final_weights.clone()),
            },
            &mut (),
        )
        .unwrap();
        for c in &r.cycles {
            println!(
                "{name} {:2} eff {:8.2} nn {:8.2} subj {:8.2} rms {:.4} max {:.4} W {:.3}",
                c.cycle,
                c.effort_integral,
                c.nn_effort_integral,
                c.subject_effort_integral,
                c.rms_position_error_m,
                c.max_position_error_m,
                c.final_w_hat_norm
            );
        }
        println!("{:?} {:?}", r.error, r.supervisor);
    }
    println!("elapsed {:?}", t0.elapsed());
}
