//! A served session's per-cycle metrics (the same as `simulate`'s) and its summary.json.

use super::*;

/// Per-cycle metrics of a session, the same as `simulate`'s.
pub(super) struct Metrics {
    dt: Real,
    period: Real,
    gravity: Wrench,
    acc: CycleAccumulator,
    cycle: u32,
    done: Vec<CycleMetrics>,
    last_weight_norm: Real,
    /// Where the body was measured when the supervisor first left Running.
    trip_pose: Option<cdpr_core::math::Pose>,
    /// Farthest the measured body moved from `trip_pose` after it (m).
    drift_after_trip: Real,
    /// Periods whose hold found no admissible tensions.
    hold_infeasible_periods: u64,
    /// Periods in Ready, Running, Degraded, Holding.
    state_periods: [u64; 4],
    /// Periods whose measurement had the robot's E-stop bit set.
    estop_periods: u64,
    /// Periods of the open cycle with a measured or estimated pose.
    posed_in_cycle: u64,
    /// Cycles left out of the metrics: not one period of them had a pose.
    cycles_without_pose: u32,
}

impl Metrics {
    pub(super) fn new(dt: Real, period: Real, gravity: Wrench) -> Self {
        Self {
            dt,
            period,
            gravity,
            acc: CycleAccumulator::new(1),
            cycle: 1,
            done: Vec::new(),
            last_weight_norm: 0.0,
            trip_pose: None,
            drift_after_trip: 0.0,
            hold_infeasible_periods: 0,
            state_periods: [0; 4],
            estop_periods: 0,
            posed_in_cycle: 0,
            cycles_without_pose: 0,
        }
    }

    pub(super) fn cycle_of(&self, t: Real) -> u32 {
        cdpr_sim::metrics::cycle_of(t, self.period)
    }

    /// Adds a period; returns a cycle that just completed.
    pub(super) fn add<const N: usize>(
        &mut self,
        r: &PeriodRecord<N>,
        robot: &cdpr_core::robot::CableRobot<N>,
    ) -> Option<CycleMetrics> {
        let cycle = self.cycle_of(r.time);
        let mut finished = None;
        if cycle != self.cycle {
            if self.acc.is_empty() {
                self.acc = CycleAccumulator::new(cycle);
            } else {
                let m = self.acc.close(self.last_weight_norm, cycle);
                // a cycle without one pose has no error, effort or tension to report
                if self.posed_in_cycle > 0 {
                    self.done.push(m.clone());
                    finished = Some(m);
                } else {
                    self.cycles_without_pose += 1;
                }
            }
            self.posed_in_cycle = 0;
            self.cycle = cycle;
        }
        self.state_periods[cdpr_io::runtime::mode_code(r.report.state) as usize] += 1;
        if r.robot_flags & cdpr_io::protocol::STATUS_ESTOP != 0 {
            self.estop_periods += 1;
        }
        if !r.report.hold_feasible {
            self.hold_infeasible_periods += 1;
        }
        if let Some(m) = r
            .measurement
            .filter(|m| m.pose.iter().all(|v| v.is_finite()))
        {
            let left = matches!(
                r.report.state,
                cdpr_core::supervisor::SupervisorState::Holding
                    | cdpr_core::supervisor::SupervisorState::Degraded
            );
            match self.trip_pose {
                None if left => self.trip_pose = Some(m.pose),
                Some(q) => {
                    self.drift_after_trip = self.drift_after_trip.max((m.pose - q).xy().norm());
                }
                None => {}
            }
        }
        if r.report.controlled {
            // |W| of the weights that made this period's f_hat
            self.last_weight_norm = r.control.weight_norm;
        }
        if let Some(m) = &r.measurement {
            self.posed_in_cycle += 1;
            let e = m.pose - r.desired.pose;
            // without the law in the loop, the effort is what the cables did: -J^T tau of
            // the tensions sent, at the measured pose (as the simulator counts it)
            let (tau0, f_hat) = if r.report.controlled {
                (r.control.tau0, r.control.f_hat)
            } else {
                let held = robot
                    .kinematics(&m.pose)
                    .map_or(Wrench::zeros(), |k| -k.cable_wrench(&r.tensions));
                (held, Wrench::zeros())
            };
            self.acc.add_in(
                &MetricSample {
                    dt: self.dt,
                    error: &e,
                    tau0: &tau0,
                    f_hat: &f_hat,
                    subject: &Wrench::zeros(),
                    gravity: &self.gravity,
                    tensions: r.tensions.as_slice(),
                    saturated: r.report.saturated,
                },
                r.report.state,
            );
            if let Some(margin) = r.report.closure_margin {
                self.acc.add_margin(margin);
            }
        } else {
            self.acc.add_unmeasured(r.report.state);
        }
        finished
    }

    /// The session as a [`cdpr_sim::run::RunSummary`], the record `simulate` makes of a run (for
    /// the session store).
    pub(super) fn run_summary<const N: usize>(
        &self,
        scenario: &Scenario,
        o: &Outcome<N>,
        cycles: Vec<CycleMetrics>,
    ) -> cdpr_sim::run::RunSummary {
        let sup = o.control.supervisor();
        let first = sup.and_then(|s| s.first_fault());
        let controller = o.control.controller();
        cdpr_sim::run::RunSummary {
            scenario: scenario.name.clone(),
            description: scenario.description.clone(),
            complete: o.ending == Ending::Completed && o.control.state().is_controlling(),
            error: None,
            law: controller.config().law,
            subject: "patient".into(),
            cables: N,
            supervisor: cdpr_sim::run::SupervisorSummary {
                enabled: sup.is_some(),
                final_state: sup.map(|s| s.state()),
                tripped_at_s: first.map(|f| f.0),
                reason: first.map(|f| f.1),
                rate_limited_samples: 0,
                failed_cables: sup
                    .map(|s| s.failed_cables().numbers().collect())
                    .unwrap_or_default(),
                drift_after_trip_m: self.trip_pose.map(|_| self.drift_after_trip),
                hold_feasible: self.hold_infeasible_periods == 0,
            },
            convergence: cdpr_sim::metrics::Convergence::of(&cycles),
            chatter: cdpr_sim::metrics::Chatter::of(&cycles, controller.config().accel_filter_time),
            cycles,
            final_weights: controller.network().weights().to_vec(),
            final_state: controller.state(),
        }
    }

    /// What the supervisor did over the whole session, for summary.json.
    pub(super) fn supervision(&self) -> serde_json::Value {
        let total = self.state_periods.iter().sum::<u64>().max(1) as Real;
        let share = |i: usize| self.state_periods[i] as Real / total;
        json!({
            "state_shares": {
                "ready": share(0), "running": share(1), "degraded": share(2), "holding": share(3),
            },
            "hold_feasible": self.hold_infeasible_periods == 0,
            "hold_infeasible_periods": self.hold_infeasible_periods,
            "drift_after_trip_m": self.trip_pose.map(|_| self.drift_after_trip),
            "estop_periods": self.estop_periods,
            "cycles_without_pose": self.cycles_without_pose,
        })
    }

    pub(super) fn finish<const N: usize>(&mut self, control: &ControlLoop<N>) -> Vec<CycleMetrics> {
        let w = control.controller().weight_norm();
        self.last_weight_norm = w;
        if !self.acc.is_empty() {
            let acc = std::mem::replace(&mut self.acc, CycleAccumulator::new(self.cycle + 1));
            if self.posed_in_cycle > 0 {
                self.done.push(acc.finish(w));
            } else {
                self.cycles_without_pose += 1;
            }
            self.posed_in_cycle = 0;
        }
        self.done.clone()
    }
}

pub(super) fn summary_json<const N: usize>(
    scenario: &Scenario,
    sends: &str,
    o: &Outcome<N>,
    cycles: &[CycleMetrics],
    status: Option<&cdpr_io::clock::RealtimeStatus>,
) -> serde_json::Value {
    let sup = o.control.supervisor();
    let first = sup.and_then(|s| s.first_fault());
    let p = |p: &cdpr_io::runtime::Percentiles| json!({"p50": p.p50, "p99": p.p99, "p999": p.p999, "max": p.max, "samples": p.count});
    let t = &o.timing;
    json!({
        "scenario": scenario.name,
        "description": scenario.description,
        "cables": N,
        // ran its duration and ended with the law in the loop
        "complete": o.ending == Ending::Completed && o.control.state().is_controlling(),
        "ending": o.ending.name(),
        "ending_reason": match o.ending {
            Ending::Fault(r) => Some(r.name()),
            Ending::Watchdog => Some("watchdog"),
            Ending::EstimationFailed => Some("estimation_failed"),
            _ => None,
        },
        "clock_fault": o.clock_fault.map(|f| f.to_string()),
        "robot_period_s": o.robot_period,
        "sends": sends,
        "periods": o.periods,
        "last_time_s": o.last_time,
        "cycles": cycles,
        "convergence": cdpr_sim::metrics::Convergence::of(cycles),
        "chatter": cdpr_sim::metrics::Chatter::of(cycles, o.control.controller().config().accel_filter_time),
        "supervisor": {
            "enabled": sup.is_some(),
            "final_state": o.control.state().name(),
            "tripped_at_s": first.map(|f| f.0),
            "reason": first.map(|f| f.1.name()),
            "failed_cables": sup.map(|s| s.failed_cables().numbers().collect::<Vec<_>>()).unwrap_or_default(),
            "transitions_dropped": sup.map(|s| s.transitions_dropped()),
            "transitions": sup.map(|s| s.transitions().map(|t| json!({
                "time_s": t.time, "from": t.from.name(), "to": t.to.name(), "reason": t.reason.name(),
            })).collect::<Vec<_>>()).unwrap_or_default(),
        },
        "link": {
            "received": o.link.received,
            "sent": o.link.sent,
            "dropped": o.link.lost,
            "late": o.link.late,
            "out_of_order": o.link.out_of_order,
            "malformed": o.link.malformed,
            "unauthenticated": o.link.unauthenticated,
            "wrong_cables": o.link.wrong_cables,
            "sequence_jumps": o.link.sequence_jumps,
            "transient_errors": o.link.transient_errors,
            "missing_periods": o.link.missing,
            "unestimated_periods": o.estimation.unestimated,
        },
        "estimation": {
            "estimated": o.estimation.estimated,
            "unestimated": o.estimation.unestimated,
            "last_residual_m": match o.estimation.last_error {
                Some(cdpr_core::estimate::EstimateError::Inconsistent { residual, .. }) => Some(residual),
                _ => None,
            },
            "last_error": o.estimation.last_error.map(|e| e.to_string()),
        },
        "timing": {
            "unit": "microseconds",
            "wake_latency": p(&t.wake_latency_us),
            "compute": p(&t.compute_us),
            "round_trip": p(&t.round_trip_us),
            "deadline_misses": t.deadline_misses,
            "late_commands_by_echo": t.late_by_echo,
            "first_compute": t.first_compute_us,
        },
        "realtime": {
            "sched_fifo": status.map(|s| s.fifo.is_ok()),
            "memory_locked": status.map(|s| s.memory_locked.is_ok()),
        },
        "records_dropped": o.records_dropped,
    })
}
