//! `[planner]`: how Step 3 places q_p — guided by the route field over the occupancy memory
//! (the default) or the paper's line of sight.
//!
//! Where it sits: under [`super`]; [`RawPlanner`] is the table as written and its `check`
//! turns it into a [`PlannerSpec`].

use firmware::config::PlannerMode;
use serde::Deserialize;

use super::ScenarioError;
use super::check::Checker;

/// How the firmware plans.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PlannerSpec {
    /// `"guided"` or `"paper"`.
    pub mode: PlannerMode,
}

impl Default for PlannerSpec {
    fn default() -> Self {
        Self { mode: PlannerMode::Guided }
    }
}

#[derive(Debug, Default, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub(super) struct RawPlanner {
    pub(super) mode: Option<String>,
}

impl RawPlanner {
    /// `[planner]`: `mode` is `"guided"` (default) or `"paper"`.
    pub(super) fn check(&self, c: &Checker<'_>) -> Result<PlannerSpec, ScenarioError> {
        let mode = match self.mode.as_deref() {
            None | Some("guided") => PlannerMode::Guided,
            Some("paper") => PlannerMode::Paper,
            Some(other) => {
                return Err(c.err(
                    "planner.mode",
                    format_args!("must be \"guided\" or \"paper\", got {other:?}"),
                ));
            }
        };
        Ok(PlannerSpec { mode })
    }
}
