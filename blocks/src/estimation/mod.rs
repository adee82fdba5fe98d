//! Estimation family: state and disturbance observers. [`augmented_kalman`] is the augmented Kalman filter of
//! Architecture 2 (S7.1–S7.2), which estimates the disturbance d_a and its derivative d_b together with the error
//! state from the measured error state and the DNN's force estimate.

pub mod augmented_kalman;

use ctrlgraph_core::Registry;

/// Registers the family's kinds.
pub fn register(r: &mut Registry) {
    augmented_kalman::register(r);
}
