//! The `DynamicalSystem` trait: what the integrator and the Lyapunov estimators need to know
//! about a system of ordinary differential equations.

/// A non-autonomous system `ẏ = f(t, y)` of fixed dimension.
///
/// Implementations must not allocate in [`DynamicalSystem::rhs`]: the integrator calls it
/// millions of times per evaluation.
pub trait DynamicalSystem {
    /// Dimension `n` of the state vector.
    fn dim(&self) -> usize;

    /// Writes `f(t, y)` into `dy`. Both slices have length [`DynamicalSystem::dim`].
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]);

    /// Writes `f(t, y_c)` for several states stored back to back in `ys` (each of length
    /// [`DynamicalSystem::dim`]) into the matching chunks of `dys`. The default calls
    /// [`DynamicalSystem::rhs`] for each; systems with costly terms that depend on `t` alone
    /// (a forcing) can compute them once. Used for perturbed copies of a trajectory.
    fn rhs_many(&self, t: f64, ys: &[f64], dys: &mut [f64]) {
        let n = self.dim();
        for (y, dy) in ys.chunks_exact(n).zip(dys.chunks_exact_mut(n)) {
            self.rhs(t, y, dy);
        }
    }

    /// Writes the Jacobian `∂f/∂y` at `(t, y)` into `jac` (row-major, `n × n`) and returns
    /// `true`, or returns `false` if the system has no analytic Jacobian (the default).
    fn jacobian(&self, _t: f64, _y: &[f64], _jac: &mut [f64]) -> bool {
        false
    }

    /// The crate's friction oscillator, if this system is it: the paper's map estimator then
    /// runs the oscillator's lanes, which give the generic path's bits several times faster.
    /// Only [`crate::model::Oscillator`] answers; a wrapper that should not be told apart
    /// from it forwards this.
    #[doc(hidden)]
    fn as_oscillator(&self) -> Option<&crate::model::Oscillator> {
        None
    }
}

/// `S` with its specialised kernels hidden: the estimators take their generic paths
/// (the paper's map through [`DynamicalSystem::rhs_many`], not the oscillator's lanes).
/// The two must give the same bits; tests and benchmarks compare them through this.
#[derive(Debug, Clone, Copy)]
pub struct Unspecialised<S>(pub S);

impl<S: DynamicalSystem> DynamicalSystem for Unspecialised<S> {
    fn dim(&self) -> usize {
        self.0.dim()
    }
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        self.0.rhs(t, y, dy)
    }
    fn rhs_many(&self, t: f64, ys: &[f64], dys: &mut [f64]) {
        self.0.rhs_many(t, ys, dys)
    }
    fn jacobian(&self, t: f64, y: &[f64], jac: &mut [f64]) -> bool {
        self.0.jacobian(t, y, jac)
    }
}

impl<S: DynamicalSystem + ?Sized> DynamicalSystem for &S {
    fn dim(&self) -> usize {
        (**self).dim()
    }
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        (**self).rhs(t, y, dy)
    }
    fn rhs_many(&self, t: f64, ys: &[f64], dys: &mut [f64]) {
        (**self).rhs_many(t, ys, dys)
    }
    fn jacobian(&self, t: f64, y: &[f64], jac: &mut [f64]) -> bool {
        (**self).jacobian(t, y, jac)
    }
    fn as_oscillator(&self) -> Option<&crate::model::Oscillator> {
        (**self).as_oscillator()
    }
}
