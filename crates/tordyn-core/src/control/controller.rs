//! The seam between the sampled-data loop and whatever computes its set-points (issue 14;
//! docs/protocol.md). The loop ([`crate::integration::simulate_with_controller`]) owns the
//! rig's side: the train, the measurement chain, the delay queue, the zero-order hold, the
//! coil lag and slew, the faults. A [`Controller`] owns the other side: given a sample it
//! answers with set-points or says that none came. [`InProcess`] calls a [`Strategy`] directly;
//! the remote controller of the tordyn-rig crate (`tordyn_rig::client`) sends the sample over
//! TCP to `tordyn serve`, which runs the same strategy, so a lock-step run over TCP is the
//! in-process run bit for bit.

use super::strategy::{Sample, Strategy};

/// What a controller did at a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Answer {
    /// Set-points (and diagnostics) were computed for this sample.
    SetPoints,
    /// No answer for this sample (deadline missed, link lost): `setpoints_a` holds the
    /// fail-safe current the amplifier is to get instead, with the same delay an answer has.
    SafeCurrent,
}

/// Computes the set-points of the sampled-data loop at each sample.
pub trait Controller {
    /// The strategy's name (for the history).
    fn name(&self) -> String;

    /// Names of the strategy's diagnostic signals; called once per run.
    fn diagnostic_names(&self) -> Vec<String>;

    /// Forget every internal state before a run.
    fn reset(&mut self);

    /// The coil current each damper's amplifier holds before the controller's first answer,
    /// A, when the controller decides it (a remote one: what the server's accept says); None:
    /// the loop settings' `initial_current_a`. Called once per run.
    fn initial_current_a(&self) -> Option<Vec<f64>> {
        None
    }

    /// Whether the controller's state is still finite after the last update
    /// ([`Strategy::check_state`]; a remote controller's is its own affair).
    fn check_state(&self) -> Result<(), String> {
        Ok(())
    }

    /// Answer the sample: on entry `setpoints_a` holds the previous set-points (one per
    /// damper, A); on return the new ones, or the safe current with [`Answer::SafeCurrent`].
    /// `diagnostics` receives the diagnostic signals after the update (left alone without an
    /// answer). Must not allocate.
    fn update(
        &mut self,
        sample: &Sample<'_>,
        setpoints_a: &mut [f64],
        diagnostics: &mut [f64],
    ) -> Answer;
}

/// A strategy called in the simulator's own process.
pub struct InProcess<'s>(pub &'s mut dyn Strategy);

impl Controller for InProcess<'_> {
    fn name(&self) -> String {
        self.0.name().to_string()
    }

    fn diagnostic_names(&self) -> Vec<String> {
        self.0.diagnostic_names()
    }

    fn reset(&mut self) {
        self.0.reset();
    }

    fn update(
        &mut self,
        sample: &Sample<'_>,
        setpoints_a: &mut [f64],
        diagnostics: &mut [f64],
    ) -> Answer {
        self.0.update(sample, setpoints_a);
        self.0.diagnostics(diagnostics);
        Answer::SetPoints
    }

    fn check_state(&self) -> Result<(), String> {
        self.0.check_state()
    }
}
