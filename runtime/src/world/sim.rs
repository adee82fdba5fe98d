//! The simulated Bebop 2 world: plant, wind and sensor model of the scenario, bound to the diagram's `Io` block.

use super::Adapter;
use crate::scenario::Scenario;
use ctrlgraph_blocks::quad::world::BebopWorld;
use ctrlgraph_core::block::Slot;
use ctrlgraph_core::{Code, Diagnostic, Plan};

/// The simulated Bebop 2 (spec S1, S10): binds `Io` outputs `pose`[4], `vel`[4], optionally `force`[4] (the true
/// disturbance, for oracle estimators) and `time`[1]; reads input `cmd`[4].
pub struct SimBebop {
    world: BebopWorld,
    pose: Slot,
    vel: Option<Slot>,
    force: Option<Slot>,
    cmd: Slot,
    block: String,
}

const SIM_OUTPUTS: &[(&str, usize)] = &[("pose", 4), ("vel", 4), ("force", 4)];

impl SimBebop {
    /// Binds the plan's `Io` block to a simulated Bebop configured by `scenario`.
    pub fn bind(
        plan: &Plan,
        scenario: &Scenario,
        seed: u64,
    ) -> Result<Option<SimBebop>, Diagnostic> {
        let io = plan.io();
        if io.is_empty() {
            return Ok(None);
        }
        if io.len() > 1 {
            return Err(Diagnostic::new(
                Code::IoBinding,
                format!(
                    "the simulated Bebop binds one `Io` block, the diagram has {}: {}",
                    io.len(),
                    io.iter()
                        .map(|b| b.block.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            )
            .hint("merge the vehicle's ports into one `Io` block"));
        }
        let b = &io[0];
        let provided = "the simulated Bebop provides outputs pose [4], vel [4], force [4] and reads input cmd [4]";
        let mut pose = None;
        let mut vel = None;
        let mut force = None;
        for (name, slot) in &b.outputs {
            match SIM_OUTPUTS.iter().find(|(n, _)| n == name) {
                Some((_, len)) if *len == slot.len => match name.as_str() {
                    "pose" => pose = Some(*slot),
                    "vel" => vel = Some(*slot),
                    _ => force = Some(*slot),
                },
                Some((_, len)) => {
                    return Err(Diagnostic::new(
                        Code::IoBinding,
                        format!("`{}.{name}` has {} elements, the simulated Bebop gives {len}", b.block, slot.len),
                    )
                    .hint(provided))
                }
                None => {
                    return Err(Diagnostic::new(
                        Code::IoBinding,
                        format!("`Io` block `{}` declares output `{name}`, which the simulated Bebop does not provide", b.block),
                    )
                    .hint(provided))
                }
            }
        }
        let mut cmd = None;
        for (name, slot) in &b.inputs {
            if name == "cmd" && slot.len == 4 {
                cmd = Some(*slot);
            } else {
                return Err(Diagnostic::new(
                    Code::IoBinding,
                    format!("`Io` block `{}` declares input `{name}` [{}], which the simulated Bebop does not read", b.block, slot.len),
                )
                .hint(provided));
            }
        }
        let (Some(pose), Some(cmd)) = (pose, cmd) else {
            return Err(Diagnostic::new(
                Code::IoBinding,
                format!("`Io` block `{}` must declare output `pose` [4] and input `cmd` [4] to fly the simulated Bebop", b.block),
            )
            .hint(provided));
        };
        Ok(Some(SimBebop {
            world: BebopWorld::new(&scenario.world, plan.period(), seed),
            pose,
            vel,
            force,
            cmd,
            block: b.block.clone(),
        }))
    }

    /// The simulated world (for tests).
    pub fn world(&self) -> &BebopWorld {
        &self.world
    }
}

impl Adapter for SimBebop {
    fn sense(&mut self, plan: &mut Plan) {
        plan.write(self.pose, &self.world.pose());
        if let Some(v) = self.vel {
            plan.write(v, &self.world.vel());
        }
        if let Some(f) = self.force {
            plan.write(f, &self.world.force());
        }
    }

    fn act(&mut self, plan: &Plan) {
        let c = plan.read(self.cmd);
        let nu = [c[0], c[1], c[2], c[3]];
        self.world.step(&nu);
    }

    fn describe(&self) -> String {
        format!("sim: simulated Bebop 2 bound to `{}`", self.block)
    }
}
