//! Reference systems with known answers, for tests and teaching.

use nonholonomic::system::{ControlAffine, Scalar};

/// The unicycle x' = v cos θ, y' = v sin θ, θ' = ω.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Unicycle;

impl ControlAffine for Unicycle {
    fn nx(&self) -> usize {
        3
    }
    fn nu(&self) -> usize {
        2
    }
    fn fields<S: Scalar>(&self, q: &[S], f: &mut [S], g: &mut [S]) {
        let zero = S::from(0.0);
        f.iter_mut().for_each(|v| *v = zero);
        g.copy_from_slice(&[q[2].cos(), zero, q[2].sin(), zero, zero, S::from(1.0)]);
    }
    fn is_angle(&self, i: usize) -> bool {
        i == 2
    }
    fn depends_on(&self, i: usize) -> bool {
        i == 2
    }
    fn is_driftless(&self) -> bool {
        true
    }
    fn state_names(&self) -> Vec<String> {
        ["x", "y", "theta"].map(String::from).to_vec()
    }
    fn input_names(&self) -> Vec<String> {
        ["v", "omega"].map(String::from).to_vec()
    }
    fn direct_input(&self, j: usize) -> Option<usize> {
        (j == 1).then_some(2)
    }
}

/// The kinematic car (rear-axle reference point, wheelbase L):
/// x' = v cos θ, y' = v sin θ, θ' = v tan(ϕ)/L, ϕ' = ω.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KinematicCar {
    /// Wheelbase L \[m\].
    pub wheelbase: f64,
}

impl Default for KinematicCar {
    fn default() -> Self {
        Self { wheelbase: 1.0 }
    }
}

impl ControlAffine for KinematicCar {
    fn nx(&self) -> usize {
        4
    }
    fn nu(&self) -> usize {
        2
    }
    fn fields<S: Scalar>(&self, q: &[S], f: &mut [S], g: &mut [S]) {
        let zero = S::from(0.0);
        f.iter_mut().for_each(|v| *v = zero);
        let tan = q[3].sin() / q[3].cos();
        g.copy_from_slice(&[
            q[2].cos(),
            zero,
            q[2].sin(),
            zero,
            tan / self.wheelbase,
            zero,
            zero,
            S::from(1.0),
        ]);
    }
    fn is_angle(&self, i: usize) -> bool {
        i == 2
    }
    fn depends_on(&self, i: usize) -> bool {
        i == 2 || i == 3
    }
    fn is_driftless(&self) -> bool {
        true
    }
    fn state_names(&self) -> Vec<String> {
        ["x", "y", "theta", "steer"].map(String::from).to_vec()
    }
    fn input_names(&self) -> Vec<String> {
        ["v", "omega"].map(String::from).to_vec()
    }
    fn direct_input(&self, j: usize) -> Option<usize> {
        (j == 1).then_some(3)
    }
}

/// Brockett's nonholonomic integrator x' = u₁, y' = u₂, z' = x u₂ − y u₁.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Brockett;

impl ControlAffine for Brockett {
    fn nx(&self) -> usize {
        3
    }
    fn nu(&self) -> usize {
        2
    }
    fn fields<S: Scalar>(&self, q: &[S], f: &mut [S], g: &mut [S]) {
        let (zero, one) = (S::from(0.0), S::from(1.0));
        f.iter_mut().for_each(|v| *v = zero);
        g.copy_from_slice(&[one, zero, zero, one, -q[1], q[0]]);
    }
    fn depends_on(&self, i: usize) -> bool {
        i < 2
    }
    fn is_driftless(&self) -> bool {
        true
    }
    fn state_names(&self) -> Vec<String> {
        ["x", "y", "z"].map(String::from).to_vec()
    }
    fn direct_input(&self, j: usize) -> Option<usize> {
        (j < 2).then_some(j)
    }
}

/// The 4-state chained form q₁' = u₁, q₂' = u₂, q₃' = q₂ u₁, q₄' = q₃ u₁.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ChainedForm;

impl ControlAffine for ChainedForm {
    fn nx(&self) -> usize {
        4
    }
    fn nu(&self) -> usize {
        2
    }
    fn fields<S: Scalar>(&self, q: &[S], f: &mut [S], g: &mut [S]) {
        let (zero, one) = (S::from(0.0), S::from(1.0));
        f.iter_mut().for_each(|v| *v = zero);
        g.copy_from_slice(&[one, zero, zero, one, q[1], zero, q[2], zero]);
    }
    fn depends_on(&self, i: usize) -> bool {
        i == 1 || i == 2
    }
    fn is_driftless(&self) -> bool {
        true
    }
    fn direct_input(&self, j: usize) -> Option<usize> {
        (j < 2).then_some(j)
    }
}
